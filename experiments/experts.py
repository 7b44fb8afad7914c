"""``python -m experiments.experts --task hopper``: an expert by our SAC on the oracle reward.

Writes ``experts/<task>/`` (or ``--out``):
  - ``snapshots/<env_steps>/``: the actor parameters after every chunk (orbax);
  - ``episodes.jsonl``: the oracle return and length of every finished training episode;
  - ``metrics.jsonl``: chunk metrics (deterministic eval return, SAC losses, temperature), and
    the same scalars as TensorBoard event files in ``tensorboard/``;
  - ``summary.json``: best eval return, min/max training-episode return (the normalisation of
    Appendix D.3), schedule, timing, hardware, the command and why it stopped early, if it did;
  - ``checkpoints/``: the whole train state (networks, optimizers, replay buffer, env state,
    keys) every ``--checkpoint-every`` chunks, after the last and whenever the run stops early,
    the newest only;
  - ``expert_config.json``: the configuration, which ``--resume`` must match (but for a larger
    ``--steps``).

SIGINT/SIGTERM stop it after the chunk in flight, checkpointed, and ``--max-wall S`` after the
chunk whose duration, once more, would carry it past S seconds (``experiments.run``'s rule);
the summary is still written (exit status 128 + signal number after a signal, 75 after
``--max-wall``, as ``experiments.run``). ``--resume``
with the same arguments continues from the checkpoint: rows of later chunks are dropped from
the two JSONL files and the chunks are run again, so a run cut off mid-chunk (a device machine
taken back) loses that chunk only. ``--resume`` with a larger ``--steps`` (other arguments the
same) runs a stopped or finished expert on to the new total, as if it had been started with it
(the last chunk is checkpointed too). A run that is not resumed starts afresh in an ``--out``
that holds no run; one that holds a run is refused (exit 2) unless ``--overwrite`` moves it
aside to ``<out>.old-<date>-<time>``.

``--seeds N`` trains seeds ``--seed`` ... ``--seed + N - 1`` together, vmapped in one compiled
program (on one GPU, N seeds cost little more than one: the SAC updates are launch-bound), so
that a task whose expert depends on its seed (quadruped_walk) gets several tries in one run.
Each seed's snapshots, ``episodes.jsonl``, ``metrics.jsonl`` and ``summary.json`` then go to
``<out>/seed<s>/`` (a directory ``experiments.make_demos --experts`` takes as it is), the shared
checkpoint and configuration stay in ``<out>``, and ``<out>/summary.json`` lists every seed's
best eval return and names the best seed.
"""

import dataclasses
import json
import os
import pathlib
import signal
import sys
import time

import jax
import numpy as np
import orbax.checkpoint as ocp

import envs
from pail_jax.checkpoint import Checkpointer
from pail_jax.cli import ExpertsArgs, module_main
from pail_jax.config import apply_overrides, with_legacy_fields
from pail_jax.metrics import (
    JsonlWriter,
    TensorBoardWriter,
    command_line,
    hardware,
    keep_rows,
    read_jsonl,
    versions,
)
from pail_jax.presets import expert_preset
from pail_jax.runner import (
    ChunkStops,
    Interrupt,
    WallBudget,
    open_run_dir,
    restore_latest,
    run_seeds,
)
from pail_jax.train import make_train

SNAPSHOTS = "snapshots"
CHECKPOINTS = "checkpoints"
CONFIG = "expert_config.json"
METRICS, EPISODES = "metrics.jsonl", "episodes.jsonl"


def save_actor(directory: pathlib.Path, env_steps: int, actor_params) -> None:
    """One snapshot: the actor's parameters under ``directory/<env_steps>``."""
    path = (directory / f"{env_steps:09d}").absolute()
    with ocp.StandardCheckpointer() as ckptr:
        ckptr.save(path, actor_params, force=True)


def load_actor(path: pathlib.Path, like):
    """Restore a snapshot into the structure of ``like`` (an actor parameter pytree)."""
    with ocp.StandardCheckpointer() as ckptr:
        return ckptr.restore(pathlib.Path(path).absolute(), like)


def expert_config_of(snapshot: pathlib.Path) -> dict:
    """The config an actor snapshot's expert trained with (its ``actor_hidden``, ``obs_norm``):
    from the first folder above it that holds an ``expert_config.json``, or the ``summary.json``
    a shipped expert keeps beside its ``snapshots/``, with a ``config`` in it."""
    for folder in pathlib.Path(snapshot).parents:
        for name in ("expert_config.json", "summary.json"):
            path = folder / name
            if path.exists() and "config" in (record := json.loads(path.read_text())):
                return record["config"]
    raise ValueError(f"no expert_config.json or summary.json with a config above {snapshot}")


def best_snapshot(path: pathlib.Path) -> pathlib.Path:
    """``path`` itself where it is a snapshot, else (an expert's folder, one seed or several
    vmapped) the snapshot of its best evaluation, by its ``summary.json``."""
    path = pathlib.Path(path)
    if (path / "_CHECKPOINT_METADATA").exists():
        return path
    summary_path = path / "summary.json"
    if not summary_path.exists():
        raise ValueError(f"{path} is neither an actor snapshot nor an expert folder")
    summary = json.loads(summary_path.read_text())
    if "best_dir" in summary:  # several seeds: the best one's folder, as a sibling here
        seed_dir = path / pathlib.Path(summary["best_dir"]).name
        (best,) = [s for s in summary["seeds"] if pathlib.Path(s["dir"]).name == seed_dir.name]
        steps = best["best_eval_env_steps"]
    else:
        seed_dir, steps = path, summary["best_eval_env_steps"]
    snapshot = seed_dir / SNAPSHOTS / f"{steps:09d}"
    if not snapshot.exists():
        raise ValueError(f"{path}: its best evaluation's snapshot {snapshot} is not here")
    return snapshot


def load_snapshot_actor(task: str, path: pathlib.Path):
    """``(actor, params, snapshot)``: the actor network of ``task`` with the sizes and
    ``obs_norm`` its expert trained with, restored from ``best_snapshot(path)``."""
    from pail_jax.networks import make_actor

    snapshot = best_snapshot(path)
    cfg = expert_config_of(snapshot)
    env = envs.make(task)
    actor = make_actor(
        env.obs_size, env.action_size, tuple(cfg["actor_hidden"]), cfg.get("obs_norm", False)
    )
    return actor, load_actor(snapshot, actor.init(jax.random.PRNGKey(0))), snapshot


def list_snapshots(directory: pathlib.Path) -> list[tuple[int, pathlib.Path]]:
    """``(env_steps, path)`` of every snapshot, in training order."""
    if not directory.exists():
        return []
    return sorted((int(p.name), p) for p in directory.iterdir() if p.name.isdigit())


def extended(stored: dict, given: dict) -> dict:
    """``stored`` (an ``expert_config.json`` record) with ``given``'s step count where
    ``given`` only runs the same expert longer (``--resume --steps`` larger than before).

    The ``sac`` chunk does not depend on the total: chunks beyond the stored end continue the
    run exactly as a longer run from the start would have. A shorter count is left as stored, so
    that ``resume_conflict`` names it.
    """
    fields = ("total_env_steps", "aug_every_env_steps")
    old, new = stored["config"], given["config"]
    if new["total_env_steps"] < old["total_env_steps"] or old["method"] != "sac":
        return stored
    return {**stored, "config": {**old, **{k: new[k] for k in fields}}}


def main(argv: list[str] | None = None) -> int:
    """``python -m experiments.experts``: the flags of ``pail-jax experts``
    (``pail_jax.cli.ExpertsArgs``)."""
    return module_main("experts", argv, execute)


def execute(args: ExpertsArgs, argv: list[str]) -> int:
    """Train the expert ``args`` asks for (``argv`` goes into the records); the exit status."""
    try:
        args.control.validate()
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for flag, value in (("--seeds", args.seeds), ("--steps", args.steps)):
        if value is not None and value < 1:
            print(f"error: {flag} must be at least 1, got {value}", file=sys.stderr)
            return 2
    if args.seed < 0:  # PRNGKey(-1) is PRNGKey(2**32 - 1)
        print(f"error: --seed must be >= 0, got {args.seed}", file=sys.stderr)
        return 2
    seeds = [args.seed + i for i in range(args.seeds)]
    if args.task not in envs.names() or args.task == "gridworld":
        print(f"error: no expert for task {args.task!r}", file=sys.stderr)
        return 2
    cfg, hp = expert_preset(args.task)
    changes = {}
    if args.steps is not None:
        changes["total_env_steps"] = changes["aug_every_env_steps"] = args.steps
    if args.chunk is not None:
        changes["iterations_per_chunk"] = args.chunk
    cfg = dataclasses.replace(cfg, **changes)
    try:
        cfg, hp = apply_overrides(cfg, hp, args.set)
        cfg.validate()
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    out = pathlib.Path(args.out or f"experts/{args.task}")
    try:
        env = envs.make(args.task, args.solver)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    trainer = make_train(cfg, env, None, hp)
    record = json.loads(
        json.dumps(
            {
                "task": args.task,
                "seed": args.seed if len(seeds) == 1 else seeds,
                "config": dataclasses.asdict(cfg),
                "hparams": {
                    k: float(v) for k, v in dataclasses.asdict(hp).items() if k != "teacher"
                },
                "solver": dataclasses.asdict(env.solver) if hasattr(env, "solver") else None,
            }
        )
    )
    # One directory per seed: ``out`` itself for a single seed (the layout of every expert run
    # so far), ``out/seed<s>`` for several.
    dirs = [out] if len(seeds) == 1 else [out / f"seed{s}" for s in seeds]
    state, start, previous = None, 0, [[] for _ in seeds]
    try:
        # An older run's files would mix with this one's (one of another seed count too).
        open_run_dir(
            out,
            record,
            config=CONFIG,
            markers=(CONFIG, CHECKPOINTS, SNAPSHOTS, METRICS, EPISODES, "summary.json", "seed0"),
            fresh=tuple(str(d.relative_to(out) / n) for d in dirs for n in (METRICS, EPISODES)),
            resume=args.control.resume,
            overwrite=args.control.overwrite,
            cli="experiments.experts",
            what="expert run",
            stored_as=lambda stored: extended(with_legacy_fields(stored, record), record),
        )
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    ckpt = Checkpointer(out / CHECKPOINTS, keep=1)
    if args.control.resume:
        (out / CONFIG).write_text(json.dumps(record, indent=2) + "\n")  # a longer run's --steps
        restored = restore_latest(trainer, seeds, ckpt)
        if restored is None:
            ckpt.close()
            print(f"error: --resume: no checkpoint in {out / CHECKPOINTS}", file=sys.stderr)
            return 2
        start, state = restored
        done_steps = start * cfg.iterations_per_chunk * cfg.n_envs
        if start >= cfg.n_chunks:  # leave the finished run's files and summary as they are
            print(
                f"{out} already holds all {done_steps} env steps: nothing to train "
                "(a larger --steps extends it)",
                file=sys.stderr,
            )
            ckpt.close()
            return 0
        for k, d in enumerate(dirs):
            keep_rows(d / METRICS, lambda r: r["chunk"] < start)
            keep_rows(d / EPISODES, lambda r, n=done_steps: r["env_steps"] <= n)
            if (d / "summary.json").exists():
                previous[k] = json.loads((d / "summary.json").read_text()).get("invocations", [])
    writers = [JsonlWriter(d / METRICS, append=True) for d in dirs]
    board = TensorBoardWriter(
        [d / "tensorboard" for d in dirs],
        purge_step=start * cfg.iterations_per_chunk * cfg.n_envs,
    )
    returns = [[r["return"] for r in read_jsonl(d / EPISODES)] for d in dirs]
    evals = [[(r["env_steps"], r["eval/return"]) for r in read_jsonl(d / METRICS)] for d in dirs]

    def on_chunk(c, state, host):
        ret, done = host.pop("episodes/return"), host.pop("episodes/done")  # [S, ipc, n]
        base = (c * cfg.iterations_per_chunk) * cfg.n_envs
        for k, (seed, d) in enumerate(zip(seeds, dirs, strict=True)):
            with (d / EPISODES).open("a") as f:
                for it, e in zip(*np.nonzero(done[k]), strict=False):
                    step = base + (int(it) + 1) * cfg.n_envs
                    f.write(json.dumps({"env_steps": step, "return": float(ret[k, it, e])}) + "\n")
                    returns[k].append(float(ret[k, it, e]))
            writers[k].write_chunk(c, {n: v[k : k + 1] for n, v in host.items()}, [seed])
            steps = int(host["env_steps"][k])
            evals[k].append((steps, float(host["eval/return"][k])))
            actor = jax.tree_util.tree_map(lambda x, k=k: x[k], state.sac.actor)
            save_actor(d / SNAPSHOTS, steps, actor)
        board.write_chunk(host)
        stops.after_chunk(c, state)  # the last too: ``--resume --steps`` can extend it
        if args.control.no_progress:  # one line per chunk, so a log cut short still shows the curve
            latest = [e[-1][1] for e in evals]
            line = {
                "env_steps": evals[0][-1][0],
                "eval_return": latest[0] if len(seeds) == 1 else latest,
            }
            print(json.dumps(line), flush=True)

    t0 = time.time()
    budget = WallBudget(args.control.max_wall, time.perf_counter())
    with Interrupt() as interrupt:
        stops = ChunkStops(ckpt, cfg.n_chunks, args.control.checkpoint_every, interrupt, budget)
        _, _, timing = run_seeds(
            trainer,
            seeds,
            hp,
            on_chunk=on_chunk,
            progress=not args.control.no_progress,
            desc=f"expert {args.task}",
            state=state,
            start_chunk=start,
            stop=stops,
        )
    ckpt.close()
    board.close()
    if interrupt:
        stopped_by = signal.Signals(interrupt.signum).name
    else:
        stopped_by = "max_wall" if evals[0][-1][0] < cfg.total_env_steps else None
    invocation = {
        "command": command_line("experiments.experts", argv),
        "date": time.strftime("%Y-%m-%d"),
        "hardware": hardware(),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),  # on a GPU, whether --deterministic was on
        "versions": versions(),
        "chunks": [start, len(evals[0])],
        "wall_s": time.time() - t0,
    }
    summaries = []
    for k, (seed, d) in enumerate(zip(seeds, dirs, strict=True)):
        best_step, best = max(evals[k], key=lambda x: x[1])
        summary = {
            "task": args.task,
            "command": invocation["command"],
            "date": invocation["date"],
            "hardware": invocation["hardware"],
            "seed": seed,
            "config": record["config"],
            "hparams": record["hparams"],
            "solver": record["solver"],
            "best_eval_return": best,
            "best_eval_env_steps": best_step,
            "final_eval_return": evals[k][-1][1],
            "train_episode_return_min": min(returns[k]) if returns[k] else None,
            "train_episode_return_max": max(returns[k]) if returns[k] else None,
            "train_episodes": len(returns[k]),
            "env_steps_done": evals[k][-1][0],
            "completed": evals[k][-1][0] >= cfg.total_env_steps,
            "stopped_by": stopped_by,
            # Over all seeds: they ran as one program.
            "timing": {**timing, "wall_s": invocation["wall_s"]},
            # Every invocation that wrote a summary (a resumed run's earlier calls included).
            "invocations": [*previous[k], invocation],
        }
        (d / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        summaries.append(summary)
        print(json.dumps({k: v for k, v in summary.items() if k not in ("config", "hparams")}))
    if len(seeds) > 1:
        rows = [
            {
                k: s[k]
                for k in ("seed", "best_eval_return", "best_eval_env_steps", "final_eval_return")
            }
            | {"dir": str(d)}
            for s, d in zip(summaries, dirs, strict=True)
        ]
        best_row = max(rows, key=lambda r: r["best_eval_return"])
        overview = {
            "task": args.task,
            "command": invocation["command"],
            "date": invocation["date"],
            "hardware": invocation["hardware"],
            "seeds": rows,
            "best_seed": best_row["seed"],
            "best_dir": best_row["dir"],
            "env_steps_done": summaries[0]["env_steps_done"],
            "completed": summaries[0]["completed"],
            "stopped_by": stopped_by,
            "timing": summaries[0]["timing"],
        }
        (out / "summary.json").write_text(json.dumps(overview, indent=2) + "\n")
        print(json.dumps(overview))
    status = stops.exit_status()
    return 0 if status is None else status


if __name__ == "__main__":
    sys.exit(main())
