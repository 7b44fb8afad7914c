"""``python -m experiments.bench_cli``: how long ``--help`` takes, per command.

Times ``pail-jax <command> --help`` (parsed before any jax import) and, as the reference in the
same session, ``python -m <module> --help`` (the module's jax, brax and MuJoCo imports first),
each a fresh process, ``--repeats`` times; appends the median and the slowest to
``bench/cli_help.jsonl`` with the machine and date.
"""

import argparse
import datetime
import json
import os
import pathlib
import platform
import statistics
import subprocess
import sys
import time

from pail_jax.cli import COMMANDS


def _seconds(argv: list[str]) -> float:
    t = time.perf_counter()
    subprocess.run(argv, check=True, capture_output=True)
    return time.perf_counter() - t


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--out", default="bench/cli_help.jsonl")
    args = p.parse_args(argv)
    entry = [sys.executable, "-c", "import sys; from pail_jax.cli import main; sys.exit(main())"]
    machine = f"{platform.machine()}, {os.cpu_count()} cpus, Python {platform.python_version()}"
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("a") as f:
        for name, (_, module) in COMMANDS.items():
            for how, cmd in (
                ("pail-jax", [*entry, name, "--help"]),
                ("python -m", [sys.executable, "-m", module, "--help"]),
            ):
                times = [_seconds(cmd) for _ in range(args.repeats)]
                row = {
                    "command": f"pail-jax {name} --help"
                    if how == "pail-jax"
                    else f"python -m {module} --help",
                    "median_s": round(statistics.median(times), 3),
                    "max_s": round(max(times), 3),
                    "repeats": args.repeats,
                    "machine": machine,
                    "load_avg_1min": round(os.getloadavg()[0], 2),  # other work on the machine
                    "date": datetime.date.today().isoformat(),
                }
                f.write(json.dumps(row) + "\n")
                print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
