"""``python -m experiments.ablations`` (``make ablations``): the paper's Figure 5 on walker2d M.

Section 5.4's ablations of PAIL, each study 5 seeds of the cell's preset with one thing changed
(``STUDIES``), in ``results/ablations/<task>-<dataset>/<study>/``:

- ``beta``: Eq. 6's entropy coefficient as lanes of one sweep (``BETAS`` and the cell's Table 6
  value; ``inf`` is uniform weights, the paper's "w/o reweighting"), in sweeps of at most
  ``MAX_LANES`` lanes (``beta-1``, ``beta-2``, ... where it takes more than one);
- ``noaug``: the same without augmentation (``aug_m=0``: the rounds still ask their queries,
  of D^d alone, but add no trajectory), at the cell's beta and at ``inf`` ("w/o aug." and
  "w/o both"), one sweep;
- ``queries<N>``: the query budget (``--queries N``, the preset's schedule scaled,
  ``presets.scale_queries``), a run each (the budget sets the buffers' shapes);
- ``demos<K>``: the initial demonstrations (``--set n_demos=K``), a run each.

The preset itself (60 queries, 10 demonstrations, the cell's beta) is the ``beta`` sweep's lane
at the cell's beta: the upper-left panel's PAIL, the x = 60 and x = 10 points of the others.
What the paper's figure plots beyond that is not printed, so the values are ours: beta from 1
to 50 around its 7 and 15; budgets down to 2 (its text names 2 and 20); 5 to 30
demonstrations (the first round's 15 distinct trajectory pairs need at least 4, and the
datasets hold 30 trajectories).

Each study is resumed where it was cut off (``--resume``, ``--max-wall``), and ``fig5.png``,
``table.md`` and ``fig5.json`` are drawn from whichever have finished after each one
(``--report`` alone redraws them). ``--status`` lists the studies' states with an estimate of the
device time left from the cell's finished GPU run (a sweep's lanes scaled by the
datasets-as-lanes bench, as ``make table`` does).
"""

import dataclasses
import json
import math
import pathlib
import sys
import time

import numpy as np

from pail_jax.cli import AblationsArgs, module_main, xla_options_argv
from pail_jax.runner import EXIT_MAX_WALL

ROOT = pathlib.Path(__file__).resolve().parents[1]
BETAS = (1.0, 3.0, 7.0, 15.0, 30.0, 50.0, math.inf)
# A sweep's lanes at most: on one H100 30 lanes of hopper took 3.6x five (2026-12-24), so the 35
# of beta x 5 seeds would outlast a lent machine, whose checkpoints go back with it.
MAX_LANES = 15
QUERIES = (2, 5, 10, 20, 40)
DEMOS = (5, 20, 30)


@dataclasses.dataclass(frozen=True)
class Study:
    """One study of Figure 5: ``experiments.run`` (``kind="run"``) or ``experiments.sweep`` of
    beta (``"sweep"``, ``values`` its lanes' betas) with ``args`` beyond the cell and seeds."""

    name: str
    kind: str
    args: tuple[str, ...] = ()
    values: tuple[float, ...] = ()


def _sweeps(
    name: str, values: tuple[float, ...], seeds: int, max_lanes: int | None, args=()
) -> list[Study]:
    """The sweep study ``name`` over ``values`` as sweeps of at most ``max_lanes`` lanes (values
    x ``seeds``; None: one sweep): ``name`` alone where one is enough, else ``name-1``,
    ``name-2``, ..."""
    per = len(values) if max_lanes is None else max(1, max_lanes // seeds)
    parts = [values[i : i + per] for i in range(0, len(values), per)]
    if len(parts) == 1:
        return [Study(name, "sweep", tuple(args), values)]
    return [Study(f"{name}-{k}", "sweep", tuple(args), part) for k, part in enumerate(parts, 1)]


def cell_preset(task: str, dataset: str):
    """PAIL's preset of the cell: ``(TrainConfig, Hyperparams)``."""
    from pail_jax.presets import PRESETS

    return PRESETS[task]("pail", dataset)


def preset_beta(task: str, dataset: str) -> float:
    return float(cell_preset(task, dataset)[1].beta)


def studies(
    task: str, dataset: str, seeds: int = 5, max_lanes: int | None = MAX_LANES
) -> list[Study]:
    """The studies of the cell, in the order they run (the sweeps first: they hold the preset),
    a sweep of more than ``max_lanes`` lanes at ``seeds`` seeds in parts (``_sweeps``; None:
    each sweep study whole)."""
    beta = preset_beta(task, dataset)
    return [
        *_sweeps("beta", tuple(sorted({*BETAS, beta})), seeds, max_lanes),
        *_sweeps("noaug", (beta, math.inf), seeds, max_lanes, ("--set", "aug_m=0")),
        *(Study(f"queries{n}", "run", ("--queries", str(n))) for n in QUERIES),
        *(Study(f"demos{k}", "run", ("--set", f"n_demos={k}")) for k in DEMOS),
    ]


def _value(v: float) -> str:
    return "inf" if math.isinf(v) else f"{v:g}"


def command(study: Study, task: str, dataset: str, seeds: int, out: pathlib.Path) -> list[str]:
    """The argv of ``experiments.run`` or ``experiments.sweep`` for ``study`` (a sweep pairs
    each value with each seed: its ``--values`` and ``--seeds`` one per lane)."""
    cell = ["--task", task, "--dataset", dataset]
    if study.kind == "run":
        return [*cell, "--methods", "pail", "--seeds", str(seeds), *study.args,
                "--out", str(out / study.name), "--no-progress"]  # fmt: skip
    values = ",".join(_value(v) for v in study.values for _ in range(seeds))
    lanes = ",".join(str(s) for _ in study.values for s in range(seeds))
    return [*cell, "--method", "pail", "--field", "beta", "--values", values, "--seeds", lanes,
            *study.args, "--out", str(out / study.name), "--no-progress"]  # fmt: skip


def state(study: Study, out: pathlib.Path) -> str:
    """``done`` (a run's summary, a sweep's report), ``partial`` (its ``run_config.json``) or
    ``missing``."""
    folder = out / study.name
    done = folder / ("summary.json" if study.kind == "run" else "report.json")
    if done.exists():
        return "done"
    return "partial" if (folder / "run_config.json").exists() else "missing"


def results(task: str, dataset: str, out: pathlib.Path) -> dict[str, dict]:
    """Each finished study's normalised returns: ``{study: {label: (mean, std, per_seed)}}``,
    a run's one label ``""``, a sweep's one per beta (``_value``), from each of its parts that
    has finished (``beta``, or ``beta-1``, ``beta-2``, ...: whatever seed count they ran at)."""
    found: dict[str, dict] = {}
    for study in studies(task, dataset, max_lanes=None):  # each sweep study whole
        if study.kind == "run":
            if state(study, out) != "done":
                continue
            r = json.loads((out / study.name / "summary.json").read_text())["results"]["pail"]
            found[study.name] = {"": (*r["final_normalised_return"], r["per_seed"])}
            continue
        parts = [out / study.name, *sorted(out.glob(f"{study.name}-*"))]
        for folder in (f for f in parts if (f / "report.json").exists()):
            rows = json.loads((folder / "report.json").read_text())["rows"]
            found.setdefault(study.name, {}).update(
                {
                    _value(float(row["beta"])): (
                        *row["normalised return"],
                        row["normalised return per seed"],
                    )
                    for row in rows
                }
            )
    return found


def panels(task: str, dataset: str, found: dict[str, dict]) -> dict[str, list[tuple]]:
    """Figure 5's four panels as ``(x or label, mean, std, per_seed)`` points, from ``results``;
    a point whose study has not finished is left out."""
    beta = _value(preset_beta(task, dataset))
    preset = found.get("beta", {}).get(beta)
    pick = lambda study, key: found.get(study, {}).get(key)
    components = [
        ("PAIL", preset),
        ("w/o reweighting", pick("beta", "inf")),
        ("w/o aug.", pick("noaug", beta)),
        ("w/o both", pick("noaug", "inf")),
    ]
    betas = [(float(k), v) for k, v in sorted(found.get("beta", {}).items(),
                                              key=lambda kv: float(kv[0]))]  # fmt: skip
    cfg = cell_preset(task, dataset)[0]  # the preset's budget and demonstrations: its point
    queries = [(n, pick(f"queries{n}", "")) for n in QUERIES] + [(cfg.total_queries, preset)]
    demos = [(k, pick(f"demos{k}", "")) for k in DEMOS] + [(cfg.n_demos, preset)]
    keep = lambda points: sorted([(x, *v) for x, v in points if v is not None], key=lambda p: p[0])
    return {
        "components": [(x, *v) for x, v in components if v is not None],
        "beta": keep(betas),
        "queries": keep(queries),
        "demos": keep(demos),
    }


def write_report(task: str, dataset: str, out: pathlib.Path) -> list[pathlib.Path]:
    """``fig5.png``, ``table.md`` and ``fig5.json`` in ``out`` from the finished studies;
    returns the files written (none before any study has finished)."""
    found = results(task, dataset, out)
    if not found:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    drawn = panels(task, dataset, found)
    fig, axes = plt.subplots(2, 2, figsize=(9, 6.5))
    titles = {"components": "reweighting and augmentation", "beta": "entropy coefficient beta",
              "queries": "preference queries", "demos": "initial demonstrations"}  # fmt: skip
    for ax, (panel, points) in zip(axes.flat, drawn.items(), strict=True):
        ax.set_title(titles[panel], fontsize=9)
        ax.set_ylabel("normalised return")
        ax.grid(alpha=0.3)
        if not points:
            ax.text(0.5, 0.5, "not run yet", ha="center", va="center", transform=ax.transAxes)
            continue
        mean = np.array([p[1] for p in points])
        std = np.array([p[2] for p in points])
        if panel == "components":
            ax.bar(range(len(points)), mean, yerr=std, capsize=3, color="C0", alpha=0.7)
            ax.set_xticks(range(len(points)), [p[0] for p in points], fontsize=8)
            continue
        xs = np.array([p[0] for p in points], np.float64)
        finite = np.isfinite(xs)
        ax.errorbar(xs[finite], mean[finite], yerr=std[finite], marker="o", capsize=3)
        if panel == "beta":
            ax.set_xscale("log")
            if (~finite).any():  # beta = inf: uniform weights, drawn apart at the right
                ax.axhline(mean[~finite][0], ls="--", c="grey", label="inf (uniform weights)")
                ax.legend(fontsize=7)
        ax.set_xlabel(panel)
    fig.suptitle(f"{task}, {dataset}: mean ± std over 5 seeds of the mean of the last 3 "
                 "evaluations", fontsize=9)  # fmt: skip
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "fig5.png", dpi=150)
    plt.close(fig)
    lines = [
        f"{task}, {dataset}: Figure 5's studies (normalised return, mean ± std over seeds)",
        "",
        "| panel | setting | normalised return | per seed |",
        "| --- | --- | --- | --- |",
    ]
    for panel, points in drawn.items():
        for x, mean, sd, per_seed in points:
            setting = x if isinstance(x, str) else _value(float(x))
            seeds = ", ".join(f"{v:.2f}" for v in per_seed)
            lines.append(f"| {panel} | {setting} | {mean:.2f} ± {sd:.2f} | {seeds} |")
    (out / "table.md").write_text("\n".join(lines) + "\n")
    record = {p: [[x if isinstance(x, str) else _value(float(x)), m, s, list(v)]
                  for x, m, s, v in points] for p, points in drawn.items()}  # fmt: skip
    (out / "fig5.json").write_text(json.dumps(record, indent=1) + "\n")
    return [out / "fig5.png", out / "table.md", out / "fig5.json"]


def estimate_s(study: Study, task: str, dataset: str, seeds: int) -> float:
    """Device seconds of ``study`` from the README's run of the cell (its wall time over its
    invocations): a run's that time, a sweep's that time per the README run's seed count of
    lanes, times the datasets-as-lanes bench's fraction (``table.lanes_factor``) where that is
    more than one run's lanes."""
    from experiments import table

    readme = table.inspect(table.Run(task, dataset, "pail", ROOT / "none"), ROOT / "results")
    run_s = (table.wall_s(readme) if readme.state == "done" else None) or table.DEFAULT_RUN_S
    if study.kind == "run":
        return float(run_s)
    runs = len(study.values) * seeds / (len(readme.summary["seeds"]) if readme.summary else 5)
    # a sweep of no more lanes than the README run's seeds is that run again, not lanes of more
    return float(run_s) * runs * (table.lanes_factor()[0] if runs > 1 else 1.0)


def status_text(task: str, dataset: str, seeds: int, out: pathlib.Path) -> str:
    rows, left = [], 0.0
    for study in studies(task, dataset, seeds):
        s = state(study, out)
        seconds = 0.0 if s == "done" else estimate_s(study, task, dataset, seeds)
        left += seconds
        lanes = len(study.values) * seeds if study.kind == "sweep" else seeds
        more = "" if s == "done" else f"  ~{seconds / 60:.0f} min"
        rows.append(f"  {study.name:<10} {study.kind:<6} {lanes:>3} lanes  {s}{more}")
    done = sum(state(st, out) == "done" for st in studies(task, dataset, seeds))
    head = (f"Figure 5, {task} {dataset}: {done} of {len(rows)} studies done; about "
            f"{left / 3600:.1f} h of one GPU left (from the cell's README run; {out})")  # fmt: skip
    return "\n".join([head, *rows])


def main(argv: list[str] | None = None) -> int:
    """``python -m experiments.ablations``: the flags of ``pail-jax ablations``."""
    return module_main("ablations", argv, execute)


def execute(args: AblationsArgs, argv: list[str]) -> int:
    """Print the status, draw the report, or run what is left; returns the exit status."""
    from pail_jax.presets import check_dataset

    try:
        check_dataset(args.task, args.dataset)
        if args.task == "gridworld":
            raise ValueError("Figure 5 is of a locomotion cell (the paper's walker2d M)")
        if args.seeds < 1:
            raise ValueError(f"--seeds must be at least 1, got {args.seeds}")
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    out = pathlib.Path(args.out or ROOT / "results" / "ablations" / f"{args.task}-{args.dataset}")
    if args.status:
        print(status_text(args.task, args.dataset, args.seeds, out))
        return 0
    if args.report:
        written = write_report(args.task, args.dataset, out)
        print("\n".join(map(str, written)) or "no study has finished")
        return 0
    from experiments import run, sweep

    t0 = time.perf_counter()
    for study in studies(args.task, args.dataset, args.seeds):
        s = state(study, out)
        if s == "done":
            continue
        argv_run = command(study, args.task, args.dataset, args.seeds, out)
        argv_run += xla_options_argv(args)
        if s == "partial":
            argv_run.append("--resume")
        if args.max_wall is not None:
            budget = args.max_wall - (time.perf_counter() - t0)
            if budget <= 0:
                print(f"--max-wall {args.max_wall:g} s reached before {study.name}; rerun to "
                      "go on", file=sys.stderr)  # fmt: skip
                return EXIT_MAX_WALL
            argv_run += ["--max-wall", f"{budget:.0f}"]
        print(f"ablations: {study.name} ({s}): pail-jax {study.kind} {' '.join(argv_run)}",
              flush=True)  # fmt: skip
        status = (run.main if study.kind == "run" else sweep.main)(argv_run)
        if status != 0:
            print(f"ablations: {study.name} stopped with status {status}; rerun to go on",
                  file=sys.stderr)  # fmt: skip
            return status
        write_report(args.task, args.dataset, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
