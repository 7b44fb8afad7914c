"""``python -m experiments.sweep --task gridworld --field beta --values 3,10,30,100``.

Trains one run per value of a traced hyperparameter (a *lane*; the same seed for every value
unless ``--seeds`` gives one per value), all vmapped in one compiled program through
``pail_jax.runner.run_seeds``, and keeps it as ``experiments.run`` keeps a run: in
``results/sweeps/<task>-<method>-<field>/`` (``--out``), where a fresh sweep is refused if
another run is there (``--overwrite`` moves it aside), checkpointed every
``--checkpoint-every`` chunks, on SIGINT/SIGTERM and at ``--max-wall`` (exit 75), and continued
by the same command plus ``--resume``. It writes:

- ``run_config.json``: the task, method, dataset, field, values, seeds, config and
  hyperparameters (``--resume`` refuses a change to any of them);
- ``metrics.jsonl``: a row per chunk and lane (``lane``, the field's value, ``seed``, then
  every metric of the chunk, ``eval/*`` and ``train/*`` included);
- ``timing.jsonl`` (a row per chunk: command, hardware, date, wall seconds),
  ``tensorboard/<field>=<value>-seed<seed>/`` and ``checkpoints/``;
- at the end, ``summary.json``: per lane the last evaluation and the mean of the last three
  (the paper's rule), with the command, hardware, versions, date and wall time.

(Sweeps before 2026-12-17 appended their evaluations to ``results/sweeps/<...>.jsonl``.)
"""

import dataclasses
import json
import pathlib
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import envs
from experiments.demos import dataset_path, load_env_demos
from pail_jax.algorithms.methods import method_spec
from pail_jax.checkpoint import Checkpointer
from pail_jax.cli import SweepArgs, module_main
from pail_jax.config import Hyperparams, apply_overrides
from pail_jax.metrics import (
    JsonlWriter,
    TensorBoardWriter,
    invocation_stamp,
    invocations,
    keep_rows,
    read_jsonl,
    versions,
)
from pail_jax.presets import PRESETS
from pail_jax.runner import (
    ChunkStops,
    Interrupt,
    WallBudget,
    open_run_dir,
    restore_latest,
    run_seeds,
)
from pail_jax.train import Trainer, make_train

# What a sweep writes into its folder: a fresh sweep is refused where any of them exists.
SWEEP_FILES = ("run_config.json", "metrics.jsonl", "timing.jsonl", "summary.json", "checkpoints")


def main(argv: list[str] | None = None) -> int:
    """``python -m experiments.sweep``: the flags of ``pail-jax sweep`` (``cli.SweepArgs``)."""
    return module_main("sweep", argv, execute)


def build(args: SweepArgs) -> tuple[Trainer, Hyperparams, list[int], dict]:
    """``(trainer, per-lane hyperparameters [V], seeds [V], run record)``; raises
    ``ValueError`` (one sentence) for bad input, before anything compiles."""
    values = list(args.values)
    if not values:
        raise ValueError("--values needs at least one value")
    seeds = list(args.seeds) or [0] * len(values)
    if len(seeds) != len(values):
        raise ValueError(f"--seeds needs one seed per value ({len(values)})")
    args.control.validate(args.keep)
    if method_spec(args.method).policy_reward == "regression":
        raise ValueError(
            "SSRR's reward nets come from an AIRL run (experiments.run --methods ssrr); "
            "a sweep would start them untrained: sweep airl instead"
        )
    env = envs.make(args.task)
    cfg, hp = apply_overrides(*PRESETS[args.task](args.method, args.dataset), list(args.set))
    if args.field not in {f.name for f in dataclasses.fields(hp)} - {"teacher"}:
        raise ValueError(f"--field {args.field!r} is not a traced hyperparameter")
    if cfg.host_queries:
        raise ValueError("a sweep's queries are answered in the step: leave host_queries off")
    for v in values:
        hp.replace(**{args.field: v}).validate()
    demos = None
    if method_spec(args.method).needs_demos:
        demos = load_env_demos(env, dataset_path(args.task, args.dataset), cfg.n_demos)
    trainer = make_train(cfg, env, demos, hp)
    base = trainer.default_hparams
    stacked = jax.tree_util.tree_map(lambda x: jnp.stack([x] * len(values)), base)
    stacked = stacked.replace(**{args.field: jnp.asarray(values, jnp.float32)})
    run = {
        "task": args.task,
        "method": args.method,
        "dataset": args.dataset,
        "field": args.field,
        "values": values,
        "seeds": seeds,
        "config": json.loads(json.dumps(dataclasses.asdict(cfg))),
        "hparams": json.loads(json.dumps(jax.tree_util.tree_map(float, dataclasses.asdict(base)))),
    }
    return trainer, stacked, seeds, run


def execute(args: SweepArgs, argv: list[str]) -> int:
    """Run (or continue) the sweep ``args`` asks for; returns the exit status."""
    try:
        trainer, stacked, seeds, run = build(args)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    out = pathlib.Path(args.out or f"results/sweeps/{args.task}-{args.method}-{args.field}")
    metrics_path, timing_path = out / "metrics.jsonl", out / "timing.jsonl"
    try:
        open_run_dir(
            out,
            run,
            config="run_config.json",
            markers=SWEEP_FILES,
            fresh=("metrics.jsonl", "timing.jsonl"),
            resume=args.control.resume,
            overwrite=args.control.overwrite,
            cli="experiments.sweep",
            what="sweep",
        )
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2

    cfg, field, values = trainer.config, args.field, list(args.values)
    ckpt = Checkpointer(out / "checkpoints", keep=args.keep)
    state, start = None, 0
    if args.control.resume:
        restored = restore_latest(trainer, seeds, ckpt, stacked)
        if restored is not None:
            start, state = restored
        keep_rows(metrics_path, lambda r: r["chunk"] < start)
    lanes = [{"lane": i, field: v} for i, v in enumerate(values)]
    writer = JsonlWriter(metrics_path, append=True)
    names = [f"{field}={v:g}-seed{s}" for v, s in zip(values, seeds, strict=True)]
    tensorboard = TensorBoardWriter(
        [out / "tensorboard" / name for name in names],
        purge_step=start * cfg.iterations_per_chunk * cfg.n_envs,
    )
    timing_log = JsonlWriter(timing_path, append=True)
    stamp = invocation_stamp(timing_path, "experiments.sweep", argv) | {"method": args.method}
    t_start = time.perf_counter()
    out_of_time = WallBudget(args.control.max_wall, t_start)

    with Interrupt() as interrupt:
        stops = ChunkStops(
            ckpt, cfg.n_chunks, args.control.checkpoint_every, interrupt, out_of_time
        )

        def on_chunk(c: int, s, host: dict[str, np.ndarray]) -> None:
            writer.write_chunk(c, host, seeds, lanes)
            tensorboard.write_chunk(host)
            stops.after_chunk(c, s)
            wall = round(time.perf_counter() - t_start, 1)
            timing_log.write(stamp | {"chunk": c, "env_steps": int(host["env_steps"][0]),
                                      "wall_s": wall})  # fmt: skip
            print(f"chunk {c + 1}/{cfg.n_chunks} {field} -> {_evals(host, values)}", flush=True)

        try:
            _, _, timing = run_seeds(
                trainer,
                seeds,
                stacked,
                hparams_per_seed=True,
                on_chunk=on_chunk,
                progress=not args.control.no_progress,
                desc=f"{args.task}/{args.method} {field} x{len(values)}",
                state=state,
                start_chunk=start,
                stop=stops,
            )
        finally:
            ckpt.close()
            tensorboard.close()
        status = stops.exit_status()
        if status is not None:
            return status
    final = final_rows(read_jsonl(metrics_path), field, len(values), cfg.n_chunks)
    if final is None:
        print(f"error: {metrics_path} lacks the last chunk's rows although the sweep's "
              "checkpoint is complete (an older copy of the file?); no summary written",
              file=sys.stderr)  # fmt: skip
        return 4
    summary = {
        "task": args.task,
        "method": args.method,
        "dataset": args.dataset,
        "field": field,
        "values": values,
        "seeds": seeds,
        "command": stamp["command"],
        "hardware": stamp["hardware"],
        "versions": versions(),
        "date": stamp["date"],
        "wall_s": time.perf_counter() - t_start,
        "timing": timing,
        "invocations": invocations(read_jsonl(timing_path)),
        "final": final,
        "run": run,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"results in {out}/")
    return 0


def final_rows(rows: list[dict], field: str, n_lanes: int, n_chunks: int) -> list[dict] | None:
    """Per lane of a sweep over ``field``: its value, seed and env steps, each ``eval/*``
    metric's last value and the mean of its last three (``<name>_last3``); ``None`` if a lane
    lacks the last chunk's row."""
    final = []
    for lane in range(n_lanes):
        mine = sorted((r for r in rows if r["lane"] == lane), key=lambda r: r["chunk"])
        if not mine or mine[-1]["chunk"] != n_chunks - 1:
            return None
        head = {k: mine[-1][k] for k in ("lane", field, "seed", "env_steps")}
        evals = [k for k in mine[-1] if k.startswith("eval/")]
        final.append(
            head
            | {k: mine[-1][k] for k in evals}
            | {f"{k}_last3": float(np.mean([r[k] for r in mine[-3:]])) for k in evals}
        )
    return final


def _evals(host: dict[str, np.ndarray], values: list[float]) -> str:
    """The chunk's evaluation per value, for the log line."""
    if "eval/arrival_rate" in host:
        arr, out = 100 * host["eval/arrival_rate"], 100 * host["eval/out_rate"]
        return "arrival/out %: " + ", ".join(
            f"{v:g}: {arr[i]:.1f}/{out[i]:.1f}" for i, v in enumerate(values)
        )
    return "eval return: " + ", ".join(
        f"{v:g}: {host['eval/return'][i]:.1f}" for i, v in enumerate(values)
    )


if __name__ == "__main__":
    sys.exit(main())
