"""``python -m experiments.expert_curves --experts experts/<task> ... --out curve.png``: expert
learning curves from the runs' ``metrics.jsonl`` (also while a run goes on or after it stopped).

Each ``--experts`` directory is one run of ``experiments.experts``: its ``metrics.jsonl``, or,
for a ``--seeds N`` run, each ``seed<s>/metrics.jsonl`` as its own curve. Every curve is the
deterministic eval return (mean over the eval episodes) against env steps; ``--band`` adds
the band from each eval's worst to its best episode (a bimodal expert, quadruped_walk: walks
from some starts, never gets up from the rest, shows as a band from ~0 to ~1000).
``--target`` draws the issue's target return as a line.
"""

import argparse
import pathlib
import sys

import numpy as np

from experiments.experts import METRICS
from pail_jax.metrics import read_jsonl


def expert_runs(directory: pathlib.Path) -> list[tuple[str, pathlib.Path]]:
    """``(label, metrics.jsonl)`` of one expert directory: the run itself, or its seeds.

    Raises ``FileNotFoundError`` naming the directory when it holds neither."""
    directory = pathlib.Path(directory)
    if (directory / METRICS).exists():
        return [(directory.name, directory / METRICS)]
    seeds = sorted(directory.glob(f"seed*/{METRICS}"), key=lambda p: int(p.parent.name[4:]))
    if not seeds:
        raise FileNotFoundError(f"{directory}: no {METRICS} and no seed*/{METRICS}")
    return [(f"{directory.name}/{p.parent.name}", p) for p in seeds]


def eval_curve(path: pathlib.Path) -> dict[str, np.ndarray]:
    """``env_steps``, ``mean``, ``min``, ``max`` (each ``[n_evals]``) of one ``metrics.jsonl``."""
    rows = read_jsonl(path)
    keys = {"env_steps": "env_steps", "mean": "eval/return"}
    keys |= {"min": "eval/return_min", "max": "eval/return_max"}
    return {k: np.array([r[v] for r in rows], np.float64) for k, v in keys.items()}


def plot(
    directories: list[pathlib.Path],
    out: pathlib.Path,
    title: str,
    target: float | None = None,
    band: bool = False,
) -> list[dict]:
    """Draw every run's eval curve into ``out`` (PNG), with its worst-to-best band if
    ``band``; return per curve its label, number of evals, best eval return and its env steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    # tab10 repeats after ten lines: past ten, take tab20 so that no two curves share a colour
    runs = [run for d in directories for run in expert_runs(d)]
    if len(runs) > 10:
        ax.set_prop_cycle(color=[plt.get_cmap("tab20")(i % 20) for i in range(len(runs))])
    rows = []
    for label, path in runs:
        c = eval_curve(path)
        if not len(c["mean"]):
            continue
        (line,) = ax.plot(c["env_steps"], c["mean"], marker=".", label=label)
        if band:
            ax.fill_between(c["env_steps"], c["min"], c["max"], color=line.get_color(), alpha=0.1)
        best = int(np.argmax(c["mean"]))
        rows.append(
            {
                "run": label,
                "evals": len(c["mean"]),
                "best": float(c["mean"][best]),
                "best_env_steps": int(c["env_steps"][best]),
            }
        )
    if not rows:
        raise ValueError("no eval rows in any of the given runs")
    if target is not None:
        ax.axhline(target, color="k", linestyle="--", linewidth=1, label=f"target {target:g}")
    ax.set_xlabel("env steps")
    ax.set_ylabel("eval return" + (" (band: worst to best episode)" if band else ""))
    ax.set_title(title)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--experts", nargs="+", required=True, type=pathlib.Path)
    p.add_argument("--out", required=True, type=pathlib.Path, help="the PNG to write")
    p.add_argument("--title", default="expert eval return")
    p.add_argument("--target", type=float, default=None)
    p.add_argument("--band", action="store_true", help="draw each eval's worst-to-best band")
    args = p.parse_args(argv)
    try:
        rows = plot(args.experts, args.out, args.title, args.target, args.band)
    except (FileNotFoundError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for r in rows:
        print(f"{r['run']}: {r['evals']} evals, best {r['best']:.1f} at {r['best_env_steps']}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
