"""``python -m experiments.sweep_report --run results/sweeps/<name>``: a sweep's table.

Groups a finished sweep's lanes (``summary.json``'s ``final`` rows) by everything but the seed
(dataset, method, teacher, the swept field's value) and gives each group's mean ± std over its
seeds of the paper's number, the mean of the last 3 evaluations: the normalised return on
MuJoCo and DMC tasks (``normalisation.json``), arrival and out rates (%) on GridWorld. Writes
``table.md`` and ``report.json`` beside the summary; ``experiments.sweep`` calls it at the end of
a sweep.

``--partial``: a sweep that was cut off and cannot be resumed (its checkpoints were on a machine
that is gone) gets the same table from its ``metrics.jsonl``: each lane's mean of its last 3
evaluations so far, the env steps they reach in the title. It prints and writes nothing, as
``experiments.locomotion_report --up-to`` does.

Several ``--run``s (``--run A --run B ...``): one table of all their groups, with a ``run``
column, for results that ran apart, such as Appendix E.1's teachers one call each; a ``--run``
may also be an ``experiments.run`` folder (its methods' seeds, each method's teacher named from
its hyperparameters, ``teacher_name``). Each run's command, device and date follow the table,
and the configuration fields in which a run differs from the first (its teacher aside). It
prints and writes nothing. ``--pool``: the runs are more seeds of one configuration, and each
group's seeds from every run make one row.

``--weights`` adds how far the demonstrations' weights (Eq. 6) spread at the table's last
chunk: exp of ``pref/weight_entropy``, the number of equally weighted trajectories with that
entropy (issue 28 asks walker2d M's for 5 or more; MCE-IRL's uniform weights give the number of
demonstrations, a method without them NaN); printed only.

``--per-seed`` adds each number's value for every seed, in the order of the ``seeds`` column;
``--out FILE`` also writes the printed table to ``FILE``, the one file these printed tables
write (a merged table's home, such as Appendix E.1's over the sweeps that ran its teachers).
"""

import argparse
import dataclasses
import json
import pathlib
import sys

import numpy as np

from pail_jax.metrics import mean_std, read_jsonl

GROUP_KEYS = ("dataset", "method", "teacher")  # with the swept field's name, when there is one


def groups(summary: dict) -> list[tuple[dict, list[dict]]]:
    """``(the group's keys, its lanes' final rows)`` in the lanes' order."""
    keys = [k for k in (*GROUP_KEYS, summary.get("field")) if k]
    out: dict[tuple, tuple[dict, list[dict]]] = {}
    for row in summary["final"]:
        ident = {k: row[k] for k in keys if k in row}
        out.setdefault(tuple(ident.items()), (ident, []))[1].append(row)
    return list(out.values())


def _so_far(rows: list[dict], lanes: list[dict]) -> list[dict]:
    """``experiments.sweep.final_rows`` over the chunks every lane of ``lanes`` reached in
    ``rows`` (each row with its ``lane``)."""
    from experiments.sweep import final_rows

    reached = min(max(r["chunk"] for r in rows if r["lane"] == ln["lane"]) for ln in lanes)
    return final_rows([r for r in rows if r["chunk"] <= reached], lanes, reached + 1)


def _stamp(timing: list[dict], final: list[dict]) -> dict:
    """A summary's record from its ``timing.jsonl`` rows: the first invocation's command, the
    last one's device and date, and the env steps ``final`` reaches."""
    first = min(timing, key=lambda r: r["invocation"])
    return {"command": first["command"], "hardware": timing[-1]["hardware"],
            "date": timing[-1]["date"], "env_steps": final[0]["env_steps"]}  # fmt: skip


def partial_summary(run_dir: str | pathlib.Path) -> dict:
    """A summary of the sweep in ``run_dir`` from its records so far (``run_config.json``,
    ``metrics.jsonl``, ``timing.jsonl``), for a sweep that did not finish: ``final`` holds each
    lane's rows as ``experiments.sweep.final_rows`` writes them, over the chunks every lane
    reached, and ``env_steps`` those chunks' last env steps."""
    run_dir = pathlib.Path(run_dir)
    files = [run_dir / n for n in ("run_config.json", "metrics.jsonl", "timing.jsonl")]
    for f in files:
        if not f.exists():
            raise ValueError(f"{f} not found: --partial needs an experiments.sweep output folder")
    config = json.loads(files[0].read_text())
    rows, timing = read_jsonl(files[1]), read_jsonl(files[2])
    if not rows or not timing:
        raise ValueError(f"{run_dir} has no chunk yet: nothing to report")
    head = [k for k in (*GROUP_KEYS, config.get("field")) if k]
    first_rows = {r["lane"]: r for r in reversed(rows)}  # each lane's first row
    lanes = [{"lane": n} | {k: r[k] for k in head if k in r}
             for n, r in sorted(first_rows.items())]  # fmt: skip
    final = _so_far(rows, lanes)
    return {"task": config["task"], "dataset": config.get("dataset"), "method": config["method"],
            "field": config.get("field"), "final": final, **_stamp(timing, final)}  # fmt: skip


def teacher_name(params: dict) -> str:
    """B-Pref's name for a run's teacher (its ``teacher.TeacherParams`` fields, as
    ``run_config.json`` stores them): the ``teacher.bpref_teacher`` whose fields differ from
    the oracle's where these do and have its values there (its thresholds at any value, as they
    scale with the run's margin); otherwise ``custom``."""
    from pail_jax.tasks import TEACHERS
    from pail_jax.teacher import TeacherParams, bpref_teacher

    names = [f.name for f in dataclasses.fields(TeacherParams)]
    oracle = {k: float(getattr(TeacherParams(), k)) for k in names}
    given = {k: float(params.get(k, v)) for k, v in oracle.items()}
    differ = {k for k in oracle if given[k] != oracle[k]}
    for name in TEACHERS:
        ref = {k: float(getattr(bpref_teacher(name, 1.0), k)) for k in oracle}
        if {k for k in oracle if ref[k] != oracle[k]} == differ and all(
            k.endswith("_threshold") or np.isclose(given[k], ref[k]) for k in differ
        ):
            return name
    return "custom"


def run_summary(run_dir: str | pathlib.Path, partial: bool = False) -> dict:
    """An ``experiments.run`` folder's lanes as a sweep summary (``final`` rows as
    ``experiments.sweep.final_rows`` writes them, a lane per method and seed, with the method
    and, for a method that asks queries, its teacher) over the chunks every lane reached; a run
    without its ``summary.json`` needs ``partial``."""
    from pail_jax.algorithms.methods import method_spec

    run_dir = pathlib.Path(run_dir)
    if not (run_dir / "summary.json").exists() and not partial:
        raise ValueError(f"{run_dir} has no summary.json: the run did not finish (--partial)")
    config = json.loads((run_dir / "run_config.json").read_text())
    rows = [r for r in read_jsonl(run_dir / "metrics.jsonl") if "eval/return" in r
            or "eval/arrival_rate" in r]  # fmt: skip
    timing = read_jsonl(run_dir / "timing.jsonl")
    if not timing and (run_dir / "summary.json").exists():  # a run from before timing.jsonl
        timing = [json.loads((run_dir / "summary.json").read_text()) | {"invocation": 1}]
    if not rows or not timing:
        raise ValueError(f"{run_dir} has no chunk yet: nothing to report")
    lanes, keyed = [], []
    for n, (method, seed) in enumerate(dict.fromkeys((r["method"], r["seed"]) for r in rows)):
        lane = {"lane": n, "method": method}
        if method_spec(method).preferences:
            lane["teacher"] = teacher_name(config["methods"][method]["hparams"]["teacher"])
        lanes.append(lane)
        keyed += [r | lane for r in rows if (r["method"], r["seed"]) == (method, seed)]
    final = _so_far(keyed, lanes)
    return {
        "task": config["task"], "dataset": config.get("dataset"), "method": lanes[0]["method"],
        "field": None, "final": final,
        "methods": list(dict.fromkeys(ln["method"] for ln in lanes)), **_stamp(timing, final),
    }  # fmt: skip


def is_run_record(config: dict) -> bool:
    """Whether a ``run_config.json`` is an ``experiments.run`` output's (``methods`` maps each
    method to its record), not a sweep's (whose ``methods``, where it has lanes of several,
    is their list)."""
    return isinstance(config.get("methods"), dict)


def is_run_folder(run_dir: str | pathlib.Path) -> bool:
    """Whether ``run_dir`` is an ``experiments.run`` output (``is_run_record``), not a
    sweep's."""
    config = pathlib.Path(run_dir) / "run_config.json"
    return config.exists() and is_run_record(json.loads(config.read_text()))


def _load(run_dir: pathlib.Path, partial: bool) -> dict:
    """The summary of one ``--run``: a finished sweep's, a cut-off sweep's (``partial``) or an
    ``experiments.run`` folder's (``run_summary``)."""
    if is_run_folder(run_dir):
        return run_summary(run_dir, partial)
    if partial:
        return partial_summary(run_dir)
    path = run_dir / "summary.json"
    if not path.exists():
        raise ValueError(f"{path} not found: --run must be a finished experiments.sweep output")
    return json.loads(path.read_text())


def _columns(task: str) -> dict[str, tuple[str, float, float]]:
    """The table's numbers: ``{name: (final row key, scale, offset)}``."""
    from experiments.locomotion_report import normalisation

    if task == "gridworld":
        return {"arrival %": ("eval/arrival_rate_last3", 100.0, 0.0),
                "out %": ("eval/out_rate_last3", 100.0, 0.0)}  # fmt: skip
    lo, hi = normalisation(task)
    return {"normalised return": ("eval/return_last3", 1.0 / (hi - lo), lo)}


WEIGHTS = "exp(weight entropy)"  # --weights' column
WEIGHTS_KEY = "pref/exp_weight_entropy"


def with_weights(run_dir: pathlib.Path, summary: dict) -> dict:
    """``summary`` with each final row's ``WEIGHTS_KEY``: exp of its lane's
    ``pref/weight_entropy`` (``metrics.jsonl``) at the row's env steps, NaN for a lane without
    demonstration weights. A sweep's rows are matched by lane, an ``experiments.run`` folder's
    by method and seed."""
    path = run_dir / "metrics.jsonl"
    rows = [r for r in read_jsonl(path) if "pref/weight_entropy" in r] if path.exists() else []
    if not rows:
        return summary | {"final": [row | {WEIGHTS_KEY: np.nan} for row in summary["final"]]}
    by_lane = "lane" in rows[0]

    def lane(r: dict) -> tuple:
        return (r["lane"],) if by_lane else (r["method"], r["seed"])

    entropy = {(*lane(r), r["env_steps"]): r["pref/weight_entropy"] for r in rows}
    final = [
        row | {WEIGHTS_KEY: float(np.exp(entropy.get((*lane(row), row["env_steps"]), np.nan)))}
        for row in summary["final"]
    ]
    return summary | {"final": final}


def _weighted(pairs: list[tuple[pathlib.Path, dict]]) -> list[dict]:
    """``with_weights`` of each ``(run folder, summary)``; ``ValueError`` where no lane of any
    has demonstration weights."""
    out = [with_weights(d, s) for d, s in pairs]
    if all(np.isnan(r[WEIGHTS_KEY]) for s in out for r in s["final"]):
        names = ", ".join(str(d) for d, _ in pairs)
        raise ValueError(f"--weights: no pref/weight_entropy at the table's chunk in {names}")
    return out


def _rows(summary: dict, columns: dict) -> list[dict]:
    rows = []
    for ident, lanes in groups(summary):
        row = {**ident, "seeds": [r["seed"] for r in lanes]}
        for name, (key, scale, offset) in columns.items():
            values = np.array([(r[key] - offset) * scale for r in lanes])
            row[name] = list(mean_std(values))
            row[name + " per seed"] = values.tolist()
        rows.append(row)
    return rows


def _markdown(rows: list[dict], columns: dict, per_seed: bool = False) -> list[str]:
    keys = list(dict.fromkeys(k for r in rows for k in r if k not in columns
                              and "per seed" not in k))  # fmt: skip
    first = [k for k in ("run", *GROUP_KEYS) if k in keys]  # then the swept field, the seeds
    head = first + [k for k in keys if k not in first and k != "seeds"] + ["seeds"]
    seed_columns = [f"{c} per seed" for c in columns] if per_seed else []
    lines = [
        "| " + " | ".join([*head, *columns, *seed_columns]) + " |",
        "| " + " | ".join("---" for _ in [*head, *columns, *seed_columns]) + " |",
    ]
    for row in rows:
        cells = [", ".join(map(str, row[k])) if k == "seeds" else str(row.get(k, ""))
                 for k in head]  # fmt: skip
        cells += [f"{row[c][0]:.2f} ± {row[c][1]:.2f}" for c in columns]
        cells += [", ".join(f"{v:.2f}" for v in row[c]) for c in seed_columns]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _flat_config(run_dir: pathlib.Path, method: str) -> dict:
    """A run's or a sweep's configuration of ``method`` as one flat dict, teacher aside."""
    from experiments.readme_tables import _flat

    record = json.loads((run_dir / "run_config.json").read_text())
    record = record["methods"][method] if is_run_record(record) else record
    return {k: v for k, v in _flat(record).items() if not k.startswith("teacher.")}


def _head(run_dir: pathlib.Path, summary: dict) -> dict:
    """What a merged row says of its run where its lanes do not: the dataset, the method and,
    for a sweep of a method that asks queries without ``--teachers`` (or a ``teacher.*``
    field), its one teacher."""
    from pail_jax.algorithms.methods import method_spec

    head = {k: summary[k] for k in ("dataset", "method") if summary.get(k) is not None}
    field = summary.get("field") or ""  # a teacher.* field: each lane's teacher is its own
    one_teacher = method_spec(summary["method"]).preferences and not field.startswith("teacher.")
    if not is_run_folder(run_dir) and one_teacher:
        record = json.loads((run_dir / "run_config.json").read_text())
        if "teacher" in record.get("hparams", {}):
            head["teacher"] = teacher_name(record["hparams"]["teacher"])
    return head


def merged(
    run_dirs: list[str | pathlib.Path],
    partial: bool = False,
    pool: bool = False,
    per_seed: bool = False,
    weights: bool = False,
) -> str:
    """One table of several runs' groups (``--run`` given more than once), each row with its
    run's folder name; below it each run's command, device and date, and the fields in which
    its configuration differs from the first run's (teacher aside). ``pool`` (``--pool``): the
    runs' seeds of one group pooled into one row, for more seeds of one configuration run
    apart; refused where the configurations or swept fields differ or a seed repeats.
    ``weights``: the ``WEIGHTS`` column too (``with_weights``)."""
    from experiments.readme_tables import _compare

    dirs = [pathlib.Path(d) for d in run_dirs]
    summaries = [_load(d, partial) for d in dirs]
    tasks = {s["task"] for s in summaries}
    if len(tasks) > 1:
        raise ValueError(f"the runs are of several tasks ({', '.join(sorted(tasks))})")
    columns = _columns(summaries[0]["task"])
    if weights:
        summaries = _weighted(list(zip(dirs, summaries, strict=True)))
        columns[WEIGHTS] = (WEIGHTS_KEY, 1.0, 0.0)
    base = _flat_config(dirs[0], summaries[0]["method"])
    differs = [sorted(_compare(base, _flat_config(d, s["method"]))[2])
               for d, s in zip(dirs, summaries, strict=True)]  # fmt: skip
    if pool:
        if bad := [(d, f) for d, f in zip(dirs, differs, strict=True) if f]:
            d, f = bad[0]
            raise ValueError(f"--pool: {d.name} differs from {dirs[0].name} in {', '.join(f)}")
        fields = {s.get("field") for s in summaries}
        if len(fields) > 1:
            raise ValueError("--pool: the runs sweep different fields")
        final = [_head(d, s) | r for d, s in zip(dirs, summaries, strict=True)
                 for r in s["final"]]  # fmt: skip
        rows = _rows({"field": fields.pop(), "final": final}, columns)
        for row in rows:
            if len(set(row["seeds"])) < len(row["seeds"]):
                raise ValueError(f"--pool: a seed repeats in {row['seeds']}")
    else:
        rows = [{"run": d.name} | _head(d, s) | r for d, s in zip(dirs, summaries, strict=True)
                for r in _rows(s, columns)]  # fmt: skip
    cut = ", the runs' seeds pooled" if pool else ""
    if partial:
        cut += f", up to {min(s['env_steps'] for s in summaries)}-" \
               f"{max(s['env_steps'] for s in summaries)} env steps a seed"  # fmt: skip
    lines = [f"{summaries[0]['task']}: mean ± std over seeds of the mean of the last 3 "
             f"evaluations{cut}", "", *_markdown(rows, columns, per_seed), ""]  # fmt: skip
    for d, s, differ in zip(dirs, summaries, differs, strict=True):
        also = f"; differs from {dirs[0].name} in {', '.join(differ)}" if differ else ""
        lines.append(f"- {d.name}: {s['command']}; {s['hardware']}; {s['date']}{also}")
    return "\n".join(lines) + "\n"


def report(
    run_dir: str | pathlib.Path,
    partial: bool = False,
    per_seed: bool = False,
    weights: bool = False,
) -> dict:
    """The table of the sweep in ``run_dir``; writes ``table.md`` and ``report.json`` there
    (``partial``: of the chunks so far, ``partial_summary``; writes nothing). ``per_seed``: the
    printed table also has every seed's number, ``weights`` the ``WEIGHTS`` column
    (``with_weights``); ``table.md`` keeps its columns."""
    run_dir = pathlib.Path(run_dir)
    if is_run_folder(run_dir):
        raise ValueError(f"{run_dir} is an experiments.run folder: its table is its own")
    summary = partial_summary(run_dir) if partial else _load(run_dir, False)
    columns = _columns(summary["task"])
    rows = _rows(summary, columns)
    cut = f", cut off at {summary['env_steps']} env steps a seed" if partial else ""
    title = (
        f"{summary['task']}, {', '.join(summary.get('methods', [summary['method']]))}: "
        f"mean ± std over seeds of the mean of the last 3 evaluations{cut} "
        f"({summary['command']}; {summary['hardware']}; {summary['date']})"
    )

    def table(rows: list[dict], columns: dict, with_seeds: bool) -> str:
        return "\n".join([title, "", *_markdown(rows, columns, with_seeds)]) + "\n"

    result = {"task": summary["task"], "method": summary["method"], "rows": rows}
    if not partial:
        (run_dir / "table.md").write_text(table(rows, columns, False))
        (run_dir / "report.json").write_text(json.dumps(result, indent=2) + "\n")
    if weights:
        columns = columns | {WEIGHTS: (WEIGHTS_KEY, 1.0, 0.0)}
        rows = _rows(_weighted([(run_dir, summary)])[0], columns)
    return result | {"table": table(rows, columns, per_seed)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument(
        "--run", required=True, action="append",
        help="an experiments.sweep output folder; again for one table of several (an "
        "experiments.run folder too), printed only (or to --out)",
    )  # fmt: skip
    p.add_argument(
        "--partial", action="store_true",
        help="a sweep that did not finish: its chunks so far; writes nothing but --out",
    )  # fmt: skip
    p.add_argument(
        "--pool", action="store_true",
        help="with several --run of one configuration: each group's seeds pooled into one row",
    )  # fmt: skip
    p.add_argument("--per-seed", action="store_true", help="every seed's number too")
    p.add_argument(
        "--weights", action="store_true",
        help="exp of PAIL's weight entropy at the last chunk too (how many demonstrations the "
        "weights spread over)",
    )  # fmt: skip
    p.add_argument(
        "--out", type=pathlib.Path, default=None,
        help="also write the printed table to this file (its folder must exist)",
    )  # fmt: skip
    args = p.parse_args(argv)
    try:
        if args.pool and len(args.run) < 2:
            raise ValueError("--pool needs two --run or more")
        if args.out is not None and not args.out.parent.is_dir():
            raise ValueError(f"--out {args.out}: no folder {args.out.parent}")
        if len(args.run) > 1 or is_run_folder(args.run[0]):
            table = merged(args.run, args.partial, args.pool, args.per_seed, args.weights)
        else:
            run = args.run[0]
            table = report(run, args.partial, args.per_seed, args.weights)["table"]
        print(table, end="")
        if args.out is not None:
            args.out.write_text(table)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
