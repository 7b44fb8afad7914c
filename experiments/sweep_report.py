"""``python -m experiments.sweep_report --run results/sweeps/<name>``: a sweep's table.

Groups a finished sweep's lanes (``summary.json``'s ``final`` rows) by everything but the seed
(dataset, method, teacher, the swept field's value) and gives each group's mean ± std over its
seeds of the paper's number, the mean of the last 3 evaluations: the normalised return on
MuJoCo and DMC tasks (``normalisation.json``), arrival and out rates (%) on GridWorld. Writes
``table.md`` and ``report.json`` beside the summary; ``experiments.sweep`` calls it at the end of
a sweep.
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


def report(run_dir: str | pathlib.Path) -> dict:
    """The table of the sweep in ``run_dir``; writes ``table.md`` and ``report.json`` there."""
    from experiments.locomotion_report import normalisation

    run_dir = pathlib.Path(run_dir)
    path = run_dir / "summary.json"
    if not path.exists():
        raise ValueError(f"{path} not found: --run must be a finished experiments.sweep output")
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
    lines = [
        f"{summary['task']}, {', '.join(summary.get('methods', [summary['method']]))}: "
        "mean ± std over seeds of the mean of the last "
        f"3 evaluations ({summary['command']}; {summary['hardware']}; {summary['date']})",
        "",
        "| " + " | ".join([*head, *columns]) + " |",
        "| " + " | ".join("---" for _ in [*head, *columns]) + " |",
    ]
    for row in rows:
        cells = [", ".join(map(str, row[k])) if k == "seeds" else str(row[k]) for k in head]
        cells += [f"{row[c][0]:.2f} ± {row[c][1]:.2f}" for c in columns]
        lines.append("| " + " | ".join(cells) + " |")
    (run_dir / "table.md").write_text("\n".join(lines) + "\n")
    result = {"task": summary["task"], "method": summary["method"], "rows": rows}
    (run_dir / "report.json").write_text(json.dumps(result, indent=2) + "\n")
    return result


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--run", required=True, help="an experiments.sweep output folder")
    args = p.parse_args(argv)
    try:
        report(args.run)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print((pathlib.Path(args.run) / "table.md").read_text(), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
