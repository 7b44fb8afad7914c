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
"""

import argparse
import json
import pathlib
import sys

import numpy as np

from pail_jax.metrics import mean_std

GROUP_KEYS = ("dataset", "method", "teacher")  # with the swept field's name, when there is one


def groups(summary: dict) -> list[tuple[dict, list[dict]]]:
    """``(the group's keys, its lanes' final rows)`` in the lanes' order."""
    keys = [k for k in (*GROUP_KEYS, summary.get("field")) if k]
    out: dict[tuple, tuple[dict, list[dict]]] = {}
    for row in summary["final"]:
        ident = {k: row[k] for k in keys if k in row}
        out.setdefault(tuple(ident.items()), (ident, []))[1].append(row)
    return list(out.values())


def partial_summary(run_dir: str | pathlib.Path) -> dict:
    """A summary of the sweep in ``run_dir`` from its records so far (``run_config.json``,
    ``metrics.jsonl``, ``timing.jsonl``), for a sweep that did not finish: ``final`` holds each
    lane's rows as ``experiments.sweep.final_rows`` writes them, over the chunks every lane
    reached, and ``env_steps`` those chunks' last env steps."""
    from experiments.sweep import final_rows

    run_dir = pathlib.Path(run_dir)
    files = [run_dir / n for n in ("run_config.json", "metrics.jsonl", "timing.jsonl")]
    for f in files:
        if not f.exists():
            raise ValueError(f"{f} not found: --partial needs an experiments.sweep output folder")
    config = json.loads(files[0].read_text())
    rows = [json.loads(line) for line in files[1].read_text().splitlines() if line.strip()]
    timing = [json.loads(line) for line in files[2].read_text().splitlines() if line.strip()]
    if not rows or not timing:
        raise ValueError(f"{run_dir} has no chunk yet: nothing to report")
    by_lane: dict[int, list[dict]] = {}
    for r in rows:
        by_lane.setdefault(r["lane"], []).append(r)
    reached = min(max(r["chunk"] for r in mine) for mine in by_lane.values())
    rows = [r for r in rows if r["chunk"] <= reached]
    head = [k for k in ("dataset", "method", "teacher", config.get("field")) if k]
    lanes = [{"lane": n} | {k: mine[0][k] for k in head if k in mine[0]}
             for n, mine in sorted(by_lane.items())]  # fmt: skip
    final = final_rows(rows, lanes, reached + 1)
    first = {r["invocation"]: r["command"] for r in timing}
    return {
        "task": config["task"], "method": config["method"], "field": config.get("field"),
        "final": final, "command": first[min(first)], "hardware": timing[-1]["hardware"],
        "date": timing[-1]["date"], "env_steps": final[0]["env_steps"],
    }  # fmt: skip


def report(run_dir: str | pathlib.Path, partial: bool = False) -> dict:
    """The table of the sweep in ``run_dir``; writes ``table.md`` and ``report.json`` there
    (``partial``: of the chunks so far, ``partial_summary``; writes nothing)."""
    from experiments.locomotion_report import normalisation

    run_dir = pathlib.Path(run_dir)
    path = run_dir / "summary.json"
    if partial:
        summary = partial_summary(run_dir)
    elif not path.exists():
        raise ValueError(f"{path} not found: --run must be a finished experiments.sweep output")
    else:
        summary = json.loads(path.read_text())
    gridworld = summary["task"] == "gridworld"
    if gridworld:
        columns = {"arrival %": ("eval/arrival_rate_last3", 100.0, 0.0),
                   "out %": ("eval/out_rate_last3", 100.0, 0.0)}  # fmt: skip
    else:
        lo, hi = normalisation(summary["task"])
        columns = {"normalised return": ("eval/return_last3", 1.0 / (hi - lo), lo)}
    rows = []
    for ident, lanes in groups(summary):
        row = {**ident, "seeds": [r["seed"] for r in lanes]}
        for name, (key, scale, offset) in columns.items():
            values = np.array([(r[key] - offset) * scale for r in lanes])
            row[name] = list(mean_std(values))
            row[name + " per seed"] = values.tolist()
        rows.append(row)
    head = [k for k in rows[0] if k not in columns and "per seed" not in k] if rows else []
    cut = f", cut off at {summary['env_steps']} env steps a seed" if partial else ""
    lines = [
        f"{summary['task']}, {', '.join(summary.get('methods', [summary['method']]))}: "
        f"mean ± std over seeds of the mean of the last 3 evaluations{cut} "
        f"({summary['command']}; {summary['hardware']}; {summary['date']})",
        "",
        "| " + " | ".join([*head, *columns]) + " |",
        "| " + " | ".join("---" for _ in [*head, *columns]) + " |",
    ]
    for row in rows:
        cells = [", ".join(map(str, row[k])) if k == "seeds" else str(row[k]) for k in head]
        cells += [f"{row[c][0]:.2f} ± {row[c][1]:.2f}" for c in columns]
        lines.append("| " + " | ".join(cells) + " |")
    result = {"task": summary["task"], "method": summary["method"], "rows": rows,
              "table": "\n".join(lines) + "\n"}  # fmt: skip
    if not partial:
        (run_dir / "table.md").write_text(result["table"])
        (run_dir / "report.json").write_text(json.dumps(result, indent=2) + "\n")
    return result


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--run", required=True, help="an experiments.sweep output folder")
    p.add_argument(
        "--partial", action="store_true",
        help="a sweep that did not finish: the table of its chunks so far; writes nothing",
    )  # fmt: skip
    args = p.parse_args(argv)
    try:
        result = report(args.run, partial=args.partial)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(result["table"], end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
