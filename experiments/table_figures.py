"""``python -m experiments.table_figures``: Table 2's figures, from the runs ``make table`` made
(``results/table2/``) and the README's own PAIL runs.

- ``results/table2/curves_<task>.png``: one panel per dataset of the task, every method's
  learning curve overlaid (normalised return of the deterministic policy per evaluation, mean
  over seeds, the band ± 1 std over seeds), with the dataset's Demo (avg) and Demo (best);
  PEBBLE's one run per task is drawn in each of its panels.
- ``results/table2/aggregate.png`` and ``aggregate.json``: per method, the interquartile mean
  (IQM) of the final normalised returns of every seed of every cell it has, with a 95 %
  stratified-bootstrap confidence interval (seeds resampled within each cell, 2 000 times),
  as rliable computes it (Agarwal et al., NeurIPS 2021), written out here in numpy.

``experiments.table`` redraws them after each run it finishes.
"""

import json
import pathlib
import sys

import numpy as np

from experiments import table
from experiments.demos import dataset_path
from experiments.locomotion_report import curves, normalisation
from pail_jax.algorithms.methods import method_spec
from pail_jax.metrics import read_jsonl

BOOTSTRAP_REPS = 2000


def iqm(scores: np.ndarray) -> float:
    """The mean of the middle half of ``scores`` (flattened): the lowest and the highest
    ``floor(n / 4)`` left out, as ``scipy.stats.trim_mean(scores, 0.25)``."""
    x = np.sort(np.ravel(np.asarray(scores, np.float64)))
    cut = int(0.25 * x.size)
    return float(x[cut : x.size - cut].mean())


def stratified_bootstrap_ci(
    per_cell: list[np.ndarray], reps: int = BOOTSTRAP_REPS, seed: int = 0, level: float = 0.95
) -> tuple[float, float]:
    """The ``level`` percentile interval of the IQM when each cell's scores (a ``[seeds]``
    array per cell) are resampled with replacement within that cell, ``reps`` times."""
    rng = np.random.default_rng(seed)
    stats = np.empty(reps)
    for i in range(reps):
        stats[i] = iqm(np.concatenate([rng.choice(c, size=c.size, replace=True) for c in per_cell]))
    tail = 100 * (1 - level) / 2
    lo, hi = np.percentile(stats, [tail, 100 - tail])
    return float(lo), float(hi)


def finished(results: pathlib.Path, out: pathlib.Path, readme_runs: bool = True) -> list[table.Run]:
    """Every finished run of Table 2 (``experiments.table``'s view of ``out``; ``readme_runs``:
    the README's PAIL runs count, as ``table.inspect`` takes it)."""
    runs = table.planned(list(table.TABLE_CELLS), list(table.TABLE_ALL_METHODS), out)
    done = (table.inspect(r, results, readme_runs) for r in runs)
    return [r for r in done if r.state == "done"]


def aggregate(runs: list[table.Run]) -> dict[str, dict]:
    """Per method: its IQM over every seed of every cell it has, the 95 % CI, and the cells.
    PEBBLE's run of a task counts once per cell of that task in Table 2."""
    per_method: dict[str, dict[str, np.ndarray]] = {}
    for r in runs:
        scores = np.asarray(r.summary["results"][r.method]["per_seed"], np.float64)
        cells = (
            [c for c in table.TABLE_CELLS if c.startswith(f"{r.task}-")]
            if r.method == "pebble"
            else [f"{r.task}-{r.dataset}"]
        )
        for cell in cells:
            per_method.setdefault(r.method, {})[cell] = scores
    out = {}
    for method, cells in per_method.items():
        per_cell = [cells[c] for c in sorted(cells)]
        out[method] = {
            "iqm": iqm(np.concatenate(per_cell)),
            "ci95": list(stratified_bootstrap_ci(per_cell)),
            "cells": sorted(cells),
            "runs_of_seeds": int(sum(c.size for c in per_cell)),
        }
    return out


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_task(task: str, runs: list[table.Run], path: pathlib.Path) -> None:
    """``curves_<task>.png``: a panel per dataset, every method's curve overlaid."""
    plt = _plt()
    datasets = sorted({c.rsplit("-", 1)[1] for c in table.TABLE_CELLS if c.startswith(task + "-")},
                      key="LMH".index)  # fmt: skip
    lo, hi = normalisation(task)
    fig, axes = plt.subplots(1, len(datasets), figsize=(4.2 * len(datasets), 3.4), squeeze=False)
    for ax, ds in zip(axes[0], datasets, strict=True):
        for r in runs:
            if r.task != task or (r.dataset != ds and r.method != "pebble"):
                continue
            steps, norm = curves(read_jsonl(r.source / "metrics.jsonl"), r.method, lo, hi, True)
            mu, sd = norm.mean(axis=0), norm.std(axis=0)
            ax.plot(steps, mu, label=f"{method_spec(r.method).label} ({norm.shape[0]} seeds)")
            ax.fill_between(steps, mu - sd, mu + sd, alpha=0.2)
        card = json.loads(dataset_path(task, ds).with_suffix(".json").read_text())
        ax.axhline(card["demo_avg_first10"], ls="--", c="grey", label="Demo (avg)")
        ax.axhline(card["demo_best_first10"], ls=":", c="k", label="Demo (best)")
        ax.set(xlabel="env steps", title=f"{task}, {ds}")
        ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 0))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6)
    axes[0][0].set_ylabel("normalised return (band: ± 1 std over seeds)")
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)


def plot_aggregate(agg: dict[str, dict], path: pathlib.Path) -> None:
    """``aggregate.png``: each method's IQM with its 95 % bootstrap interval."""
    plt = _plt()
    methods = [m for m in table.TABLE_ALL_METHODS if m in agg]
    fig, ax = plt.subplots(figsize=(6, 1.3 + 0.45 * len(methods)))
    for i, m in enumerate(methods):
        lo, hi = agg[m]["ci95"]
        ax.plot([lo, hi], [i, i], lw=6, alpha=0.4, solid_capstyle="butt")
        ax.plot(agg[m]["iqm"], i, "k|", ms=14)
    ax.set_yticks(range(len(methods)))
    ax.set_yticklabels([f"{method_spec(m).label} ({len(agg[m]['cells'])} cells)" for m in methods])
    ax.set(
        xlabel="IQM of the final normalised return",
        title="IQM over cells and seeds, 95 % bootstrap CI",
    )
    ax.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)


def write_figures(
    results: pathlib.Path, out: pathlib.Path, readme_runs: bool = True
) -> list[pathlib.Path]:
    """Draw every figure the finished runs allow; returns the files written."""
    runs = finished(results, out, readme_runs)
    if not runs:
        return []
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for task in sorted({r.task for r in runs}):
        path = out / f"curves_{task}.png"
        plot_task(task, runs, path)
        written.append(path)
    agg = aggregate(runs)
    (out / "aggregate.json").write_text(json.dumps(agg, indent=2) + "\n")
    plot_aggregate(agg, out / "aggregate.png")
    return [*written, out / "aggregate.json", out / "aggregate.png"]


def main(argv: list[str] | None = None) -> int:
    import argparse

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", default="results/table2", help="the table's folder")
    p.add_argument(
        "--without-readme-runs",
        action="store_true",
        help="leave out the README's PAIL runs (a table of another query budget, --queries)",
    )
    args = p.parse_args(argv)
    results, out = table.ROOT / "results", pathlib.Path(args.out)
    for path in write_figures(results, out, not args.without_readme_runs):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
