"""``python -m experiments.table [--status]`` (``make table [STATUS=1]``): Table 2 in full.

Table 2 is one ``experiments.run`` of 5 seeds (one compiled program) per cell and method: the 18
cells (``pail_jax.cli.TABLE_CELLS``: the MuJoCo tasks x L/M/H, the DMC tasks x M) times PAIL,
MCE-IRL, BC-PEBBLE, SAIL-SAC and AILP, and PEBBLE once per task (it ignores the
demonstrations; its one run stands in each of the task's cells). Each run has its folder,
``results/table2/<task>-<dataset>/<method>/`` (PEBBLE: ``results/table2/<task>/pebble/``), so
that a run can be cut off and resumed on its own. A PAIL cell that the README already reports
from its own run (``results/<task>-<dataset>/``, ``readme_tables.CANONICAL``) counts as done,
unless that run's config differs from today's preset (``readme_tables.preset_drift``) or it
trained on an earlier build of the dataset (``readme_tables.dataset_drift``): then the cell is
missing, and ``--status`` says in what the README's run differs.

Without ``--status`` the missing runs are run in turn, in process, and the ones cut off are
resumed (``--resume``), PAIL's first; ``--max-wall`` bounds the whole call (the run in flight
stops checkpointed, exit 75: the same command goes on from there). After each finished run the
README's results block is regenerated (``experiments.readme_tables``) and the table's figures
redrawn (``experiments.table_figures``), except in a tree that ``tools/gpu_carry.py keep``
trimmed for a device call (``TRIMMED``). ``--status`` prints
every run's state and the device time left, estimated from the finished GPU runs' wall time
per env step (the same method's on the same task if there is one, else the same method's, else
PAIL's, else ``DEFAULT_RUN_S`` per run).

With ``--datasets-as-lanes`` a task's missing runs of one method whose presets share one
configuration (walker2d's L, M and H; hopper's L, M and H, its H at a penalty scale of 0
since 2026-12-24, as it has no gradient penalty; halfcheetah's M and H, its L preset has other
updates) run
as lanes of one program: ``experiments.sweep --datasets ... --cell-dirs``, checkpointed and
resumed in ``results/table2/<task>-<datasets>/<method>/``, which at its end writes each cell's
run into the cell's own folder, as ``experiments.run`` would have (its ``summary.json`` says
which sweep, and its share of the sweep's time). On one GPU a chunk of hopper's PAIL took
1.34 times as long for 5 seeds as for 1 (``bench/hopper_gpu.jsonl``), and hopper's L, M and H
x 5 seeds as 15 lanes 1.39 times as long as M x 5 in steady state (one H200, 2026-12-23,
``bench/hopper_datasets_gpu.jsonl``): 0.46 of the three runs one by one. The estimates take
the grouped runs' rate where one has finished, else a run alone's times that fraction
(``lanes_factor``). MCE-IRL's runs join PAIL's there (``methods.AS_LANE_OF``: lanes of PAIL's
program, ``experiments.sweep --methods pail,mce_irl``) for the datasets where both are missing,
in ``<task>-<datasets>/pail+mce_irl/``; the rest run as each method's own. Such lanes are
estimated from the methods-as-lanes bench (``lanes_factor(kind="methods")``: on one H100,
2026-12-24, PAIL and MCE-IRL x 5 seeds 1.54 times as long as PAIL's 5 in steady state,
``bench/hopper_gpu_methods.jsonl``, so 0.77 of a run alone). ``--max-lanes N`` splits a
program of more lanes into several (``_capped``): 30 lanes of hopper took 3.6 times as long as
5 (one H100, 2026-12-24), longer than a lent machine is held.
"""

import dataclasses
import itertools
import json
import pathlib
import sys
import time
from collections.abc import Callable

import numpy as np

from pail_jax.cli import (
    QUERY_METHODS,
    TABLE_ALL_METHODS,
    TABLE_CELLS,
    TABLE_METHODS,
    TableArgs,
    module_main,
    xla_options_argv,
)
from pail_jax.runner import EXIT_MAX_WALL
from pail_jax.tasks import MUJOCO_TASKS

ROOT = pathlib.Path(__file__).resolve().parents[1]
# Written by ``tools/gpu_carry.py keep`` into a working tree it trimmed for a device call (the
# other tasks' data and runs deleted): there the README and the figures are left alone, since
# from what is left they would come back wrong (2026-12-25: hopper M's MCE-IRL run finished,
# then the README's regeneration failed on a deleted ``summary.json``, exit 1).
TRIMMED = ".carry-trimmed"
# Seconds of one 5-seed run of 1e6 env steps where no GPU run has finished yet: hopper M's PAIL
# took 443-459 s on one H100 or H200 (README).
DEFAULT_RUN_S = 460.0


@dataclasses.dataclass
class Run:
    """One run of the table: its cell, method, folder and state (``done``, ``partial`` or
    ``missing``), the chunks done of all (partial), and the summary it wrote (done)."""

    task: str
    dataset: str
    method: str
    path: pathlib.Path
    state: str = "missing"
    chunks: tuple[int, int] | None = None
    summary: dict | None = None
    source: pathlib.Path | None = None  # the folder of the summary (the README's run's for PAIL)
    group: pathlib.Path | None = None  # the sweep whose lanes it runs in (--datasets-as-lanes)
    # the README's run of the cell, passed over: an earlier preset or dataset (its folder, why)
    earlier: tuple[pathlib.Path, str] | None = None

    @property
    def name(self) -> str:
        where = self.task if self.method == "pebble" else f"{self.task}-{self.dataset}"
        return f"{where}/{self.method}"


def planned(cells: list[str], methods: list[str], out: pathlib.Path) -> list[Run]:
    """The runs of ``cells`` x ``methods`` (methods first, in ``TABLE_METHODS`` order, then
    ``TABLE_EXTRA_METHODS``; PEBBLE once per task, on dataset M; SSRR on the MuJoCo cells, as
    the paper's Table 10)."""
    runs: list[Run] = []
    for method in [m for m in TABLE_ALL_METHODS if m in methods]:
        seen = set()
        for cell in [c for c in TABLE_CELLS if c in cells]:
            task, dataset = cell.rsplit("-", 1)
            if method == "ssrr" and task not in MUJOCO_TASKS:
                continue
            if method == "pebble":
                if task in seen:
                    continue
                seen.add(task)
                runs.append(Run(task, "M", method, out / task / "pebble"))
            else:
                runs.append(Run(task, dataset, method, out / cell / method))
    return runs


def legacy_dir(task: str, dataset: str, results: pathlib.Path) -> pathlib.Path:
    """The README's own run of a PAIL cell (``readme_tables.CANONICAL``, else
    ``results/<task>-<dataset>``)."""
    from experiments.readme_tables import CANONICAL

    return results / CANONICAL.get((task, dataset), f"{task}-{dataset}")


def inspect(
    run: Run, results: pathlib.Path, readme_runs: bool = True, data: pathlib.Path | None = None
) -> Run:
    """``run`` with its state read from its folder (and, for PAIL with ``readme_runs``, the
    README's run, if that ran today's preset on the dataset shipped in ``data``, by default
    ``experiments/data``; else ``Run.earlier`` says in what it differs)."""
    from experiments.readme_tables import DATA, dataset_drift, drift_text, preset_drift

    summary = _summary(run.path, run.method)
    if summary is not None:
        return dataclasses.replace(run, state="done", summary=summary, source=run.path)
    if run.method == "pail" and readme_runs:
        source = legacy_dir(run.task, run.dataset, results)
        summary = _summary(source, run.method)
        why = None
        if summary is not None:
            if drift := preset_drift(source, run.task, run.dataset):
                why = f"an earlier preset, {drift_text(drift)}"
            elif now := dataset_drift(source, summary, DATA if data is None else data):
                why = f"an earlier build of its dataset (Demo now {now})"
            else:
                return dataclasses.replace(run, state="done", summary=summary, source=source)
        if why is not None:
            run = dataclasses.replace(run, earlier=(source, why))
    return _started(run, run.path, lambda record: record["methods"][run.method]["config"])


def _started(run: Run, folder: pathlib.Path, config: Callable[[dict], dict]) -> Run:
    """``run`` as partial, with the chunks ``folder``'s checkpoints hold of all, if ``folder``
    (a run's, or a sweep's) has its ``run_config.json`` (``config``: its config within); else
    unchanged."""
    config_path = folder / "run_config.json"
    if not config_path.exists():
        return run
    cfg = config(json.loads(config_path.read_text()))
    total = cfg["total_env_steps"] // (cfg["n_envs"] * cfg["iterations_per_chunk"])
    ckpts = folder / "checkpoints" / run.method if run.group is None else folder / "checkpoints"
    steps = [int(p.name) for p in ckpts.iterdir() if p.name.isdigit()] if ckpts.exists() else []
    return dataclasses.replace(run, state="partial", chunks=(max(steps, default=0), total))


def group_runs(
    runs: list[Run],
    out: pathlib.Path,
    queries: int | None = None,
    max_lanes: int | None = None,
    seeds: int = 5,
) -> list[list[Run]]:
    """``--datasets-as-lanes``: the unfinished runs in the units the table runs them in, each
    at its first run's place. A task's unfinished runs of one method whose presets have one
    configuration (each dataset's traced hyperparameters may differ) form one unit, lanes of
    one program (``Run.group``: its sweep's folder, ``<out>/<task>-<datasets>/<method>``),
    if there are two or more; a method without demonstrations (PEBBLE) runs alone, and so does
    a run begun alone (partial in its own folder). ``queries``: the presets' query budget
    (``--queries``). ``max_lanes`` (``--max-lanes``): a unit not yet begun of more than that
    many lanes (runs x ``seeds``) is split, ``_capped``."""
    from pail_jax.algorithms.methods import AS_LANE_OF, method_spec
    from pail_jax.presets import PRESETS

    units: list[list[Run]] = []
    by_key: dict[tuple, list[Run]] = {}
    for r in runs:
        if r.state == "done":
            continue
        spec = method_spec(r.method)
        alone = not spec.needs_demos
        if alone or r.state == "partial":  # a run begun alone goes on alone
            units.append([r])
            continue
        host = AS_LANE_OF.get(r.method, (r.method, {}))[0]  # MCE-IRL: in PAIL's program
        cfg = PRESETS[r.task](r.method, r.dataset, queries)[0]
        # one task's penalty weight is one W or none, and the sweep runs the datasets without it
        # at W with a scale of 0 (``experiments.sweep.shared_penalty``): one program
        key = (r.task, host, dataclasses.replace(cfg, method=host, disc_grad_penalty=0.0))
        if key not in by_key:
            by_key[key] = []
            units.append(by_key[key])
        by_key[key].append(r)
    units = [part for u in units for part in _by_product(u)]
    units = [part for u in units for part in _as_begun(u, out)]
    grouped = []
    for unit in (part for u in units for part in _capped(u, out, max_lanes, seeds)):
        if len(unit) > 1:
            folder = _group_folder(unit, out)
            unit = [
                _started(dataclasses.replace(r, group=folder), folder, lambda c: c["config"])
                for r in unit
            ]
        grouped.append(unit)
    return grouped


def _by_product(unit: list[Run]) -> list[list[Run]]:
    """A unit of several methods (a host and its guests, ``methods.AS_LANE_OF``) split so that
    each part's runs are every dataset with every method, as a sweep's lanes are: the datasets
    missing for all its methods together, the rest each method's own."""
    methods = unit_methods(unit)
    if len(methods) < 2:
        return [unit]
    per = {m: {r.dataset for r in unit if r.method == m} for m in methods}
    both = set.intersection(*per.values())
    parts = [[r for r in unit if r.dataset in both]] if both else []
    parts += [[r for r in unit if r.method == m and r.dataset not in both] for m in methods]
    return [p for p in parts if p]


def _capped(
    unit: list[Run], out: pathlib.Path, max_lanes: int | None, seeds: int
) -> list[list[Run]]:
    """``unit`` in parts of at most ``max_lanes`` lanes (runs x ``seeds``), each still every
    one of its datasets with every one of its methods: a part per few datasets with all the
    methods, or, where one dataset's methods are already too many, a part per few runs of one
    method. A GPU program of many lanes runs nearly a lane's full time again (30 lanes of
    hopper took 3.6x five on one H100, 2026-12-24), and on a lent machine whose checkpoints go
    back with it, a sweep longer than the machine is held cannot finish. A unit begun earlier
    (its folder holds a ``run_config.json``) goes on whole, as it began."""
    if max_lanes is None or len(unit) * seeds <= max_lanes or _begun(unit, out):
        return [unit]
    methods, datasets = unit_methods(unit), unit_datasets(unit)
    per = max_lanes // (len(methods) * seeds)  # datasets a part, every method
    if per >= 1:
        parts = [datasets[i : i + per] for i in range(0, len(datasets), per)]
        return [[r for r in unit if r.dataset in part] for part in parts]
    per = max(1, max_lanes // seeds)  # runs a part, one method
    runs = [[r for r in unit if r.method == m] for m in methods]
    return [mine[i : i + per] for mine in runs for i in range(0, len(mine), per)]


def unit_methods(unit: list[Run]) -> list[str]:
    """A unit's methods, in the table's order."""
    return list(dict.fromkeys(r.method for r in unit))


def unit_datasets(unit: list[Run]) -> list[str]:
    """A unit's datasets, in the table's order."""
    return list(dict.fromkeys(r.dataset for r in unit))


def _group_folder(unit: list[Run], out: pathlib.Path) -> pathlib.Path:
    datasets, methods = "".join(unit_datasets(unit)), "+".join(unit_methods(unit))
    return out / f"{unit[0].task}-{datasets}" / methods


def _begun(unit: list[Run], out: pathlib.Path) -> bool:
    """Whether a sweep of ``unit``'s runs was begun: its folder holds a ``run_config.json``."""
    return (_group_folder(unit, out) / "run_config.json").exists()


def _as_begun(unit: list[Run], out: pathlib.Path) -> list[list[Run]]:
    """``unit`` split so that a sweep of some of its datasets begun earlier (its folder holds
    a ``run_config.json``: e.g. hopper's L and M, from before its H joined them) goes on as it
    began, the rest as a unit of their own; ``[unit]`` where none was begun, or where the
    whole unit was. A part is every one of its datasets with every one of its methods, as a
    sweep's lanes are (PAIL's L, M and H with MCE-IRL's L and M would name the whole's folder)."""
    if len(unit) < 3 or _begun(unit, out):
        return [unit]
    for size in range(len(unit) - 1, 1, -1):
        for part in map(list, itertools.combinations(unit, size)):
            product = len(unit_methods(part)) * len(unit_datasets(part)) == len(part)
            if product and _begun(part, out):
                rest = [r for r in unit if r not in part]
                return [part, *_as_begun(rest, out)]
    return [unit]


def _summary(path: pathlib.Path, method: str) -> dict | None:
    file = path / "summary.json"
    if not file.exists():
        return None
    summary = json.loads(file.read_text())
    return summary if method in summary.get("final", {}) else None


def wall_s(run: Run) -> float | None:
    """A done run's training seconds over all its invocations (``timing.jsonl``; for a run that
    was lanes of a sweep, its lanes' share of the sweep's), or for a run from before that file,
    its compile time plus its env steps at its steady rate; ``None`` where neither is known (a
    summary written by a ``--resume`` that had nothing to train)."""
    from experiments.readme_tables import method_wall_s

    if "sweep" in run.summary:  # lanes of a sweep: their share of its time
        return run.summary["sweep"]["share_s"]
    if (run.source / "timing.jsonl").exists():
        return method_wall_s(run.source, run.method)
    timing = run.summary.get("timing", {}).get(run.method, {})
    if not timing.get("steady_env_steps_per_s"):  # None (one chunk) or 0 (older summaries)
        return None
    steps = run_steps(run) * len(run.summary["seeds"])
    return timing["compile_s"] + steps / timing["steady_env_steps_per_s"]


def run_steps(run: Run) -> int:
    """Env steps per seed of ``run`` at its preset (or as its summary recorded)."""
    if run.summary is not None:
        return int(run.summary["run"]["methods"][run.method]["config"]["total_env_steps"])
    from pail_jax.presets import PRESETS

    return PRESETS[run.task](run.method, run.dataset)[0].total_env_steps


# Runs of a method that trains more than once: SSRR's AIRL stage, then SAC on its reward, the
# same env steps each (its timing rows are the last stage's).
STAGES = {"ssrr": 2}


LANE_BENCH = {  # the lanes' kind: (its bench rows' ratio field, the field listing the lanes)
    "datasets": ("wall_ratio_to_one_dataset", "datasets"),  # experiments.bench --datasets
    "methods": ("wall_ratio_to_one_method", "methods"),  # experiments.bench --methods
}


def lanes_factor(
    bench: pathlib.Path | None = None, kind: str = "datasets"
) -> tuple[float, str | None]:
    """A grouped run's device time as a fraction of the same run alone, from the newest GPU row
    of a lanes bench in ``bench/*.jsonl``, with the row's file; ``(1.0, None)`` without such a
    row. ``kind`` ``datasets``: ``experiments.bench --datasets``, the steady time of D datasets
    x S seeds as lanes over that of S seeds, divided by D; ``methods``: ``--methods``, M methods
    (MCE-IRL's lanes in PAIL's program) x S seeds over S seeds of the first, divided by M.
    Steady state only: the sweep's one compile is left out, as it is for a run alone."""
    bench = ROOT / "bench" if bench is None else bench
    ratio, listing = LANE_BENCH[kind]
    found: tuple[str, float, str] | None = None
    for path in sorted(bench.glob("*.jsonl")):
        for line in path.read_text().splitlines():
            r = json.loads(line) if line.strip() else {}
            if ratio in r and r.get("hardware", "").startswith("gpu:"):
                n = len(r[listing].split(","))
                if found is None or r["date"] >= found[0]:
                    found = (r["date"], r[ratio] / n, path.name)
    return (1.0, None) if found is None else (found[1], found[2])


def run_kind(run: Run) -> str:
    """How ``run`` ran or will run: ``alone``, or as lanes of a sweep of a task's ``datasets``
    (one method) or of several ``methods`` (their folder ``<task>-<datasets>/pail+mce_irl``)."""
    if run.state == "done":
        if "sweep" not in run.summary:
            return "alone"
        out = pathlib.Path(run.summary["sweep"].get("out", ""))
        return "methods" if "+" in out.name else "datasets"
    if run.group is None:
        return "alone"
    return "methods" if "+" in run.group.name else "datasets"


def estimates(
    runs: list[Run],
    factor: float | None = None,
    reference: list[Run] | None = None,
    methods_factor: float | None = None,
) -> dict[str, float]:
    """Device seconds each unfinished run still needs (by ``Run.name``), from the finished GPU
    runs' seconds per env step (those of ``runs`` and of ``reference``, finished runs of
    another table, such as Table 2's for a table of another query budget): those of its own
    kind first (``run_kind``: a run alone, or lanes of a sweep with their share of its time),
    then of the other kinds, scaled by the kinds' fractions of a run alone: ``factor`` for
    lanes of datasets, ``methods_factor`` for lanes of methods (``lanes_factor()`` of each kind
    where not given)."""
    factors = {
        "alone": 1.0,
        "datasets": lanes_factor()[0] if factor is None else factor,
        "methods": lanes_factor(kind="methods")[0] if methods_factor is None else methods_factor,
    }
    rates: dict[tuple[str, str, str], list[float]] = {}
    for r in [*runs, *(reference or [])]:
        seconds = wall_s(r) if r.state == "done" else None
        if seconds is not None and r.summary["hardware"].startswith("gpu:"):
            key = (r.method, r.task, run_kind(r))
            rates.setdefault(key, []).append(seconds / run_steps(r))

    def pooled(method: str, task: str | None, kind: str) -> list[float]:
        return [
            x
            for (m, t, k), found in rates.items()
            if m == method and task in (None, t) and k == kind
            for x in found
        ]

    def rate(method: str, task: str, kind: str) -> float:
        others = [k for k in factors if k != kind]
        tries = [(method, task, kind), (method, None, kind)]
        tries += [(method, task, k) for k in others] + [(method, None, k) for k in others]
        tries += [("pail", None, k) for k in (kind, *others)]
        for who, where, k in tries:
            if found := pooled(who, where, k):
                return float(np.mean(found)) * factors[kind] / factors[k]
        return DEFAULT_RUN_S / 1e6 * factors[kind]

    left = {}
    for r in runs:
        if r.state == "done":
            continue
        fraction = 1.0 if r.chunks is None else 1.0 - r.chunks[0] / max(r.chunks[1], 1)
        seconds = rate(r.method, r.task, run_kind(r)) * run_steps(r) * fraction
        left[r.name] = seconds * STAGES.get(r.method, 1)
    return left


def own_pace(run: Run) -> tuple[str, float] | None:
    """A partial run's device (its last invocation's ``hardware``) and its steady seconds per
    chunk there, from ``timing.jsonl``: the chunks after each invocation's first, whose
    ``wall_s`` also holds the compile. ``None`` without two such chunks."""
    file = run.path / "timing.jsonl"
    if not file.exists():
        return None
    rows = [json.loads(line) for line in file.read_text().splitlines() if line.strip()]
    rows = [r for r in rows if r.get("method") == run.method]
    if not rows:
        return None
    device = rows[-1]["hardware"]
    seconds, chunks = 0.0, 0
    for inv in sorted({r["invocation"] for r in rows}):
        mine = [r for r in rows if r["invocation"] == inv and r["hardware"] == device]
        if len(mine) >= 2:
            seconds += mine[-1]["wall_s"] - mine[0]["wall_s"]
            chunks += mine[-1]["chunk"] - mine[0]["chunk"]
    return (device, seconds / chunks) if chunks > 0 else None


def status_text(
    runs: list[Run],
    title: str = "Table 2",
    reference: list[Run] | None = None,
    seeds: int = 5,
) -> str:
    """Every run's state and the device time left, as printed by ``--status`` (the rates also
    from ``reference``'s finished runs, ``estimates``), then each sweep's runs, lanes (runs x
    ``seeds``) and time left together."""
    factor, source = lanes_factor()
    by_method, methods_source = lanes_factor(kind="methods")
    left = estimates(runs, factor, reference, by_method)
    done = [r for r in runs if r.state == "done"]
    partial = [r for r in runs if r.state == "partial"]
    lines = [
        f"{title}: {len(done)} of {len(runs)} runs done, {len(partial)} partial, "
        f"{len(runs) - len(done) - len(partial)} missing; about {sum(left.values()) / 3600:.1f} h "
        "of device time left (one GPU; estimates from the finished GPU runs)",
    ]
    kinds = {run_kind(r) for r in runs if r.state != "done"}
    if source is not None and "datasets" in kinds:
        lines.append(
            f"Lanes of a sweep: {factor:.2f} of a run alone where no grouped run has finished "
            f"(bench/{source}, steady state)"
        )
    if methods_source is not None and "methods" in kinds:
        lines.append(
            f"Lanes of several methods: {by_method:.2f} of a run alone where no such run has "
            f"finished (bench/{methods_source}, steady state)"
        )
    lines.append("")
    width = max(len(r.name) for r in runs)
    for r in runs:
        if r.state == "done":
            result = r.summary.get("results", {}).get(r.method, {}).get("final_normalised_return")
            shown = f"{result[0]:.2f} ± {result[1]:.2f}" if result else "-"
            device = r.summary["hardware"].split(",")[0]
            where = r.source.relative_to(ROOT) if r.source.is_relative_to(ROOT) else r.source
            what = f"done      {shown}  ({device}, {r.summary['date']}, {where})"
        elif r.state == "partial":
            done, total = r.chunks
            what = f"partial   {done}/{total} chunks, ~{left[r.name] / 60:.0f} min left"
            pace = own_pace(r)
            if pace is not None and not pace[0].startswith("gpu:"):
                device, per_chunk = pace
                what += (
                    f" (so far on {device.split(',')[0]}: {per_chunk:.0f} s a chunk, "
                    f"~{per_chunk * (total - done) / 3600:.1f} h left at that pace)"
                )
        else:
            what = f"missing   ~{left[r.name] / 60:.0f} min"
        if r.group is not None and r.state != "done":
            where = r.group.relative_to(ROOT) if r.group.is_relative_to(ROOT) else r.group
            what += f" (lanes of {where})"
        if r.earlier is not None and r.state != "done":
            folder, differ = r.earlier
            where = folder.relative_to(ROOT) if folder.is_relative_to(ROOT) else folder
            what += f" ({where}: {differ})"
        lines.append(f"  {r.name:<{width}}  {what}")
    sweeps: dict[pathlib.Path, list[Run]] = {}
    for r in runs:
        if r.group is not None and r.state != "done":
            sweeps.setdefault(r.group, []).append(r)
    if sweeps:
        lines += ["", "Sweeps (one program each; its lanes' device time left together):"]
        for folder, mine in sweeps.items():
            where = folder.relative_to(ROOT) if folder.is_relative_to(ROOT) else folder
            lanes = sum(len(r.summary["seeds"]) if r.summary else seeds for r in mine)
            total = sum(left[r.name] for r in mine) / 60
            lines.append(f"  {where}: {len(mine)} runs, {lanes} lanes, ~{total:.0f} min")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """``python -m experiments.table``: the flags of ``pail-jax table`` (``cli.TableArgs``)."""
    return module_main("table", argv, execute)


def execute(args: TableArgs, argv: list[str]) -> int:
    """Print the status, or run what is left; returns the exit status."""
    if args.seeds < 1:
        print(f"error: --seeds must be at least 1, got {args.seeds}", file=sys.stderr)
        return 2
    if args.max_lanes is not None and args.max_lanes < 1:
        print(f"error: --max-lanes must be at least 1, got {args.max_lanes}", file=sys.stderr)
        return 2
    if args.max_lanes is not None and not args.datasets_as_lanes:
        print("error: --max-lanes splits the sweeps of --datasets-as-lanes: give both",
              file=sys.stderr)  # fmt: skip
        return 2
    out, results = pathlib.Path(args.out), ROOT / "results"
    cells = list(args.cells) or list(TABLE_CELLS)
    methods = list(args.methods) or list(QUERY_METHODS if args.queries else TABLE_METHODS)
    if args.queries is not None:
        from pail_jax.presets import preset

        if args.out == TableArgs.out:  # Table 2's folder holds the preset's budget
            out = pathlib.Path(f"{TableArgs.out}-queries{args.queries}")
        try:
            for task, method in {(c.rsplit("-", 1)[0], m) for c in cells for m in methods}:
                preset(task, method, "M", args.queries)  # refuses a method asking none
        except ValueError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
    # the README's PAIL runs asked the preset's 60 queries: not a run of another budget
    readme_runs = args.queries is None
    runs = [inspect(r, results, readme_runs) for r in planned(cells, methods, out)]
    if args.datasets_as_lanes:
        units = group_runs(runs, out, args.queries, args.max_lanes, args.seeds)
    else:
        units = [[r] for r in runs if r.state != "done"]
    now = {r.name: r for unit in units for r in unit}
    runs = [now.get(r.name, r) for r in runs]
    if args.status:
        title, reference = "Table 2", None
        if args.queries is not None:  # its time from Table 2's runs until its own finish
            title = f"Table 2 at {args.queries} queries"
            table2 = planned(cells, methods, pathlib.Path(TableArgs.out))
            reference = [r for r in (inspect(r, results) for r in table2) if r.state == "done"]
        print(status_text(runs, title, reference, args.seeds))
        return 0
    from experiments import readme_tables, run, sweep, table_figures

    t0 = time.perf_counter()
    for unit in units:
        r = unit[0]
        common = [
            "--seeds", ",".join(map(str, range(args.seeds))) if r.group else str(args.seeds),
            "--checkpoint-every", "1", "--keep", "1", "--no-progress",
        ]  # fmt: skip
        if r.group is None:
            name, main = r.name, run.main
            where = ["--task", r.task, "--dataset", r.dataset, "--methods", r.method]
            argv_run = [*where, "--out", str(r.path), *common]
        else:
            methods = unit_methods(unit)
            name, main = f"{r.group.parent.name}/{r.group.name}", sweep.main
            cell_dirs = (
                out / f"{r.task}-{{dataset}}" / ("{method}" if len(methods) > 1 else r.method)
            )
            datasets = ",".join(unit_datasets(unit))
            which = ["--methods", ",".join(methods)] if len(methods) > 1 else ["--method", r.method]
            where = ["--task", r.task, *which, "--datasets", datasets]
            argv_run = [*where, "--out", str(r.group), "--cell-dirs", str(cell_dirs), *common]
        if args.queries is not None:
            argv_run += ["--queries", str(args.queries)]
        argv_run += xla_options_argv(args)
        if r.state == "partial":
            argv_run.append("--resume")
        if args.max_wall is not None:
            budget = args.max_wall - (time.perf_counter() - t0)
            if budget <= 0:
                print(f"--max-wall {args.max_wall:g} s reached before {name}; rerun to go on",
                      file=sys.stderr)  # fmt: skip
                return EXIT_MAX_WALL
            argv_run += ["--max-wall", f"{budget:.0f}"]
        command = "run" if r.group is None else "sweep"
        print(f"table: {name} ({r.state}): pail-jax {command} {' '.join(argv_run)}", flush=True)
        status = main(argv_run)
        if status != 0:
            print(f"table: {name} stopped with status {status}; rerun to go on", file=sys.stderr)
            return status
        if (ROOT / TRIMMED).exists():
            print(
                f"table: {name} done; the README and figures are not redrawn in a trimmed tree "
                f"({TRIMMED}): after extracting, run python -m experiments.readme_tables "
                "--write README.md and python -m experiments.table_figures",
                flush=True,
            )
            continue
        if args.readme and readme_runs:  # the README's tables are of the preset's budget
            readme_tables.main(["--write", args.readme])
        table_figures.write_figures(results, out, readme_runs)
    return 0


if __name__ == "__main__":
    sys.exit(main())
