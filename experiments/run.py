"""``python -m experiments.run --task gridworld``: PAIL and its baselines, seeds vmapped.

For each method, all seeds train in one compiled program (``pail_jax.runner``). Writes
``results/<task>/``: ``metrics.jsonl`` (every chunk and seed), ``summary.json`` (final table,
timing, hardware, command) and, for GridWorld, ``table.md`` and ``reward_maps.png``.
"""

import argparse
import dataclasses
import datetime
import json
import os
import pathlib
import sys
import time

import jax
import numpy as np

import envs
from experiments.demos import DemoFileError, dataset_path, load_demos
from pail_jax.config import METHODS, gridworld_preset
from pail_jax.metrics import JsonlWriter
from pail_jax.runner import run_seeds, take_seed
from pail_jax.train import make_train

PRESETS = {"gridworld": gridworld_preset}
DATASETS = {"gridworld": ("M",)}


def hardware() -> str:
    dev = jax.devices()[0]
    return f"{dev.platform}:{dev.device_kind}, {os.cpu_count()} cpus, jax {jax.__version__}"


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--task", required=True)
    p.add_argument("--dataset", default="M")
    p.add_argument("--methods", default="pail,mce_irl")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--steps", type=int, default=None, help="env steps per seed (preset default)")
    p.add_argument("--out", default=None, help="results directory (default results/<task>)")
    p.add_argument("--no-progress", action="store_true")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        if args.task not in PRESETS:
            raise ValueError(
                f"unknown task {args.task!r} for experiments; valid tasks: {', '.join(PRESETS)}"
            )
        if args.dataset not in DATASETS[args.task]:
            raise ValueError(
                f"unknown dataset {args.dataset!r} for {args.task}; valid datasets: "
                f"{', '.join(DATASETS[args.task])}"
            )
        methods = [m for m in args.methods.split(",") if m]
        bad = [m for m in methods if m not in METHODS]
        if bad:
            raise ValueError(
                f"unknown method(s) {', '.join(bad)}; valid methods: {', '.join(METHODS)}"
            )
        if args.seeds < 1:
            raise ValueError(f"--seeds must be at least 1, got {args.seeds}")
        env = envs.make(args.task)
        trainers = {}
        for method in methods:
            cfg, hp = PRESETS[args.task](method)
            if args.steps is not None:
                cfg = dataclasses.replace(cfg, total_env_steps=args.steps)
            demos = load_demos(
                dataset_path(args.task, args.dataset),
                obs_size=env.obs_size,
                action_size=env.action_size,
                max_len=env.episode_length,
                n=cfg.n_demos,
            )
            trainers[method] = make_train(cfg, env, demos, hp)
    except (ValueError, DemoFileError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2

    out = pathlib.Path(args.out or f"results/{args.task}")
    out.mkdir(parents=True, exist_ok=True)
    writer = JsonlWriter(out / "metrics.jsonl")
    seeds = list(range(args.seeds))
    finals, timings, final_states = {}, {}, {}
    t_start = time.perf_counter()
    for method, trainer in trainers.items():
        state, history, timing = run_seeds(
            trainer,
            seeds,
            on_chunk=lambda c, s, m, method=method: writer.write_chunk(c, m, seeds, method=method),
            progress=not args.no_progress,
            desc=f"{args.task}/{method} x{len(seeds)} seeds",
        )
        finals[method] = history[-1]
        timings[method] = timing
        final_states[method] = (trainer, take_seed(state, 0))
    wall = time.perf_counter() - t_start

    card = json.loads(dataset_path(args.task, args.dataset).with_suffix(".json").read_text())
    summary = {
        "task": args.task,
        "dataset": args.dataset,
        "seeds": seeds,
        "env_steps_per_seed": next(iter(trainers.values())).config.total_env_steps,
        "command": "python -m experiments.run "
        + " ".join(argv if argv is not None else sys.argv[1:]),
        "hardware": hardware(),
        "date": datetime.date.today().isoformat(),
        "wall_s": wall,
        "timing": timings,
        "final": {m: {k: np.asarray(v).tolist() for k, v in f.items()} for m, f in finals.items()},
        "configs": {m: dataclasses.asdict(t.config) for m, t in trainers.items()},
    }
    if args.task == "gridworld":
        from experiments.gridworld_report import format_table, plot_reward_maps, table_rows

        table = format_table(table_rows(card, finals))
        (out / "table.md").write_text(table + "\n")
        summary["table"] = table
        plot_reward_maps(
            out / "reward_maps.png",
            env,
            {
                m: (t.networks.actor.apply, s.sac.actor, t.networks.disc.apply, s.disc_params)
                for m, (t, s) in final_states.items()
                if m != "sac"
            },
        )
        print(table)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"wall time {wall:.1f} s on {summary['hardware']}; results in {out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
