"""``python -m experiments.bench --task hopper``: full train-step throughput, split by phase.

For every seed count (``--seeds``, default 1 and 5, vmapped in one program) this times four
variants of the task's preset, each one phase more than the last:

  ``env``   SAC with no updates: acting, replay writes and the end-of-chunk evaluation;
  ``sac``   plus the preset's SAC updates (on the replay buffer's oracle reward);
  ``disc``  MCE-IRL: plus the discriminator updates (and the SAC reward from r_d);
  ``full``  the preset's method (PAIL): plus one round of queries, teacher, BT refit,
            reweighting and augmentation per chunk.

Differences give the time of each phase. ``--eval-points 0,1,5`` also times the full variant
with 0 (none), 1 and 5 evaluations per chunk, for the evaluations' share of the time, and
``--levers presample_batches`` with each named switch on (a speed lever against the row
without it; ``compare_all_lookup=false``, a lever of the code, ``CODE_LEVERS``, off).
``--datasets L,M,H`` times the full variant with those datasets as lanes, and ``--methods
pail,mce_irl`` with each seed count of every named method as lanes of PAIL's program (what
``experiments.sweep --methods`` runs), each against PAIL's seeds of ``--dataset`` alone.
Compile time (init and the first chunk) is reported apart from the steady state
(``--chunks`` chunks after the warm-up ones). A chunk is ``--iterations`` iterations (default:
the preset's; 100 on CPU for presets with chunks over 2e4 env steps, where a locomotion chunk
of 1e5 would take most of an hour), and PAIL augments once per chunk, so the reward-model time
is measured per round and then charged at the preset's rate (one round per
``aug_every_env_steps``). ``--brax`` adds brax's own SAC trainer (``brax.training.agents.sac``)
on the same brax env, envs, updates per env step, batch and network sizes, timed in the same
process (brax's own training steps/s per epoch after the first; ours includes evaluation
unless ``--no-eval``).

Appends one JSON line per (variant, seeds) and per reference to ``bench/<task>.jsonl`` and
prints the tables.
"""

import argparse
import contextlib
import dataclasses
import datetime
import functools
import importlib
import itertools
import json
import math
import os
import pathlib
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import envs
from experiments.demos import dataset_path, load_env_demos
from pail_jax.algorithms.methods import AS_LANE_OF, as_lane, method_spec
from pail_jax.config import TrainConfig, apply_overrides
from pail_jax.metrics import command_line, hardware
from pail_jax.presets import PRESETS, check_dataset
from pail_jax.runner import compile_fns, seed_keys
from pail_jax.train import make_train

VARIANTS = ("env", "sac", "disc", "full")
# Above this many env steps per preset chunk, the CPU default chunk is 100 iterations.
CPU_CHUNK_ENV_STEPS = 20_000


def variant_config(
    cfg: TrainConfig, variant: str, iterations: int, chunks: int, eval_points: int = 1
) -> TrainConfig:
    """The preset ``cfg`` cut to ``variant``'s phases, with one augmentation and
    ``eval_points`` evaluations per chunk (one, as every row before ``--eval-points``) and a
    warm-up that ends before the timed chunks (so every timed iteration learns)."""
    n = cfg.n_envs
    method = {"env": "sac", "sac": "sac", "disc": "mce_irl"}.get(variant, cfg.method)
    cfg = dataclasses.replace(
        cfg,
        method=method,
        n_policy_updates=0 if variant == "env" else cfg.n_policy_updates,
        iterations_per_chunk=iterations,
        eval_points=eval_points,
        warmup_env_steps=_round_up(max(cfg.sac_batch, cfg.disc_batch), n),
        aug_every_env_steps=n * iterations,
    )
    total = n * iterations * (warm_chunks(cfg) + chunks + 1)
    return dataclasses.replace(
        cfg, total_env_steps=total, replay_capacity=min(cfg.replay_capacity, total)
    )


def parse_lever(lever: str, preset: TrainConfig) -> dict[str, bool]:
    """``--levers`` entry -> the change to ``TrainConfig``: ``name`` switches a boolean field
    on, ``name=false`` (or ``=true``) sets it, e.g. ``scan_updates=false`` unrolls the
    updates of a preset that scans them. Raises ValueError for anything else."""
    name, _, value = lever.partition("=")
    if not isinstance(getattr(preset, name, None), bool):
        raise ValueError(f"--levers: {name!r} is not a switch of TrainConfig")
    if value.lower() not in ("", "true", "false"):
        raise ValueError(f"--levers: {lever!r}: a switch is set to true or false")
    on = value.lower() != "false"
    if on == getattr(preset, name):
        raise ValueError(f"--levers: {lever!r} is the preset's own setting; nothing to compare")
    return {name: on}


# Levers in the code rather than in TrainConfig: name -> (module, attribute, the value that
# switches the lever off). The code's own setting is on, so ``--levers name=false`` times the
# full variant with the attribute at that value while its program is traced.
CODE_LEVERS = {
    # sample_index's one-kernel lookup in small CDFs (off: jnp.searchsorted's binary search)
    "compare_all_lookup": ("pail_jax.buffers.trajectory", "COMPARE_ALL_MAX_CATEGORIES", 0),
    # the scanned updates carry the last metrics (off: every update's stacked, the last kept)
    "carried_metrics": ("pail_jax.algorithms.phases", "CARRY_LAST_METRICS", False),
}


def parse_code_lever(lever: str) -> str | None:
    """``--levers`` entry -> the ``CODE_LEVERS`` name it switches off, or None where it names
    no code lever. Raises ValueError for a code lever not set ``=false``."""
    name, _, value = lever.partition("=")
    if name not in CODE_LEVERS:
        return None
    if value.lower() != "false":
        raise ValueError(f"--levers: {name!r} is on in the code; time it against {name}=false")
    return name


def lever_change(lever: str, preset: TrainConfig) -> tuple[dict[str, bool], tuple[str, ...]]:
    """``--levers`` entry -> ``(the change to TrainConfig, the code levers it switches off)``:
    ``({}, (name,))`` for a lever of the code, ``(change, ())`` for a switch of the config;
    ``a+b``: several levers together, one row (``disc_one_pass+critic_vmap``). Raises
    ValueError as ``parse_lever`` and ``parse_code_lever`` do, and for a lever named twice."""
    parts = lever.split("+")
    names = [part.partition("=")[0] for part in parts]
    if len(set(names)) < len(names):
        raise ValueError(f"--levers: {lever!r} names a lever twice")
    change, code = {}, []
    for part in parts:
        if name := parse_code_lever(part):
            code.append(name)
        else:
            change |= parse_lever(part, preset)
    return change, tuple(code)


@contextlib.contextmanager
def code_lever_off(names: str | tuple[str, ...] | None):
    """Inside: each code lever of ``names`` off (its attribute at the off value); None or
    ``()``: nothing."""
    names = (names,) if isinstance(names, str) else names or ()
    saved = []
    try:
        for name in names:
            module, attr, off = CODE_LEVERS[name]
            mod = importlib.import_module(module)
            saved.append((mod, attr, getattr(mod, attr)))
            setattr(mod, attr, off)
        yield
    finally:
        for mod, attr, on in reversed(saved):
            setattr(mod, attr, on)


def row_meta(
    args: argparse.Namespace, preset: TrainConfig, iterations: int, argv: list[str] | None
) -> dict:
    """The fields every row of one bench run carries: what ran, where, and the preset's
    settings that change what a row's time means."""
    return {
        "task": args.task,
        "dataset": args.dataset,
        "hardware": hardware(),
        "date": datetime.date.today().isoformat(),
        "command": command_line("experiments.bench", argv),
        "n_envs": preset.n_envs,
        "iterations_per_chunk": iterations,
        "updates_per_iteration": {"disc": preset.n_disc_updates, "sac": preset.n_policy_updates},
        "preset_aug_every_env_steps": preset.aug_every_env_steps,
        # the discriminator variants' second backward pass (hopper M's preset since 2026-12-23)
        "disc_grad_penalty": preset.disc_grad_penalty,
        "evaluation": "none" if args.no_eval else "one per chunk (eval_points rows: their own)",
        "xla_flags": os.environ.get("XLA_FLAGS", ""),  # a flag lever: rows of two processes
        **({"set": list(args.set)} if getattr(args, "set", None) else {}),  # the preset changed
    }


def _round_up(x: int, multiple: int) -> int:
    return -(-x // multiple) * multiple


def warm_chunks(cfg: TrainConfig) -> int:
    """Chunks whose iterations include warm-up (random actions, no updates): never timed."""
    return -(-cfg.warmup_env_steps // (cfg.n_envs * cfg.iterations_per_chunk))


def lane_hparams(trainer, methods: list[str], n_seeds: int):
    """The host's hyperparameters for ``n_seeds`` lanes of each of ``methods`` (leaves
    ``[len(methods) * n_seeds]``, method-major): a guest's lanes at the values that make them
    its run (``methods.AS_LANE_OF``), as ``experiments.sweep --methods`` gives them."""
    host = trainer.default_hparams
    per = [as_lane(host, m).as_arrays() for m in methods]
    return jax.tree_util.tree_map(lambda *x: jnp.repeat(jnp.stack(x), n_seeds, axis=0), *per)


def time_trainer(trainer, n_seeds: int, n_chunks: int, demos=None, methods=None) -> dict:
    """Compile + first chunk, the rest of the warm-up, then ``n_chunks`` timed chunks.
    ``demos`` (leaves ``[D, n_demos, ...]``): D datasets, each with ``n_seeds`` seeds, as
    ``D * n_seeds`` lanes of one program (``runner.run_seeds(demos=...)``), all with the
    trainer's hyperparameters (a timing: the sweep gives each lane its preset's). ``methods``
    (the trainer's method first, then guests of its program): ``n_seeds`` lanes of each, at
    ``lane_hparams``."""
    cfg = trainer.config
    t0 = time.perf_counter()
    lanes = n_seeds
    if methods is not None:
        if demos is not None:
            raise ValueError("time_trainer takes datasets or methods as lanes, not both")
        lanes = n_seeds * len(methods)
        init, chunk = compile_fns(trainer, hparams_per_seed=True)
        keys = seed_keys(list(range(n_seeds)) * len(methods))
        state = init(keys, lane_hparams(trainer, methods, n_seeds))
    elif demos is None:
        init, chunk = compile_fns(trainer)
        state = init(seed_keys(list(range(n_seeds))), trainer.default_hparams)
    else:
        init, chunk = compile_fns(trainer, demos_per_seed=True)
        lanes = n_seeds * demos.obs.shape[0]
        per_lane = jax.tree_util.tree_map(lambda x: jnp.repeat(x, n_seeds, axis=0), demos)
        keys = seed_keys(list(range(n_seeds)) * demos.obs.shape[0])
        state = init(keys, trainer.default_hparams, per_lane)
    state, m = chunk(state, jnp.int32(0))
    jax.block_until_ready(m)
    first = time.perf_counter() - t0
    start = warm_chunks(cfg)
    for c in range(1, start):
        state, m = chunk(state, jnp.int32(c))
    jax.block_until_ready(m)
    times = []  # each timed chunk's seconds, waited for one by one: their spread is the noise
    for c in range(start, start + n_chunks):
        t1 = time.perf_counter()
        state, m = chunk(state, jnp.int32(c))
        jax.block_until_ready(m)
        times.append(time.perf_counter() - t1)
    steady = sum(times) / n_chunks
    steps = cfg.iterations_per_chunk * cfg.n_envs
    return {
        "seeds": n_seeds,
        "lanes": lanes,
        "compile_plus_first_chunk_s": round(first, 2),
        "steady_s_per_chunk": round(steady, 4),
        "chunk_s": [round(t, 4) for t in times],
        "env_steps_per_chunk": steps,
        "env_steps_per_s_per_seed": round(steps / steady, 1),
        "env_steps_per_s_total": round(lanes * steps / steady, 1),
    }


def phase_split(rows: dict[str, dict], preset: TrainConfig) -> dict:
    """Seconds per 1e5 env steps (per seed-batch) of each phase, from the variant rows.

    The reward-model phase is measured once per chunk and charged once per the preset's
    ``aug_every_env_steps``; the others scale with env steps. A phase needs its variant's row
    and the one before (``full`` needs ``disc``); those it cannot split off are listed under
    ``not_measured`` and left out of the preset's rates. A phase whose variant ran faster than
    the one before it (a negative share: the timing's noise is larger than the phase; the GPU
    census of 2026-12-24 timed PAIL faster than MCE-IRL) is listed under ``within_noise``.
    """
    steps = rows["env"]["env_steps_per_chunk"]
    t = {v: rows[v]["steady_s_per_chunk"] for v in VARIANTS if v in rows}
    per = 1e5 / steps
    split = {"env": t["env"] * per}
    if "sac" in t:
        split["sac"] = (t["sac"] - t["env"]) * per
    if "disc" in t:
        split["disc"] = (t["disc"] - t["sac"]) * per
    if "full" in t and "disc" in t:  # without the disc row the reward model can't be split off
        round_s = t["full"] - t["disc"]
        split["reward_model"] = round_s * 1e5 / preset.aug_every_env_steps
        split["reward_model_round_s"] = round_s
    phases = [k for k in ("env", "sac", "disc", "reward_model") if k in split]
    total = sum(split[k] for k in phases)
    seeds = rows["env"]["seeds"]
    return {
        "seeds": seeds,
        "s_per_1e5_env_steps": {k: round(v, 3) for k, v in split.items()},
        "fraction": {k: round(split[k] / total, 3) for k in phases},
        "preset_env_steps_per_s_per_seed": round(1e5 / total, 1),
        "preset_env_steps_per_s_total": round(seeds * 1e5 / total, 1),
        # phases the rows could not split off, so left out of the rates above
        "not_measured": [k for k in ("sac", "disc", "reward_model") if k not in split],
        "within_noise": [k for k in phases if split[k] < 0],
    }


def _device_put_replicated(x, devices):
    """``jax.device_put_replicated`` (removed in jax 0.10; brax 0.14.2's SAC still calls it):
    ``x`` stacked once per device on a leading axis, that axis laid out over ``devices``."""
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    sharding = NamedSharding(Mesh(np.array(devices), ("d",)), PartitionSpec("d"))
    stack = lambda a: jnp.stack([jnp.asarray(a)] * len(devices))
    return jax.tree_util.tree_map(lambda a: jax.device_put(stack(a), sharding), x)


def brax_reference(task: str, cfg: TrainConfig, lr: float, n_chunks: int) -> dict:
    """brax's SAC on the same brax env (and solver), envs, updates per vectorised step, batch,
    hidden sizes and discount; one seed. Epoch = one of our chunks of env steps."""
    from brax.training.agents.sac import networks as sac_networks
    from brax.training.agents.sac import train as brax_sac

    if not hasattr(jax, "device_put_replicated"):
        jax.device_put_replicated = _device_put_replicated
    env = envs.make(task)
    if not hasattr(env, "_env"):
        raise ValueError(f"task {task!r} is not a brax env; no brax SAC reference")
    n, ipc = cfg.n_envs, cfg.iterations_per_chunk
    warmup = _round_up(cfg.sac_batch, n)
    epochs = n_chunks + 2
    stamps: list[float] = []
    sps: list[float] = []

    def progress(step, metrics):
        stamps.append(time.perf_counter())
        if "training/sps" in metrics:
            sps.append(float(metrics["training/sps"]))

    t0 = time.perf_counter()
    brax_sac.train(
        environment=env._env,
        num_timesteps=warmup + epochs * n * ipc,
        episode_length=env.episode_length,
        num_envs=n,
        num_eval_envs=cfg.n_eval_envs,
        learning_rate=lr,
        discounting=cfg.discount,
        batch_size=cfg.sac_batch,
        num_evals=epochs + 1,
        min_replay_size=warmup,
        max_replay_size=min(cfg.replay_capacity, warmup + epochs * n * ipc),
        grad_updates_per_step=cfg.n_policy_updates,
        deterministic_eval=True,
        network_factory=functools.partial(
            sac_networks.make_sac_networks, hidden_layer_sizes=tuple(cfg.actor_hidden)
        ),
        progress_fn=progress,
    )
    # stamps: [initial eval, after epoch 1 (compile), after epoch 2, ...]. Throughput is brax's
    # own per-epoch measure (training only) over the epochs after the first: its evaluation
    # between epochs took ~18 s each on CPU (a recompile, we think; not checked), so the wall
    # time between callbacks, kept as ``wall_s_per_chunk_with_eval``, would flatter us. Ours
    # includes our evaluation, so the ratios are conservative for pail-jax.
    wall = [b - a for a, b in itertools.pairwise(stamps[2:])]
    steps = n * ipc
    steady_sps = sum(sps[1:]) / len(sps[1:])
    return {
        "variant": "brax_sac",
        "seeds": 1,
        "compile_plus_first_chunk_s": round(stamps[1] - t0, 2),
        "steady_s_per_chunk": round(steps / steady_sps, 4),
        "env_steps_per_chunk": steps,
        "env_steps_per_s_per_seed": round(steady_sps, 1),
        "env_steps_per_s_total": round(steady_sps, 1),
        "wall_s_per_chunk_with_eval": round(sum(wall) / len(wall), 4),
        "brax_training_sps": [round(s, 1) for s in sps],
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--task", default="gridworld")
    p.add_argument("--dataset", default="M")
    p.add_argument("--chunks", type=int, default=2, help="timed chunks per variant")
    p.add_argument(
        "--iterations",
        type=int,
        default=None,
        help="iterations per chunk (default: the preset's; 100 on CPU for locomotion presets)",
    )
    p.add_argument("--seeds", default="1,5")
    p.add_argument("--variants", default=",".join(VARIANTS))
    p.add_argument(
        "--brax", action="store_true", help="add brax's SAC as a reference (brax tasks only)"
    )
    p.add_argument(
        "--datasets",
        default=None,
        help="e.g. L,M,H: also time the full variant with these datasets x each seed count as "
        "lanes of one program, against the same seeds of --dataset alone",
    )
    p.add_argument(
        "--methods",
        default=None,
        help="e.g. pail,mce_irl: also time the full variant with each seed count of every one "
        "of these methods as lanes of PAIL's program (methods.AS_LANE_OF), against PAIL's "
        "seeds alone",
    )
    p.add_argument(
        "--no-eval",
        action="store_true",
        help="time the variants and levers without their evaluation (eval_points=0): the "
        "training alone, as brax's own steps/s count it",
    )
    p.add_argument(
        "--eval-points",
        default=None,
        help="e.g. 0,1,5: also time the full variant with this many evaluations per chunk "
        "(0: none, the training alone), in the same process",
    )
    p.add_argument(
        "--levers",
        default=None,
        help="e.g. presample_batches,scan_updates=false: also time the full variant with each "
        "of these switches of TrainConfig on (or set to =true/=false), in the same process "
        f"(before/after rows); or a lever of the code switched off ({', '.join(CODE_LEVERS)}: "
        "name=false); a+b: several together, one row",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="change the preset for every variant and brax's reference, as experiments.run's "
        "--set (e.g. critic_vmap=true, to time the SAC-only variant with it against brax's); "
        "the rows name it",
    )
    p.add_argument("--out", default=None, help="JSON lines file (default bench/<task>.jsonl)")
    args = p.parse_args(argv)
    try:
        if args.task not in PRESETS:
            raise ValueError(f"no benchmark for task {args.task!r}; valid: {', '.join(PRESETS)}")
        variants = args.variants.split(",")
        if bad := [v for v in variants if v not in VARIANTS]:
            raise ValueError(f"unknown variants {bad}; valid: {', '.join(VARIANTS)}")
        seed_counts = [int(s) for s in args.seeds.split(",")]
        if args.chunks < 1 or min(seed_counts) < 1:
            raise ValueError("--chunks and every --seeds count must be >= 1")
        if args.levers and "full" not in variants:
            raise ValueError(  # a lever's row is the full variant with it, against full's row
                "--levers times the full variant with each change against its row: include "
                "full in --variants (to change the SAC-only variant, --set the switch)"
            )
        if (
            args.brax
            and args.task in envs.MUJOCO_TASKS
            and ("sac" not in variants or 1 not in seed_counts)
        ):
            raise ValueError(  # brax's reference: one seed, against our rows at one seed
                "--brax runs one seed of brax's SAC against our sac row at one seed: include "
                "sac in --variants and 1 in --seeds"
            )
        env = envs.make(args.task)
        if args.brax and args.task not in envs.MUJOCO_TASKS:
            print(f"note: {args.task} is not a brax env; no brax SAC reference", flush=True)
            args.brax = False
        preset, hp = apply_overrides(*PRESETS[args.task]("pail", args.dataset), args.set)
        iterations = args.iterations or preset.iterations_per_chunk
        big = preset.iterations_per_chunk * preset.n_envs > CPU_CHUNK_ENV_STEPS
        if args.iterations is None and jax.default_backend() == "cpu" and big:
            iterations = 100
        demos = load_env_demos(env, dataset_path(args.task, args.dataset), preset.n_demos)
        lane_demos = None
        if args.datasets:
            if "full" not in variants:
                raise ValueError("--datasets times the full variant: include it in --variants")
            names = args.datasets.split(",")
            for d in names:
                check_dataset(args.task, d)
            sets = [load_env_demos(env, dataset_path(args.task, d), preset.n_demos) for d in names]
            lane_demos = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *sets)
        lane_methods = args.methods.split(",") if args.methods else None
        if lane_methods:
            if "full" not in variants:
                raise ValueError("--methods times the full variant: include it in --variants")
            if args.datasets:
                raise ValueError("--methods and --datasets: time one kind of lanes at a time")
            if lane_methods[0] != "pail" or len(set(lane_methods)) != len(lane_methods):
                raise ValueError("--methods: pail first, then distinct guests of its program")
            for m in lane_methods[1:]:
                method_spec(m)  # an unknown name is refused with the valid ones
                if AS_LANE_OF.get(m, (None,))[0] != "pail":
                    guests = [g for g, (h, _) in AS_LANE_OF.items() if h == "pail"]
                    raise ValueError(
                        f"{m} is not a lane of PAIL's program; its guests: {', '.join(guests)}"
                    )
        trainers = {}
        evals = 0 if args.no_eval else 1
        for v in variants:
            cfg = variant_config(preset, v, iterations, args.chunks, evals)
            trainers[v] = make_train(cfg, env, None if cfg.method == "sac" else demos, hp)
        # the full variant with one change each: a lever switched on, or K evaluations
        extras = []
        for lever in args.levers.split(",") if args.levers else []:
            change, code = lever_change(lever, preset)
            extras.append(({"lever": lever}, {**change, "eval_points": evals}, code))
        for k in [int(x) for x in args.eval_points.split(",")] if args.eval_points else []:
            extras.append(({"eval_points": k}, {"eval_points": k}, None))
        full = variant_config(preset, "full", iterations, args.chunks)
        extras = [(tag, make_train(dataclasses.replace(full, **change), env, demos, hp), code)
                  for tag, change, code in extras]  # fmt: skip
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    meta = row_meta(args, preset, iterations, argv)
    out = pathlib.Path(args.out or f"bench/{args.task}.jsonl")
    out.parent.mkdir(parents=True, exist_ok=True)

    def emit(row: dict) -> None:
        with out.open("a") as f:
            f.write(json.dumps({**meta, **row}) + "\n")

    print(f"{args.task} on {meta['hardware']} ({meta['date']}), {iterations} iterations/chunk")
    print("| variant | lanes | compile + first chunk (s) | env steps/s per seed | total |")
    print("| --- | --- | --- | --- | --- |")
    table = lambda r: print(
        f"| {r['variant']} {r.get('datasets', '')} | {r.get('lanes', r['seeds'])} | "
        f"{r['compile_plus_first_chunk_s']} | "
        f"{r['env_steps_per_s_per_seed']} | {r['env_steps_per_s_total']} |",
        flush=True,
    )
    splits, timed = [], {}
    for s in seed_counts:
        rows = {}
        for v in variants:
            rows[v] = timed[(v, s)] = {"variant": v, **time_trainer(trainers[v], s, args.chunks)}
            emit(rows[v])
            table(rows[v])
        no_eval = None  # the 0-evaluation row, once timed: the others' evaluation share
        for tag, trainer, code in extras:
            with code_lever_off(code):  # traced inside: a code lever's off setting
                row = {"variant": "full", **tag, **time_trainer(trainer, s, args.chunks)}
            t = row["steady_s_per_chunk"]
            if "lever" in tag and "full" in rows:
                row["speedup_vs_full"] = round(rows["full"]["steady_s_per_chunk"] / t, 3)
            if tag.get("eval_points") == 0:
                no_eval = t
            elif "eval_points" in tag and no_eval is not None:
                row["eval_share_of_chunk"] = round((t - no_eval) / t, 4)
            emit(row)
            lever, k = tag.get("lever"), tag.get("eval_points")
            table(row | {"variant": f"full + {lever}" if lever else f"full, {k} eval points"})
        if lane_demos is not None:
            row = time_trainer(trainers["full"], s, args.chunks, lane_demos)
            row = {"variant": "full", "datasets": args.datasets, **row}
            row["wall_ratio_to_one_dataset"] = round(
                row["steady_s_per_chunk"] / rows["full"]["steady_s_per_chunk"], 3
            )
            emit(row)
            table(row)
            print(f"{args.datasets} x {s} seeds: {row['wall_ratio_to_one_dataset']}x the "
                  f"steady time of {args.dataset} x {s}", flush=True)  # fmt: skip
        if lane_methods:
            row = time_trainer(trainers["full"], s, args.chunks, methods=lane_methods)
            row = {"variant": "full", "methods": args.methods, **row}
            row["wall_ratio_to_one_method"] = round(
                row["steady_s_per_chunk"] / rows["full"]["steady_s_per_chunk"], 3
            )
            emit(row)
            table(row | {"variant": f"full, {args.methods}"})
            print(f"{args.methods} x {s} seeds: {row['wall_ratio_to_one_method']}x the "
                  f"steady time of pail x {s}", flush=True)  # fmt: skip
        if "env" in rows:
            split = phase_split(rows, preset)
            emit({"variant": "split", **split})
            splits.append(split)
    if args.brax:
        ref = brax_reference(args.task, trainers["sac"].config, float(hp.lr_actor), args.chunks)
        for name in ("sac", "full"):
            if (name, 1) in timed:
                ours = timed[(name, 1)]["env_steps_per_s_per_seed"]
                ref[f"ratio_{name}_to_brax"] = round(ours / ref["env_steps_per_s_per_seed"], 3)
        emit(ref)
        table(ref)
        print({k: v for k, v in ref.items() if k.startswith("ratio")})
    for split in splits:
        print(f"phase split, {split['seeds']} seed(s), s per 1e5 env steps:", end=" ")
        print(split["s_per_1e5_env_steps"], "->", split["preset_env_steps_per_s_per_seed"], end="")
        missing = split["not_measured"]
        print(" env steps/s per seed at the preset schedule", end="")
        print(f", without {', '.join(missing)} (not measured)" if missing else "")
    return 0 if all(math.isfinite(x["preset_env_steps_per_s_total"]) for x in splits) else 1


if __name__ == "__main__":
    sys.exit(main())
