"""``python -m experiments.readme_tables [--write README.md]``: the README's results and speed
tables, generated from ``results/*/summary.json`` and the paper's numbers
(``experiments/data/paper_tables.json``), and from ``bench/*.jsonl``, so that no number in
them is typed by hand.

Without ``--write`` it prints the tables; with it, it replaces the text between
``<!-- results:begin -->`` and ``<!-- results:end -->`` (the results) and between
``<!-- bench:begin -->`` and ``<!-- bench:end -->`` (the speed) in the given file, and between
``<!-- datasets:begin -->`` and ``<!-- datasets:end -->`` the datasets' table from their cards
(docs/tasks.md), and between ``<!-- controlled:begin -->`` and ``<!-- controlled:end -->``
the controlled runs (``CONTROLLED_RUNS``): each of these blocks that the file has. ``--check``
exits 1 when a block differs from what the records give (the test suite runs it on README.md
and docs/tasks.md).
"""

import argparse
import json
import pathlib
import sys

import numpy as np

from pail_jax.algorithms.methods import method_spec
from pail_jax.config import NO_FIELD, legacy_value

ROOT = pathlib.Path(__file__).resolve().parents[1]
PAPER = ROOT / "experiments" / "data" / "paper_tables.json"
BEGIN, END = "<!-- results:begin -->", "<!-- results:end -->"
BENCH_BEGIN, BENCH_END = "<!-- bench:begin -->", "<!-- bench:end -->"
DATASETS_BEGIN, DATASETS_END = "<!-- datasets:begin -->", "<!-- datasets:end -->"
CONTROLLED_BEGIN, CONTROLLED_END = "<!-- controlled:begin -->", "<!-- controlled:end -->"
DATA = ROOT / "experiments" / "data"
BENCH = ROOT / "bench"
# experiments.bench's variants as the speed table names them, one phase more each
BENCH_VARIANTS = {"env": "env only", "sac": "+ SAC", "disc": "+ discriminator", "full": "PAIL"}
# The run that stands for a cell where a cell was run more than once (the others are in
# docs/locomotion.md); every other cell is results/<task>-<dataset>/.
CANONICAL = {
    ("cheetah_run", "M"): "cheetah_run-M-expert2c",
    ("halfcheetah", "M"): "halfcheetah-M-gp10",
    ("hopper", "L"): "hopper-L-gp10",
    ("hopper", "M"): "hopper-M-gp10",
    ("walker2d", "M"): "walker2d-M-gp10",
}
TASK_ORDER = ("ant", "halfcheetah", "hopper", "humanoid", "walker2d", "cheetah_run",
              "quadruped_walk", "walker_walk")  # fmt: skip


def _pm(mean: float, sd: float, digits: int = 2) -> str:
    return f"{mean:.{digits}f} ± {sd:.{digits}f}"


# Table 1's rows and the run each comes from (seeds 0-4 of the shipped dataset in each). PAIL
# from the run after the B-Pref epoch length became the default; MCE-IRL does not fit a reward
# model, so results/gridworld's row is what `make experiment` gives now; PEBBLE and BC-PEBBLE
# from the reruns after the blocked k-NN (the 2026-12-16 runs of the brute force are
# gridworld-pebble and gridworld-bc_pebble). Each row: (method, run, what the row's label adds
# to the method's); the paper's values go beside the plain rows only.
GRIDWORLD_RUNS = [
    ("pail", "gridworld-btlabelled", ""),
    ("mce_irl", "gridworld", ""),
    ("pebble", "gridworld-pebble-knnblocks", ""),
    ("bc_pebble", "gridworld-bc_pebble-knnblocks", ""),
    ("bc_pebble", "gridworld-bc_pebble-nounsup", "no unsupervised phase"),
    # run before the sessions queried D^d too (fixed 2026-12-16): its pool was the ring only
    ("bc_pebble", "gridworld-bc_pebble-ringonly", "queries from recent episodes only"),
    ("sail_sac", "gridworld-sail_sac", ""),
    ("ailp", "gridworld-ailp", ""),
    ("airl", "gridworld-ssrr-alpha1", "SSRR's first stage"),
    ("ssrr", "gridworld-ssrr-alpha1", ""),
]


def method_wall_s(run_dir: pathlib.Path, method: str) -> float:
    """Seconds ``method`` trained in ``run_dir``, summed over the run's invocations, from
    ``timing.jsonl`` (whose ``wall_s`` counts from each invocation's start, across the methods
    it ran one after another)."""
    rows = [json.loads(line) for line in (run_dir / "timing.jsonl").read_text().splitlines()]
    total = 0.0
    for inv in sorted({r["invocation"] for r in rows}):
        mine = [r for r in rows if r["invocation"] == inv]
        first = next((i for i, r in enumerate(mine) if r["method"] == method), None)
        if first is None:
            continue
        start = mine[first - 1]["wall_s"] if first else 0.0
        total += max(r["wall_s"] for r in mine if r["method"] == method) - start
    return total


def _gridworld_rates(final: dict) -> tuple[str, str]:
    """Arrival and out rate (%) of a GridWorld run's final evaluation, mean ± std over seeds."""
    return tuple(
        _pm(100 * np.mean(final[k]), 100 * np.std(final[k]))
        for k in ("eval/arrival_rate", "eval/out_rate")
    )


def gridworld_table(results: pathlib.Path, paper: dict) -> str:
    """Table 1: arrival and out rate (%) of the final evaluation, mean ± std over seeds."""
    card = json.loads((ROOT / "experiments/data/gridworld_M.json").read_text())
    p = paper["table1"]
    lines = [
        "| GridWorld (Table 1) | Arrival (%) | Out (%) | paper: Arrival (%) | paper: Out (%) "
        "| run |",
        "| --- | --- | --- | --- | --- | --- |",
        f"| Demo (imp) | {100 * card['arrival_rate']:.2f} | {100 * card['out_rate']:.2f} | "
        f"{p['demo']['arrival']:.2f} | {p['demo']['out']:.2f} | |",
    ]
    walls: dict[tuple[str, str], float] = {}
    for method, run, variant in GRIDWORLD_RUNS:
        path = results / run / "summary.json"
        if not path.exists():
            continue
        s = json.loads(path.read_text())
        ours = " | ".join(_gridworld_rates(s["final"][method]))
        paper_row = method in p and not variant
        theirs = (
            " | ".join(_pm(*p[method][k]) for k in ("arrival", "out")) if paper_row else "- | -"
        )
        walls[run, method] = method_wall_s(results / run, method)
        minutes = walls[run, method] / 60
        where = (
            f"[`{run}`](results/{run}/) ({len(s['seeds'])} seeds, {s['date']}, {minutes:.0f} min)"
        )
        label = method_spec(method).label + (f", {variant}" if variant else "")
        lines.append(f"| {label} | {ours} | {theirs} | {where} |")
    lines += [
        "",
        f"The {len(walls)} runs above trained for {sum(walls.values()) / 3600:.1f} h of 2-core CPU "
        "in all (from each run's `timing.jsonl`, as it ran: some beside other jobs).",
    ]
    return "\n".join(lines)


# Controlled runs (issue 28): one change between two runs of one cell on the same seeds. Each row:
# (what changed, the config fields that changed, the run before, the run after[, the fields that
# differ without changing what ran, each with the reason]); a traced change can be two lane
# groups of one sweep instead, each side "sweeps/<run>:<field>=<value>" (``_sweep_pair_row``).
# The generator checks the pair: the
# same task, dataset, method and seeds, and run configs that differ in no other field (one the
# older run lacks is taken at the value its code ran with, ``_legacy``; ``eval_points`` only
# adds evaluations between chunk ends and is named under the table).
ONE_BT_STEP = "the same run, one BT step an epoch either way (at most 65 queries, batch 128)"
CONTROLLED_RUNS = [
    ("B-Pref's BT epoch, ceil(labelled / batch) steps (now the default)", ("bt_epoch_steps",),
     "gridworld", "gridworld-btlabelled"),
    ("BPref's reward model: LeakyReLU hidden layers, tanh output",
     ("reward_hidden_activation", "reward_output_activation"),
     "gridworld-default-10seeds", "gridworld-bpref_reward-10seeds"),
    ("`sac_fused` (issue 29's speed lever, off)", ("sac_fused",),
     "gridworld-sac_fused-ref", "gridworld-sac_fused"),
    ("`critic_vmap`: the twin critics as one batched MLP (issue 29's speed lever, off)",
     ("critic_vmap",), "gridworld-sac_fused-ref", "gridworld-critic_vmap"),
    ("`critic_vmap`: the twin critics as one batched MLP (issue 29's speed lever, off)",
     ("critic_vmap",), "hopper-M-gp10", "hopper-M-gp10-critic_vmap"),
    ("Appendix D.5's 1 : 2 discriminator to SAC updates (now the preset)", ("n_disc_updates",),
     "halfcheetah-M", "halfcheetah-M-1to2"),
    ("`mean_action_envs=8`: 8 of the 32 envs act by tanh of the mean", ("mean_action_envs",),
     "halfcheetah-M-1to2", "halfcheetah-M-meanact8", {"bt_epoch_steps": ONE_BT_STEP}),
    ("Table 9's fixed SAC temperature, alpha 0.03 (the preset learns it)", ("auto_alpha", "alpha"),
     "halfcheetah-M-1to2", "halfcheetah-M-alpha0.03", {"bt_epoch_steps": ONE_BT_STEP}),
    ("f-IRL's discriminator output: the logit clipped to ±10 (ours: tanh, ±1)",
     ("disc_output", "reward_bound"),
     "halfcheetah-M-1to2", "halfcheetah-M-clip10", {"bt_epoch_steps": ONE_BT_STEP}),
    ("DAC's gradient penalty on the discriminator, weight 10 (halfcheetah's preset)",
     ("disc_grad_penalty",),
     "halfcheetah-M-1to2", "halfcheetah-M-gp10", {"bt_epoch_steps": ONE_BT_STEP}),
    ("DAC's gradient penalty on the discriminator, weight 10 (walker2d's preset)",
     ("disc_grad_penalty",),
     "walker2d-M", "walker2d-M-gp10", {"bt_epoch_steps": ONE_BT_STEP}),
    ("DAC's gradient penalty on the discriminator, weight 10 (hopper L's preset)",
     ("disc_grad_penalty",),
     "hopper-L", "hopper-L-gp10", {"bt_epoch_steps": ONE_BT_STEP}),
    ("DAC's gradient penalty on the discriminator, weight 10 (hopper M's preset)",
     ("disc_grad_penalty",),
     "hopper-M", "hopper-M-gp10", {"bt_epoch_steps": ONE_BT_STEP}),
    ("DAC's gradient penalty on the discriminator, weight 10 (not hopper H's preset)",
     ("disc_grad_penalty",),
     "hopper-H", "hopper-H-gp10", {"bt_epoch_steps": ONE_BT_STEP}),
    ("DAC's gradient penalty on the discriminator, weight 10 (not hopper H's preset), seeds 5-9",
     ("disc_grad_penalty",),
     "hopper-H-s5", "hopper-H-s5-gp10"),
    ("BPref's reward model: LeakyReLU hidden layers, tanh output",
     ("reward_hidden_activation", "reward_output_activation"),
     "walker2d-M", "walker2d-M-bprefreward", {"bt_epoch_steps": ONE_BT_STEP}),
    ("DAC's gradient penalty on the discriminator, weight 10 (cheetah_run's preset)",
     ("disc_grad_penalty",),
     "cheetah_run-M", "cheetah_run-M-gp10", {"bt_epoch_steps": ONE_BT_STEP}),
    ("Eq. 5's discount of r^p, 0.99 (the preset: undiscounted, 1)", ("pref_discount",),
     "sweeps/walker2d-pail-pref_discount:pref_discount=1",
     "sweeps/walker2d-pail-pref_discount:pref_discount=0.99"),
]  # fmt: skip


def _legacy(field: str):
    """The value an older run that lacks ``field`` (a ``_flat`` name, ``teacher.`` nested) ran
    with, by ``config.legacy_value``; ``NO_FIELD`` for a field no config dataclass has."""
    top, _, sub = field.partition(".")
    for part in ("config", "hparams"):
        value = legacy_value(part, top)
        if value is not NO_FIELD:
            return value.get(sub, NO_FIELD) if sub and isinstance(value, dict) else value
    return NO_FIELD


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float):  # a run stores float32 values
        return bool(np.isclose(a, b, rtol=1e-6, atol=0))
    return a == b


def _flat(record: dict) -> dict:
    """A method's ``run_record`` as one flat dict (``teacher.`` nested)."""
    flat = {}
    for part in ("config", "hparams"):
        for k, v in record[part].items():
            items = v.items() if isinstance(v, dict) else [("", v)]
            flat |= {f"{k}.{sub}" if sub else k: x for sub, x in items}
    return flat


def _compare(fa: dict, fb: dict) -> tuple[dict, dict, set]:
    """Two flat configs over the union of their fields, and the fields whose values differ; a
    field one lacks is taken at the value the older code ran with (``_legacy``), and a field
    that no config has is not compared."""
    keys = fa.keys() | fb.keys()
    va = {k: fa[k] if k in fa else _legacy(k) for k in keys}
    vb = {k: fb[k] if k in fb else _legacy(k) for k in keys}
    differ = {k for k in keys if NO_FIELD not in (va[k], vb[k]) and not _same(va[k], vb[k])}
    return va, vb, differ


# Fields in which a Table 2 cell's run may differ from today's preset without changing what it
# trained: evaluations between chunk ends, and the BT epoch's steps, one either way at the
# protocol's 60 queries (batch 128).
PRESET_SAME = {"eval_points", "bt_epoch_steps"}


def preset_drift(run_dir: pathlib.Path, task: str, dataset: str, method: str = "pail") -> dict:
    """``{field: (the run's value, today's)}`` for each field in which a cell's run differs from
    today's ``locomotion_preset`` (what ``make experiment`` runs now), ``PRESET_SAME`` aside."""
    from pail_jax.config import run_record
    from pail_jax.presets import locomotion_preset

    today = _flat(run_record(*locomotion_preset(task, method, dataset)))
    ran, now, differ = _compare(_fields(run_dir, method), today)
    return {k: (ran[k], now[k]) for k in sorted(differ - PRESET_SAME)}


def drift_text(drift: dict, quote: str = "") -> str:
    """``preset_drift``'s answer in words: ``field 0.0 (today 10.0), ...``, each field name
    between ``quote``s (a backtick in Markdown)."""
    return ", ".join(f"{quote}{k}{quote} {a!r} (today {b!r})" for k, (a, b) in drift.items())


def _fields(run_dir: pathlib.Path, method: str) -> dict:
    """A run's config and hyperparameters of ``method`` as one flat dict."""
    return _flat(json.loads((run_dir / "run_config.json").read_text())["methods"][method])


def _cell_result(s: dict, method: str) -> str:
    """The cell's number: arrival / out (%) on GridWorld, else the normalised return (the mean
    of each seed's last 3 chunk-end evaluations, whatever the run's ``eval_points``)."""
    if s["task"] == "gridworld":
        return " / ".join(_gridworld_rates(s["final"][method]))
    return _pm(*s["results"][method]["final_normalised_return"])


def dataset_build(run_dir: pathlib.Path, summary: dict) -> tuple | None:
    """Which build of its dataset a run trained on, as far as its records say: ``("sha256",
    digest)`` where it recorded one (``demos_sha256``), else ``("demo", avg, best)`` from its
    summary (rounded to 1e-6), else None."""
    config = run_dir / "run_config.json"
    digest = json.loads(config.read_text()).get("demos_sha256") if config.exists() else None
    if digest is not None:
        return ("sha256", digest)
    r = summary.get("results", {})
    if "demo_avg" in r and "demo_best" in r:
        return ("demo", round(r["demo_avg"], 6), round(r["demo_best"], 6))
    return None


def _lanes_of(name: str) -> tuple[str, str, str]:
    """``"sweeps/<run>:<field>=<value>"`` (a ``CONTROLLED_RUNS`` side that is one lane group of
    an ``experiments.sweep``) -> ``(folder, field, value)``; ``ValueError`` for another form."""
    folder, _, group = name.partition(":")
    field, eq, value = group.partition("=")
    if not (folder and field and eq and value):
        raise ValueError(f"{name!r}: a sweep's side is '<folder>:<field>=<value>'")
    return folder, field, value


def _sweep_pair_row(results: pathlib.Path, label: str, changed, before: str, after: str) -> str:
    """A controlled pair from two lane groups of one sweep (one program, so no compile between
    them): the same folder and seeds, the swept field the one change; each side's number as
    ``experiments.sweep_report`` gives it (the mean of each seed's last 3 evaluations)."""
    from experiments import sweep_report

    (fa, field, va), (fb, fieldb, vb) = _lanes_of(before), _lanes_of(after)
    if fa != fb or field != fieldb:
        raise ValueError(f"{before} and {after}: not two lane groups of one sweep's field")
    summary = json.loads((results / fa / "summary.json").read_text())
    if summary.get("field") != field or tuple(changed) != (field,):
        raise ValueError(f"{fa} sweeps {summary.get('field')!r}: the change must be that field")
    columns = sweep_report._columns(summary["task"])
    rows = sweep_report._rows(summary, columns)
    side = {}
    for name, value in ((before, va), (after, vb)):
        found = [r for r in rows if _same(float(r[field]), float(value))]
        if len(found) != 1:
            raise ValueError(f"{name}: {fa} has {len(found)} lane groups at {field}={value}")
        side[name] = found[0]
    if side[before]["seeds"] != side[after]["seeds"]:
        raise ValueError(f"{before} and {after}: not the same seeds")
    if _same(float(va), float(vb)):
        raise ValueError(f"{before} and {after} do not differ in {field}")
    numbers = [" / ".join(_pm(*side[n][c]) for c in columns) for n in (before, after)]
    gridworld = summary["task"] == "gridworld"
    what = "arrival / out (%), mean of the last 3" if gridworld else "normalised return"
    cell = f"{summary['task']} {summary['dataset']}, {len(side[before]['seeds'])} seeds: {what}"
    where = (
        f"[`{fa}`](results/{fa}/), `{field}` {va} and {vb} as lanes of one program "
        f"({_device(summary['hardware'])}, {summary['date']})"
    )
    return f"| {label} | {cell} | {numbers[0]} | {numbers[1]} | {where} |"


def controlled_table(results: pathlib.Path = ROOT / "results", runs=None, method: str = "pail"):
    """Issue 28's controlled runs (``CONTROLLED_RUNS``): each change, its cell's number before
    and after on the same seeds, with both runs' device and date; ``ValueError`` for a pair that
    is not one change."""
    lines = [
        "| change | cell | before | after | runs (device, date) |",
        "| --- | --- | --- | --- | --- |",
    ]
    notes: dict[tuple, list[str]] = {}  # (field, before, after, reason) -> the pairs
    for row in CONTROLLED_RUNS if runs is None else runs:
        label, changed, before, after = row[:4]
        if ":" in before or ":" in after:  # two lane groups of one sweep
            lines.append(_sweep_pair_row(results, label, changed, before, after))
            continue
        same = row[4] if len(row) > 4 else {}  # fields that differ without changing the run
        a, b = (json.loads((results / r / "summary.json").read_text()) for r in (before, after))
        for key in ("task", "dataset", "seeds"):
            if a[key] != b[key]:
                raise ValueError(f"{before} and {after}: not the same {key}")
        builds = [dataset_build(results / r, s) for r, s in ((before, a), (after, b))]
        if all(builds) and builds[0][0] == builds[1][0] and builds[0] != builds[1]:
            raise ValueError(f"{before} and {after}: not the same build of the dataset")
        va, vb, differ = _compare(
            _fields(results / before, method), _fields(results / after, method)
        )
        # more evaluation points between chunk ends: the curves, not the training or the number
        other = sorted(differ - set(changed) - set(same) - {"eval_points"})
        if other:
            raise ValueError(f"{before} and {after} also differ in {', '.join(other)}")
        if not differ & set(changed):
            raise ValueError(f"{before} and {after} do not differ in {', '.join(changed)}")
        if stale := sorted(set(same) - differ):
            raise ValueError(f"{before} and {after} do not differ in {', '.join(stale)}")
        why = dict(same)
        if "eval_points" in differ:
            why["eval_points"] = (
                "evaluations between chunk ends, for the curves; both numbers are the mean of "
                "the last 3 chunk-end evaluations"
            )
        for k, reason in sorted(why.items()):
            notes.setdefault((k, repr(va[k]), repr(vb[k]), reason), []).append(
                f"{before} → {after}"
            )
        where = " · ".join(
            f"[`{r}`](results/{r}/) ({_device(s['hardware'])}, {s['date']})"
            for r, s in ((before, a), (after, b))
        )
        what = "arrival / out (%)" if a["task"] == "gridworld" else "normalised return"
        cell = f"{a['task']} {a['dataset']}, {len(a['seeds'])} seeds: {what}"
        ra, rb = _cell_result(a, method), _cell_result(b, method)
        lines.append(f"| {label} | {cell} | {ra} | {rb} | {where} |")
    if notes:
        told = [
            f"`{k}` {x} → {y} ({', '.join(pairs)}): {reason}"
            for (k, x, y, reason), pairs in notes.items()
        ]
        lines += [
            "",
            "Fields that also differ, without changing what is compared: " + "; ".join(told) + ".",
        ]
    return "\n".join(lines)


def table2_summary(results: pathlib.Path, task: str, dataset: str, method: str) -> dict | None:
    """The summary of ``method``'s run of a cell in ``results/table2/`` (``experiments.table``;
    PEBBLE's one run per task), if it finished."""
    where = task if method == "pebble" else f"{task}-{dataset}"
    path = results / "table2" / where / method / "summary.json"
    if not path.exists():
        return None
    s = json.loads(path.read_text())
    return s if method in s.get("results", {}) else None


def dataset_drift(run_dir: pathlib.Path, summary: dict, data: pathlib.Path = DATA) -> str | None:
    """Where the run in ``run_dir`` trained on another build of its dataset than the one shipped
    in ``data``: the shipped build's Demo (avg / best), else None. By the digests where the run
    recorded one (``demos_sha256``, since 2026-12-24) against the shipped ``.npz`` (or its card's
    ``arrays_sha256`` where the file is not built); for an older run by its summary's Demo (avg)
    and (best), which its report took from the card of its day, against the card's
    (``dataset_build``)."""
    task, ds = summary["task"], summary["dataset"]
    card_path = data / f"{task}_{ds}.json"
    build = dataset_build(run_dir, summary)
    if build is None or not card_path.exists():
        return None
    card = json.loads(card_path.read_text())
    avg, best = card["demo_avg_first10"], card["demo_best_first10"]
    if build[0] == "sha256":
        from experiments.demos import dataset_sha256

        npz = data / f"{task}_{ds}.npz"
        shipped = dataset_sha256(npz) if npz.exists() else card.get("arrays_sha256")
        same = shipped in (None, build[1])  # no digest to compare: not known to differ
    else:
        same = build[1:] == (round(avg, 6), round(best, 6))
    return None if same else f"{avg:.2f} / {best:.2f}"


def unfinished_on_shipped(
    results: pathlib.Path, task: str, ds: str, data: pathlib.Path = DATA, method: str = "pail"
) -> list[str]:
    """The runs of ``task``/``ds`` under ``results`` that trained on the shipped build of the
    dataset but stopped before their last chunk (a ``progress.json`` of
    ``experiments.locomotion_report`` that says not ``complete``, no ``summary.json``), each as
    "`run` A ± B at N of M steps" (the mean of its last 3 evaluations so far)."""
    found = []
    for path in sorted(results.glob("*/progress.json")):
        run_dir = path.parent
        config = run_dir / "run_config.json"
        if (run_dir / "summary.json").exists() or not config.exists():
            continue
        record = json.loads(config.read_text())
        progress = json.loads(path.read_text()).get(method)
        if (record.get("task"), record.get("dataset")) != (task, ds) or not progress:
            continue
        if progress["complete"] or "demos_sha256" not in record:
            continue  # an older run's build is not known without its summary
        if dataset_drift(run_dir, {"task": task, "dataset": ds}, data) is not None:
            continue
        spaced = lambda n: f"{n:,}".replace(",", " ")
        found.append(
            f"[`{run_dir.name}`](results/{run_dir.name}/) "
            f"{_pm(*progress['final_normalised_return'])} at "
            f"{spaced(progress['env_steps'][-1])} of {spaced(progress['total_env_steps'])} "
            "env steps"
        )
    return found


def locomotion_table(results: pathlib.Path, paper: dict, data: pathlib.Path = DATA) -> str:
    """Table 2's cells run so far: normalised return, mean of the last 3 evaluations, mean ±
    std over seeds, beside the paper's. PAIL from ``results/table2/`` where the table ran it,
    else from the cell's own run (``CANONICAL``); a column per baseline that
    ``results/table2/`` holds a finished run of (ours / the paper's)."""
    cells: dict[tuple[str, str], tuple[dict, str]] = {}
    for path in sorted(results.glob("*/summary.json")):
        s = json.loads(path.read_text())
        key = (s.get("task"), s.get("dataset"))
        if key[0] == "gridworld" or "results" not in s:
            continue
        if path.parent.name != CANONICAL.get(key, f"{key[0]}-{key[1]}"):
            continue
        cells[key] = (s, path.parent.name)
    for path in sorted(results.glob("table2/*-*/pail/summary.json")):
        s = json.loads(path.read_text())
        if "pail" in s.get("results", {}):
            cells[s["task"], s["dataset"]] = (s, str(path.parent.relative_to(results)))
    baselines = [
        m
        for m in ("mce_irl", "pebble", "bc_pebble", "sail_sac", "ailp", "ssrr")
        if any(table2_summary(results, t, d, m) for t, d in cells)
    ]
    head = ["Task, dataset", "Demo (avg / best)", "PAIL (ours)", "paper: Demo (avg / best)",
            "paper: PAIL"]  # fmt: skip
    head += [f"{method_spec(m).label} (ours / paper)" for m in baselines] + ["run"]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    order = lambda key: (TASK_ORDER.index(key[0]), "LMH".index(key[1]))
    drift: dict[str, list[str]] = {}  # what differs from today's preset -> the cells
    rebuilt = []  # the cells whose run trained on an earlier build of the dataset
    for task, ds in sorted(cells, key=order):
        s, run = cells[task, ds]
        if changed := preset_drift(results / run, task, ds):
            drift.setdefault(drift_text(changed, "`"), []).append(f"{task} {ds}")
        r = s["results"]
        if now := dataset_drift(results / run, s, data):
            since = "".join(
                f", unfinished on it: {u}" for u in unfinished_on_shipped(results, task, ds, data)
            )
            rebuilt.append(
                f"{task} {ds} ({r['demo_avg']:.2f} / {r['demo_best']:.2f}, now {now}{since})"
            )
        p = paper["table2"][f"{task}/{ds}"]
        ours = _pm(*r["pail"]["final_normalised_return"])
        device = s["hardware"].split(",")[0].split(":")[-1]
        columns = []
        for m in baselines:
            b = table2_summary(results, task, ds, m)
            mine = _pm(*b["results"][m]["final_normalised_return"]) if b else "-"
            theirs = p.get(m) or paper.get("table10", {}).get(f"{task}/{ds}", {}).get(m)
            columns.append(f"{mine} / {_pm(*theirs) if theirs else '-'}")
        lines.append(
            f"| {task}, {ds} | {r['demo_avg']:.2f} / {r['demo_best']:.2f} | {ours} | "
            f"{p['demo_avg']:.2f} / {p['demo_best']:.2f} | {_pm(*p['pail'])} | "
            + "".join(f"{c} | " for c in columns)
            + f"[`{run}`](results/{run}/) ({device}, {s['date']}) |"
        )
    notes = []
    if drift:
        told = "; ".join(f"{', '.join(where)}: {what}" for what, where in drift.items())
        notes.append(f"Run under an earlier preset, which differs from today's in: {told}.")
    if rebuilt:
        notes.append(
            "Run on an earlier build of the dataset than the one shipped (Demo avg / best; "
            f"[docs/tasks.md](docs/tasks.md)): {'; '.join(rebuilt)}."
        )
    if notes:
        lines += ["", " ".join(notes)]
    return "\n".join(lines)


# docs/tasks.md's order of the datasets' rows
DATASET_ORDER = ("hopper", "halfcheetah", "walker2d", "cheetah_run", "walker_walk",
                 "quadruped_walk", "humanoid", "ant")  # fmt: skip


def dataset_table(data: pathlib.Path = DATA) -> str:
    """docs/tasks.md's table of our datasets from their cards (``<task>_<L|M|H>.json``): the
    trajectories in the bin, the pool where it is short of 30, Demo (avg) and (best) of the first
    10 (the run's D^d), beside the paper's Table 2."""
    paper = json.loads(PAPER.read_text())["table2"]
    lines = [
        "| dataset | in bin | Demo (avg), first 10 | Demo (best), first 10 | "
        "paper Demo (avg) / (best) |",
        "| --- | --- | --- | --- | --- |",
    ]
    for task in DATASET_ORDER:
        for d in "LMH":
            path = data / f"{task}_{d}.json"
            if not path.exists():
                continue
            card = json.loads(path.read_text())
            if not card.get("pool"):
                continue
            pool = f" (pool {card['pool']})" if card["pool"] < 30 else ""
            ref = paper.get(f"{task}/{d}", {})
            theirs = f"{ref['demo_avg']:.2f} / {ref['demo_best']:.2f}" if ref else ""
            lines.append(
                f"| {task} {d} | {card['candidates_in_bin']}{pool} | "
                f"{card['demo_avg_first10']:.2f} | {card['demo_best_first10']:.2f} | {theirs} |"
            )
    return "\n".join(lines)


def tables(results: pathlib.Path = ROOT / "results") -> str:
    paper = json.loads(PAPER.read_text())
    return gridworld_table(results, paper) + "\n\n" + locomotion_table(results, paper)


def _read_rows(path: pathlib.Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _device(hardware: str) -> str:
    """``gpu:NVIDIA H200, 16 cpus, jax 0.11.2`` -> ``NVIDIA H200``; a CPU -> ``2-core CPU``."""
    kind, _, rest = hardware.partition(":")
    if kind == "cpu":
        return f"{rest.split(', ')[1].split()[0]}-core CPU"
    return rest.split(", ")[0]


def _bench_runs(bench: pathlib.Path, task: str, keep) -> dict[tuple, list[dict]]:
    """``task``'s ``experiments.bench`` rows in ``bench/<task>*.jsonl`` that ``keep`` takes,
    grouped by run (hardware, date, command), in file order."""
    runs: dict[tuple, list[dict]] = {}
    for path in sorted(bench.glob(f"{task}*.jsonl")):
        for r in _read_rows(path):
            if r.get("task") == task and "command" in r and keep(r):
                runs.setdefault((r["hardware"], r["date"], r["command"]), []).append(r)
    return runs


def speed_table(bench: pathlib.Path = BENCH, task: str = "hopper") -> str:
    """``task``'s train step by phase, steady env steps/s per seed, from the newest full
    ``experiments.bench`` run (all four variants) on each device in ``bench/<task>*.jsonl``,
    with brax's SAC where that run timed it."""
    # a variant's row of the preset at XLA's default flags (not a lever's, eval points',
    # datasets', a --set's or flags')
    plain = lambda r: (
        not {"lever", "eval_points", "datasets", "set"} & r.keys() and not r.get("xla_flags")
    )
    runs = _bench_runs(bench, task, plain)
    newest: dict[str, tuple] = {}
    for key, rows in runs.items():
        full = set(BENCH_VARIANTS) <= {r["variant"] for r in rows}
        if full and key[1] >= newest.get(key[0], ("", ""))[1]:
            newest[key[0]] = key
    head = " | ".join(BENCH_VARIANTS.values())
    lines = [
        f"| {task} M, device (date) | seeds | {head} | brax's SAC | chunk (iterations) |",
        "| --- | --- | " + "--- | " * len(BENCH_VARIANTS) + "--- | --- |",
    ]
    for hardware, key in sorted(newest.items(), key=lambda kv: kv[0].startswith("cpu")):
        rows = runs[key]
        # brax's SAC: the file's last row on this device and date (a run of its own may have
        # timed it), so a later day's reference never stands beside this day's variants
        brax = [r for k, rs in runs.items() if k[:2] == key[:2] for r in rs
                if r["variant"] == "brax_sac"]  # fmt: skip
        ref = brax[-1] if brax else None
        for seeds in sorted({r["seeds"] for r in rows}):
            at = {r["variant"]: r for r in rows if r["seeds"] == seeds}
            if not set(BENCH_VARIANTS) <= at.keys():
                continue
            cells = " | ".join(f"{at[v]['env_steps_per_s_per_seed']:,.0f}" for v in BENCH_VARIANTS)
            brax_cell = f"{ref['env_steps_per_s_per_seed']:,.0f}" if ref and seeds == 1 else "-"
            lines.append(f"| {_device(hardware)} ({key[1]}) | {seeds} | {cells} | {brax_cell} | "
                         f"{rows[0]['iterations_per_chunk']} |")  # fmt: skip
    return "\n".join(lines)


def _dump_only(flags: str | None) -> bool:
    """Whether ``XLA_FLAGS`` only dump the HLO (``experiments.hlo_census``), which changes what
    a compile writes, not what the program runs."""
    return all(f.startswith("--xla_dump") for f in (flags or "").split())


def brax_table(bench: pathlib.Path = BENCH, task: str = "hopper") -> str:
    """Issue 29's goal 2: our SAC-only variant (and PAIL where the same run timed it) against
    brax's SAC, training alone (``--no-eval``) in one process, steady env steps/s of one seed.
    Per device and our settings (the preset, or what ``--set`` changed), the newest
    ``experiments.bench --brax`` run in ``bench/<task>*.jsonl`` that timed both."""
    alone = lambda r: (
        r.get("evaluation") == "none"
        and r.get("seeds") == 1
        and not {"lever", "eval_points", "datasets"} & r.keys()
        and _dump_only(r.get("xla_flags"))
    )
    runs = {
        key: {r["variant"]: r for r in rows}
        for key, rows in _bench_runs(bench, task, alone).items()
    }
    newest: dict[tuple, tuple] = {}  # (hardware, settings) -> the run's key
    for key, at in runs.items():
        if {"sac", "brax_sac"} <= at.keys():
            settings = ", ".join(at["sac"].get("set", ())) or "preset"
            if key[1] >= newest.get((key[0], settings), ("", ""))[1]:
                newest[(key[0], settings)] = key
    lines = [
        f"| {task} M, training alone, device (date) | ours | our SAC | PAIL | brax's SAC | "
        "our SAC / brax's | PAIL / brax's |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    order = sorted(newest.items(), key=lambda kv: (kv[0][0].startswith("cpu"), kv[1][1]))
    for (hardware, settings), key in order:
        at = runs[key]
        brax = at["brax_sac"]["env_steps_per_s_per_seed"]
        ours = [at[v]["env_steps_per_s_per_seed"] if v in at else None for v in ("sac", "full")]
        cells = " | ".join("-" if x is None else f"{x:,.0f}" for x in ours)
        ratios = " | ".join("-" if x is None else f"{x / brax:.2f}" for x in ours)
        shown = settings if settings == "preset" else f"`{settings}`"
        lines.append(
            f"| {_device(hardware)} ({key[1]}) | {shown} | {cells} | {brax:,.0f} | {ratios} |"
        )
    return "\n".join(lines)


def compile_table(bench: pathlib.Path = BENCH) -> str:
    """``bench/compile.jsonl``'s newest ``experiments.bench_compile`` run per (device, task,
    seeds): the seconds a process takes to trace + lower and to compile (or load) a run's two
    programs, with no persistent cache, an empty one and a warm one."""
    path = bench / "compile.jsonl"
    runs: dict[tuple, dict[str, dict]] = {}
    for r in _read_rows(path) if path.exists() else []:  # in order: the newest run wins
        if r.get("levers"):  # a lever's trace against the preset's, not the preset's own
            continue
        key = (r["hardware"], r["task"], r["method"], r["seeds"])
        started = r.get("started", (r["date"], r.get("command")))
        if runs.get(key, {}).get("started") != started:
            runs[key] = {"started": started}
        runs[key][r["mode"]] = r
    lines = [
        "| compile, device (date) | run | cache | trace + lower (s) | compile (s) | process (s) |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for (hardware, task, method, seeds), modes in runs.items():
        for mode in ("none", "cold", "warm"):
            if (r := modes.get(mode)) is None:
                continue
            traced = sum(r[p]["trace_s"] + r[p]["lower_s"] for p in ("init", "chunk"))
            compiled = sum(r[p]["compile_s"] for p in ("init", "chunk"))
            run = f"{_device(hardware)} ({r['date']}) | {task} {method}, {seeds} seeds"
            lines.append(f"| {run} | {mode} | {traced:.1f} | {compiled:.1f} | {r['total_s']:.1f} |")
    return "\n".join(lines)


def bench_tables(bench: pathlib.Path = BENCH) -> str:
    return "\n\n".join((speed_table(bench), brax_table(bench), compile_table(bench)))


def replace_block(text: str, block: str, begin: str = BEGIN, end: str = END) -> str:
    """``text`` with the part between the markers ``begin`` and ``end`` replaced by ``block``."""
    if begin not in text or end not in text:
        raise ValueError(f"the file has no {begin} ... {end} block")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{begin}\n{block}\n{end}{tail}"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--write", metavar="FILE", help="replace the generated blocks of FILE")
    p.add_argument("--check", metavar="FILE", help="exit 1 if a block of FILE is out of date")
    args = p.parse_args(argv)
    blocks = {
        (BEGIN, END): tables,
        (BENCH_BEGIN, BENCH_END): bench_tables,
        (DATASETS_BEGIN, DATASETS_END): dataset_table,
        (CONTROLLED_BEGIN, CONTROLLED_END): controlled_table,
    }
    target = args.write or args.check
    if target is None:
        print("\n\n".join(make() for make in blocks.values()))
        return 0
    path = pathlib.Path(target)
    old = path.read_text()
    present = [(marks, make) for marks, make in blocks.items() if marks[0] in old]
    if not present:
        print(f"error: {path}: the file has none of the generated blocks", file=sys.stderr)
        return 2
    new = old
    try:
        for (begin, end), make in present:
            new = replace_block(new, make(), begin, end)
    except ValueError as e:
        print(f"error: {path}: {e}", file=sys.stderr)
        return 2
    if args.check:
        if new != old:
            print(f"{path}: a generated block is out of date; run --write {path}")
            return 1
        return 0
    path.write_text(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
