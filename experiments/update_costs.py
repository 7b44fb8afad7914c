"""``python -m experiments.update_costs --task hopper``: what one update computes and moves,
against how long it takes.

Issue 29's goal 1 asks hopper's five seeds of 1e6 steps in four minutes, 3-4x today's rate, and
no lever of the step has moved a chunk by more than 4.2 % (docs/benchmarks.md). Whether a
faster step exists depends on what bounds an update: its arithmetic, its memory traffic, or
neither (kernel launches and their latency). This compiles one discriminator update (Eq. 7
with the preset's gradient penalty, ``updates.disc_update``) and one SAC update
(``updates.sac_update``) at the task preset's batch and network sizes, vmapped over
``--lanes`` lanes as the runner vmaps seeds, and for each:

- reads XLA's cost analysis of the compiled update on this backend: ``flops`` (a multiply-add
  counts 2) and ``bytes_accessed`` (what its kernels read and write, as this backend fused
  them: a CPU's fusions are not a GPU's, so compare bytes within one device);
- counts the same compiled module's kernels and their boundary bytes by kernel kind
  (``hlo_census.module_census``: ``kernels_per_update``, ``kernel_bytes_per_update``,
  ``kernel_bytes_by_kind``), so that a row shows which kinds a change removed (the split-K
  padding, ``loop_pad``, of the 5 000-row batch, docs/benchmarks.md);
- times ``--updates`` of them in one ``lax.scan`` (the runner's shape), ``--repeats`` calls
  after the compile, each waited for, and reports the best and the median seconds per update
  of all lanes together, with the rates they imply (``tflops_per_s``, ``gb_per_s``).

Random inputs of the preset's shapes (the time of a product does not depend on its values).
Appends one JSON line per update kind and lane count to ``bench/update_costs.jsonl`` (``--out``),
with the device, date, command and ``XLA_FLAGS`` (a flag is a lever too: compare its rows
with a run without it on the same machine). Set a device's peaks beside its rows in the docs; this
script reads none.
"""

import argparse
import json
import os
import pathlib
import statistics
import sys
import time
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp

import envs
from experiments.hlo_census import module_census
from pail_jax.algorithms.updates import adam, disc_update, init_sac, make_networks, sac_update
from pail_jax.buffers.replay import Transition
from pail_jax.config import Hyperparams, TrainConfig, apply_overrides
from pail_jax.metrics import command_line, hardware, versions
from pail_jax.presets import PRESETS

KINDS = ("disc", "sac")


def update_fn(
    kind: str, cfg: TrainConfig, hp: Hyperparams, obs_size: int, action_size: int, key: jax.Array
) -> tuple[Callable, Any, Any]:
    """``(step, carry, data)`` for one update of ``kind`` at ``cfg``'s sizes and ``hp``'s rates:
    ``step(carry, data) -> carry`` updates one lane's parameters on its batch; ``carry`` and
    ``data`` are one lane's initial parameters and random batch (``[disc_batch, obs]`` and
    ``[disc_batch, action]`` agent and demonstration rows, or a ``[sac_batch]`` transition
    with its reward). Raises ValueError for an unknown ``kind``."""
    nets = make_networks(cfg, obs_size, action_size)
    ks = jax.random.split(key, 8)
    normal = lambda k, *shape: jax.random.normal(k, shape, jnp.float32)
    if kind == "disc":
        b = cfg.disc_batch
        params = nets.disc.init(ks[0])
        carry = (params, adam(hp.lr_disc).init(params), ks[1])
        sizes = (obs_size, action_size, obs_size, action_size)
        data = tuple(normal(k, b, n) for k, n in zip(ks[2:6], sizes, strict=True))

        def step(carry, data):
            params, opt, key = carry
            key, k_gp = jax.random.split(key)
            params, opt, _ = disc_update(
                nets.disc.apply,
                params,
                opt,
                *data,
                k_gp,
                weight_decay=hp.disc_weight_decay,
                grad_penalty=cfg.disc_grad_penalty,
                one_pass=cfg.disc_one_pass,
            )
            return params, opt, key

        return step, carry, data
    if kind != "sac":
        raise ValueError(f"unknown update kind {kind!r}; valid: {', '.join(KINDS)}")
    b = cfg.sac_batch
    sac = init_sac(nets, hp, ks[0], ks[1])
    batch = Transition(
        obs=normal(ks[2], b, obs_size),
        action=jnp.tanh(normal(ks[3], b, action_size)),
        reward=normal(ks[4], b),
        next_obs=normal(ks[5], b, obs_size),
        terminated=jnp.zeros((b,), jnp.float32),
    )

    def sac_step(carry, data):
        sac, key = carry
        key, k = jax.random.split(key)
        sac, _ = sac_update(
            nets,
            sac,
            data[0],
            data[1],
            k,
            discount=cfg.discount,
            tau=hp.tau,
            target_entropy=cfg.target_entropy_per_dim * float(action_size),  # as train.py's
            auto_alpha=cfg.auto_alpha,
            fused=cfg.sac_fused,
        )
        return sac, key

    return sac_step, (sac, ks[6]), (batch, batch.reward)


def cost_of(compiled) -> dict[str, float]:
    """XLA's ``flops`` and ``bytes accessed`` of a compiled function (the first module's)."""
    cost = compiled.cost_analysis()
    cost = cost[0] if isinstance(cost, list | tuple) else cost
    return {"flops": float(cost.get("flops", 0.0)), "bytes": float(cost.get("bytes accessed", 0.0))}


def measure(
    kind: str,
    cfg: TrainConfig,
    hp: Hyperparams,
    obs: int,
    act: int,
    lanes: int,
    updates: int,
    repeats: int,
) -> dict:
    """One row: XLA's cost of one update of ``lanes`` lanes, and the seconds per update of
    ``updates`` of them scanned, best and median over ``repeats`` calls after the compile."""
    keys = jax.random.split(jax.random.PRNGKey(0), lanes)
    carry, data = jax.vmap(lambda k: update_fn(kind, cfg, hp, obs, act, k)[1:])(keys)
    one = jax.vmap(update_fn(kind, cfg, hp, obs, act, keys[0])[0])  # one update of every lane
    compiled = jax.jit(one).lower(carry, data).compile()
    cost = cost_of(compiled)
    kernels = module_census(compiled.as_text())  # the same module, counted at its kernels

    def run(carry, data):
        return jax.lax.scan(lambda c, _: (one(c, data), None), carry, None, length=updates)[0]

    t0 = time.perf_counter()
    scanned = jax.jit(run).lower(carry, data).compile()
    compile_s = time.perf_counter() - t0
    jax.block_until_ready(scanned(carry, data))  # the first call: allocations
    times = []
    for _ in range(repeats):
        t1 = time.perf_counter()
        jax.block_until_ready(scanned(carry, data))
        times.append((time.perf_counter() - t1) / updates)
    best, median = min(times), statistics.median(times)
    return {
        "kind": kind,
        "lanes": lanes,
        "batch": cfg.disc_batch if kind == "disc" else cfg.sac_batch,
        "flops_per_update": cost["flops"],
        "bytes_per_update": cost["bytes"],
        "kernels_per_update": kernels["kernels"],
        "kernel_bytes_per_update": kernels["bytes"],
        "kernel_bytes_by_kind": kernels["bytes_by_kind"],
        "compile_s": round(compile_s, 2),
        "s_per_update_best": best,
        "s_per_update_median": median,
        "tflops_per_s": round(cost["flops"] / best / 1e12, 3),
        "gb_per_s": round(cost["bytes"] / best / 1e9, 1),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--task", default="hopper")
    p.add_argument("--dataset", default="M")
    p.add_argument("--kinds", default=",".join(KINDS), help="disc,sac")
    p.add_argument("--lanes", default="1,5", help="lane counts, e.g. 1,5")
    p.add_argument("--updates", type=int, default=16, help="updates in the timed scan")
    p.add_argument("--repeats", type=int, default=5, help="timed calls after the compile")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="a switch of the preset, e.g. disc_one_pass=true or disc_grad_penalty=0",
    )
    p.add_argument("--out", default="bench/update_costs.jsonl")
    args = p.parse_args(argv)
    try:
        if args.task not in PRESETS:
            raise ValueError(f"unknown task {args.task!r}; valid: {', '.join(PRESETS)}")
        kinds = args.kinds.split(",")
        if bad := [k for k in kinds if k not in KINDS]:
            raise ValueError(f"unknown kinds {bad}; valid: {', '.join(KINDS)}")
        lanes = [int(x) for x in args.lanes.split(",")]
        if min(lanes) < 1 or args.updates < 1 or args.repeats < 1:
            raise ValueError("--lanes, --updates and --repeats must be >= 1")
        cfg, hp = apply_overrides(*PRESETS[args.task]("pail", args.dataset), args.set)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    env = envs.make(args.task)
    meta = {
        "task": args.task,
        "dataset": args.dataset,
        "hardware": hardware(),
        "date": time.strftime("%Y-%m-%d"),
        "command": command_line("experiments.update_costs", argv),
        "versions": versions(),
        "set": list(args.set),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),  # a flag lever: rows of two processes
        "disc_hidden": list(cfg.disc_hidden),
        "disc_grad_penalty": cfg.disc_grad_penalty,
        "sac_hidden": [list(cfg.actor_hidden), list(cfg.critic_hidden)],
        "updates": args.updates,
        "repeats": args.repeats,
    }
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    print(f"{args.task} on {meta['hardware']} ({meta['date']})")
    print(
        "| update | lanes | GFLOP | MB moved | kernels (MB at their boundaries) | "
        "us per update (best / median) | TFLOP/s | GB/s |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for kind in kinds:
        for n in lanes:
            row = measure(
                kind, cfg, hp, env.obs_size, env.action_size, n, args.updates, args.repeats
            )
            with out.open("a") as f:
                f.write(json.dumps(meta | row) + "\n")
            print(
                f"| {kind} | {n} | {row['flops_per_update'] / 1e9:.3f} | "
                f"{row['bytes_per_update'] / 1e6:.1f} | {row['kernels_per_update']} "
                f"({row['kernel_bytes_per_update'] / 1e6:.1f}) | "
                f"{row['s_per_update_best'] * 1e6:.0f} / "
                f"{row['s_per_update_median'] * 1e6:.0f} | {row['tflops_per_s']} | "
                f"{row['gb_per_s']} |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
