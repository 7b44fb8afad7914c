"""``python -m experiments.bench --task gridworld``: train-step throughput, compile time apart.

For 1 and for 5 vmapped seeds, times the first chunk call (compile + run) and then ``--chunks``
steady-state chunk calls of the GridWorld PAIL preset, and reports env steps/s per seed and in
total. Results are appended to ``bench/<task>.jsonl`` and printed as a table.
"""

import argparse
import datetime
import json
import pathlib
import sys
import time

import jax
import jax.numpy as jnp

import envs
from experiments.demos import dataset_path, load_env_demos
from experiments.run import PRESETS, hardware
from pail_jax.runner import compile_fns, seed_keys
from pail_jax.train import make_train


def bench_one(trainer, n_seeds: int, n_chunks: int) -> dict:
    cfg = trainer.config
    t0 = time.perf_counter()
    init, chunk = compile_fns(trainer)
    state = init(seed_keys(list(range(n_seeds))), trainer.default_hparams)
    state, m = chunk(state, jnp.int32(0))
    jax.block_until_ready(m)
    first = time.perf_counter() - t0
    t1 = time.perf_counter()
    for c in range(1, n_chunks + 1):
        state, m = chunk(state, jnp.int32(c))
    jax.block_until_ready(m)
    steady = time.perf_counter() - t1
    steps = n_chunks * cfg.iterations_per_chunk * cfg.n_envs
    return {
        "seeds": n_seeds,
        "compile_plus_first_chunk_s": round(first, 2),
        "steady_s": round(steady, 3),
        "env_steps_per_s_per_seed": round(steps / steady, 1),
        "env_steps_per_s_total": round(n_seeds * steps / steady, 1),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--task", default="gridworld")
    p.add_argument("--method", default="pail")
    p.add_argument("--chunks", type=int, default=4)
    p.add_argument("--seeds", default="1,5")
    args = p.parse_args(argv)
    if args.task not in PRESETS:
        print(
            f"error: no benchmark for task {args.task!r}; valid: {', '.join(PRESETS)}",
            file=sys.stderr,
        )
        return 2
    env = envs.make(args.task)
    cfg, hp = PRESETS[args.task](args.method)
    demos = load_env_demos(env, dataset_path(args.task, "M"), cfg.n_demos)
    trainer = make_train(cfg, env, demos, hp)
    rows = [bench_one(trainer, int(s), args.chunks) for s in args.seeds.split(",")]
    meta = {
        "task": args.task,
        "method": args.method,
        "hardware": hardware(),
        "date": datetime.date.today().isoformat(),
        "command": "python -m experiments.bench " + " ".join(argv or sys.argv[1:]),
        "iterations_per_chunk": cfg.iterations_per_chunk,
        "n_envs": cfg.n_envs,
        "updates_per_iteration": {"disc": cfg.n_disc_updates, "sac": cfg.n_policy_updates},
    }
    out = pathlib.Path("bench") / f"{args.task}.jsonl"
    out.parent.mkdir(exist_ok=True)
    with out.open("a") as f:
        for r in rows:
            f.write(json.dumps({**meta, **r}) + "\n")
    print(f"{args.task} {args.method} on {meta['hardware']} ({meta['date']})")
    print("| seeds | compile + first chunk (s) | env steps/s per seed | env steps/s total |")
    print("| --- | --- | --- | --- |")
    for r in rows:
        print(
            f"| {r['seeds']} | {r['compile_plus_first_chunk_s']} | "
            f"{r['env_steps_per_s_per_seed']} | {r['env_steps_per_s_total']} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
