"""``python tools/label_counts.py results/sweeps/<run>``: each lane's preference labels.

Reads the newest checkpoint of a run or sweep (``<run>/checkpoints/<step>/default``, restored
without a target: no trainer is built) and counts, per lane, the answers stored in the
preference buffer by value (0, 0.5, 1), among its valid pairs. The lanes are named from
``summary.json``'s ``final`` rows (teacher, dataset and seed where present). A debugging aid
for a run's teacher (how often B-Pref's ``equal`` answered 0.5, whether ``skip`` skipped).
"""

import json
import pathlib
import sys

import numpy as np
import orbax.checkpoint as ocp


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print(__doc__.split("\n")[0], file=sys.stderr)
        return 2
    run = pathlib.Path(argv[0])
    steps = sorted((p for p in (run / "checkpoints").glob("*") if p.name.isdigit()),
                   key=lambda p: int(p.name))  # fmt: skip
    if not steps:
        print(f"error: no checkpoint under {run / 'checkpoints'}", file=sys.stderr)
        return 2
    tree = ocp.StandardCheckpointer().restore((steps[-1] / "default").resolve())
    buffer = tree["pref"]["buffer"]
    labels, valid = np.asarray(buffer["pairs"]["label"]), np.asarray(buffer["valid"]).astype(bool)
    final = json.loads((run / "summary.json").read_text())["final"]
    print(f"{run}, checkpoint {steps[-1].name}: answers by value among the valid pairs")
    for i, row in enumerate(final):
        name = " ".join(f"{k}={row[k]}" for k in ("teacher", "dataset", "seed") if k in row)
        values, counts = np.unique(labels[i][valid[i]], return_counts=True)
        shown = ", ".join(f"{v:g}: {c}" for v, c in zip(values, counts, strict=True))
        print(f"{name}: {int(valid[i].sum())} valid pairs; {shown}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
