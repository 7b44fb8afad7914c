"""``python tools/compile_report.py DIR [LOG]``: where a test run's time went.

Reads the per-test rows that ``PAIL_JAX_COMPILE_REPORT=DIR pytest ...`` wrote (tests/conftest.py)
and prints, per test file, jax's seconds of tracing, lowering to MLIR and XLA compiling in the
pytest processes, the number of programs compiled and the persistent-cache hits; with the run's
``--durations=0`` output as LOG, also each file's test seconds (setup + call + teardown), so the
rest (running, subprocess runs, Python) shows. Standard library only.
"""

import collections
import json
import pathlib
import re
import sys

KEYS = ("trace_s", "lower_s", "compile_s", "programs", "hits", "misses")


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    per_file: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    per_test: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    for path in sorted(pathlib.Path(argv[0]).glob("*.jsonl")):
        for line in path.read_text().splitlines():
            row = json.loads(line)
            name = row.pop("test")
            per_file[name.split("::")[0]].update(row)
            per_test[name].update(row)
    wall: collections.Counter = collections.Counter()
    if len(argv) > 1:
        pattern = re.compile(r"^([\d.]+)s (?:call|setup|teardown)\s+(\S+?)::")
        for line in pathlib.Path(argv[1]).read_text().splitlines():
            if m := pattern.match(line):
                wall[m.group(2)] += float(m.group(1))
    files = sorted(set(per_file) | set(wall), key=lambda f: -(wall[f] or per_file[f]["compile_s"]))
    header = ("file", "test_s", "trace", "lower", "compile", "progs", "hits", "misses")
    print("{:38s} {:>7s} {:>6s} {:>6s} {:>7s} {:>6s} {:>5s} {:>6s}".format(*header))
    row = "{:38s} {:7.0f} {:6.0f} {:6.0f} {:7.0f} {:6.0f} {:5.0f} {:6.0f}"
    total: collections.Counter = collections.Counter()
    for f in files:
        c = per_file[f]
        total.update(c)
        total["test_s"] += wall[f]
        print(row.format(f, wall[f], *(c[k] for k in KEYS)))
    print(row.format("all", total["test_s"], *(total[k] for k in KEYS)))
    print("\ndearest tests by compile seconds:")
    for name, c in sorted(per_test.items(), key=lambda kv: -kv[1]["compile_s"])[:25]:
        print(f"  {c['compile_s']:6.0f} s, {c['programs']:4.0f} programs  {name}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
