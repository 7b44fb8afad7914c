"""``python -m experiments.make_demos --task gridworld``: build and ship a demonstration dataset.

Writes ``experiments/data/<task>_<dataset>.npz`` and its card ``<task>_<dataset>.json``.
"""

import argparse
import json
import sys

import numpy as np

from experiments.demos import DATA_DIR

BUILDERS = {"gridworld": "M"}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--task", required=True)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.task not in BUILDERS:
        print(
            f"error: no dataset builder for task {args.task!r}; valid: {', '.join(BUILDERS)}",
            file=sys.stderr,
        )
        return 2
    from experiments.gridworld_demos import make_gridworld_demos

    arrays, card = make_gridworld_demos(seed=args.seed)
    card["command"] = f"python -m experiments.make_demos --task {args.task} --seed {args.seed}"
    DATA_DIR.mkdir(parents=True, exist_ok=True)
    stem = DATA_DIR / f"{args.task}_{BUILDERS[args.task]}"
    np.savez_compressed(stem.with_suffix(".npz"), **arrays)
    stem.with_suffix(".json").write_text(json.dumps(card, indent=2) + "\n")
    print(json.dumps({k: v for k, v in card.items() if k != "env_config"}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
