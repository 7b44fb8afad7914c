"""``python -m experiments.make_demos --task <task>``: build and ship demonstration datasets.

GridWorld: ``experiments/data/gridworld_M.npz`` from its own SAC snapshots (about a minute on
CPU). MuJoCo/DMC tasks: roll out the snapshots of ``experiments.experts`` (``--experts``,
default: the task's shipped snapshots in ``experiments/data/experts/<task>`` where there are
some, else ``experts/<task>``), bin by normalised return (Appendix D.2) and write
``experiments/data/<task>_<L|M|H>.npz`` with a card ``.json`` each (with ``arrays_sha256``), plus
the task's row of ``experiments/data/normalisation.json`` (our Table 5). ``--ship-every K``
first copies every K-th snapshot of ``--experts`` into the shipped directory, for tasks whose
datasets are too large to ship (humanoid); their ``.npz`` are git-ignored and rebuilt from it.
"""

import json
import pathlib
import shutil
import sys

import numpy as np

import envs
from experiments.demos import DATA_DIR, arrays_sha256, shipped_expert_dir
from pail_jax.cli import DemosArgs, module_main
from pail_jax.metrics import command_line

NORMALISATION = DATA_DIR / "normalisation.json"
DEFAULT_EPISODES = 16


def read_normalisation() -> dict:
    return json.loads(NORMALISATION.read_text()) if NORMALISATION.exists() else {}


def _gridworld(args) -> int:
    from experiments.gridworld_demos import make_gridworld_demos

    arrays, card = make_gridworld_demos(seed=args.seed)
    card["command"] = f"python -m experiments.make_demos --task {args.task} --seed {args.seed}"
    DATA_DIR.mkdir(parents=True, exist_ok=True)
    stem = DATA_DIR / f"{args.task}_M"
    card["arrays_sha256"] = arrays_sha256(arrays)
    np.savez_compressed(stem.with_suffix(".npz"), **arrays)
    stem.with_suffix(".json").write_text(json.dumps(card, indent=2) + "\n")
    print(json.dumps({k: v for k, v in card.items() if k != "env_config"}, indent=2))
    return 0


def several_seeds_hint(directory: pathlib.Path) -> str:
    """For the top folder of an ``experiments.experts --seeds N`` run (its ``summary.json``
    names ``best_dir``), the hint to pass one seed's folder; else an empty string."""
    path = directory / "summary.json"
    best = json.loads(path.read_text()).get("best_dir") if path.exists() else None
    return (
        f"; it is a run of several seeds: pass one seed's folder, e.g. --experts {best} (the best)"
        if best
        else ""
    )


def ship_snapshots(src: pathlib.Path, dst: pathlib.Path, every: int) -> list[int]:
    """Copy ``src``'s ``summary.json`` and every ``every``-th actor snapshot into ``dst``.

    The snapshots kept are the ``every``-th, ``2 * every``-th, ... in training order (so with
    one snapshot per 6e4 env steps and ``every=3``, those at 1.8e5, 3.6e5, ...). ``dst`` is
    replaced. Returns the env steps of the snapshots copied.
    """
    from experiments.experts import SNAPSHOTS, list_snapshots

    if every < 1:
        raise ValueError(f"--ship-every must be at least 1, got {every}")
    snapshots = list_snapshots(src / SNAPSHOTS)
    if not (src / "summary.json").exists() or not snapshots:
        raise ValueError(
            f"no expert run in {src} (summary.json and snapshots/ are needed)"
            + several_seeds_hint(src)
        )
    kept = snapshots[every - 1 :: every]
    if not kept:
        raise ValueError(f"{src} holds {len(snapshots)} snapshots, fewer than --ship-every {every}")
    if dst.exists():
        shutil.rmtree(dst)
    (dst / SNAPSHOTS).mkdir(parents=True)
    shutil.copy2(src / "summary.json", dst / "summary.json")
    for _, path in kept:
        shutil.copytree(path, dst / SNAPSHOTS / path.name)
    return [step for step, _ in kept]


def card_episodes(task: str) -> int | None:
    """Episodes per snapshot of the task's dataset cards (``episodes_per_snapshot``), if every
    card there gives the same count; ``None`` without cards. ``make demos`` rebuilds a task
    that ships snapshots with it, so the rebuild matches the cards (ant's used 32, not 16)."""
    counts = {
        json.loads(p.read_text()).get("episodes_per_snapshot")
        for p in DATA_DIR.glob(f"{task}_*.json")
    }
    if len(counts) > 1:
        raise ValueError(f"the {task} cards in {DATA_DIR} disagree on episodes_per_snapshot")
    return counts.pop() if counts else None


def rebuild_warning(card_path: pathlib.Path, card: dict) -> str | None:
    """One sentence where a rebuild from shipped snapshots differs from the card already at
    ``card_path`` (another install or device rolls the snapshots out differently; docs/tasks.md
    has a case), naming the Demo values before and after; ``None`` where they agree or there is
    no card yet. The new card replaces the old one: it describes the file now on disk."""
    if not card_path.exists():
        return None
    old = json.loads(card_path.read_text())
    if old.get("arrays_sha256") == card.get("arrays_sha256"):
        return None
    keys = ("demo_avg_first10", "demo_best_first10")
    show = lambda c: "/".join(f"{c.get(k) or 0:.3f}" for k in keys)
    return (
        f"warning: the rebuilt {card_path.stem} differs from its card (arrays_sha256 "
        f"{str(old.get('arrays_sha256'))[:12]} -> {str(card.get('arrays_sha256'))[:12]}; Demo "
        f"avg/best {show(old)} -> {show(card)}): this install or device rolls the snapshots out "
        "differently, and the card now describes this build"
    )


def default_expert_dir(task: str) -> pathlib.Path:
    """The shipped snapshots of ``task`` where there are some, else ``experts/<task>``."""
    shipped = shipped_expert_dir(task)
    return shipped if shipped.is_dir() else pathlib.Path(f"experts/{task}")


def _locomotion(args: DemosArgs, argv: list[str]) -> int:
    from experiments.experts import SNAPSHOTS, list_snapshots
    from experiments.locomotion_demos import MIN_POOL, build_pools, rollout_snapshots

    expert_dir = pathlib.Path(args.experts) if args.experts else default_expert_dir(args.task)
    if args.ship_every is not None:
        try:
            kept = ship_snapshots(expert_dir, shipped_expert_dir(args.task), args.ship_every)
        except ValueError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        print(f"shipped {len(kept)} snapshots of {expert_dir} to {shipped_expert_dir(args.task)}")
        expert_dir = shipped_expert_dir(args.task)
    summary_path = expert_dir / "summary.json"
    snapshots = list_snapshots(expert_dir / SNAPSHOTS)
    if not summary_path.exists() or not snapshots:
        print(
            f"error: no expert run in {expert_dir}; run `make experts TASK={args.task}` first"
            + several_seeds_hint(expert_dir),
            file=sys.stderr,
        )
        return 2
    shipped = expert_dir.resolve() == shipped_expert_dir(args.task).resolve()
    if args.episodes is None:  # a rebuild from shipped snapshots repeats the cards' build
        try:
            args.episodes = (card_episodes(args.task) if shipped else None) or DEFAULT_EPISODES
        except ValueError as e:
            print(f"error: {e}; pass --episodes", file=sys.stderr)
            return 2
    if args.episodes < 1:
        print(f"error: --episodes must be at least 1, got {args.episodes}", file=sys.stderr)
        return 2
    expert = json.loads(summary_path.read_text())
    if args.task in envs.DMC_TASKS:
        lo, hi, source = 0.0, 1000.0, "DMC (Tassa et al., 2018): 0 and 1000"
    else:
        lo, hi = expert["train_episode_return_min"], expert["train_episode_return_max"]
        source = f"min/max training-episode return of {expert['command']}"
    arrays = rollout_snapshots(
        args.task,
        snapshots,
        seed=args.seed,
        episodes_per_snapshot=args.episodes,
        solver=args.solver,
    )
    pools, cards = build_pools(arrays, args.task, lo, hi, seed=args.seed, pool_size=args.pool)
    command = command_line("experiments.make_demos", argv)
    if shipped:  # what rebuilds these files from the shipped snapshots
        command = f"python -m experiments.make_demos --task {args.task} --seed {args.seed}"
        command += f" --episodes {args.episodes} --pool {args.pool}"
        command += f" --solver {args.solver}" if args.solver else ""
    DATA_DIR.mkdir(parents=True, exist_ok=True)
    for name, card in cards.items():
        card.update(
            {
                "task": args.task,
                "dataset": name,
                "command": command,
                "seed": args.seed,
                "episodes_per_snapshot": args.episodes,
                "normalisation": [lo, hi],
                "expert_dir": (
                    f"experiments/data/experts/{args.task}" if shipped else str(expert_dir)
                ),
                "npz_shipped": not shipped,
                "expert": {
                    k: expert.get(k)
                    for k in (
                        "command",
                        "date",
                        "hardware",
                        "best_eval_return",
                        "env_steps_done",
                        "completed",
                    )
                },
            }
        )
        stem = DATA_DIR / f"{args.task}_{name}"
        if name in pools:
            card["arrays_sha256"] = arrays_sha256(pools[name])
            np.savez_compressed(stem.with_suffix(".npz"), **pools[name])
        if shipped and (warning := rebuild_warning(stem.with_suffix(".json"), card)):
            print(warning, file=sys.stderr)
        stem.with_suffix(".json").write_text(json.dumps(card, indent=2) + "\n")
        print(json.dumps(card))
    table = read_normalisation()
    table[args.task] = {
        "min": lo,
        "max": hi,
        "source": source,
        "expert_best_eval_return": expert["best_eval_return"],
    }
    NORMALISATION.write_text(json.dumps(table, indent=2, sort_keys=True) + "\n")
    short = [n for n, c in cards.items() if c["pool"] < MIN_POOL]
    if short:
        print(f"warning: fewer than {MIN_POOL} trajectories in {', '.join(short)}", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m experiments.make_demos``: the flags of ``pail-jax demos``
    (``pail_jax.cli.DemosArgs``)."""
    return module_main("demos", argv, execute)


def execute(args: DemosArgs, argv: list[str]) -> int:
    """Build the datasets ``args`` asks for; returns the exit status."""
    if args.task == "gridworld":
        return _gridworld(args)
    return _locomotion(args, argv)


if __name__ == "__main__":
    sys.exit(main())
