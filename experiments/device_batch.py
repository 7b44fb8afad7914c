"""``python -m experiments.device_batch --save DIR ... --cmd "..." --cmd "..."``: one device call.

Runs every ``--cmd`` as its own process at the same time (on one GPU that was slow: three expert
jobs ran at 720-1 614 env steps/s each, README; one job per call is the rule), writes each
job's output to ``$OUT/job<i>.log``, and every ``--every`` seconds packs the ``--save`` paths into
``$OUT/save.tar`` (written to a temporary name, then renamed), so a call that is cut off or
times out still brings back what the jobs had written. ``$OUT`` returns flat files only, hence
the tar. Exits with the largest job exit status.
"""

import argparse
import os
import pathlib
import subprocess
import sys
import tarfile
import time


def pack(paths: list[str], dest: pathlib.Path, exclude: tuple[str, ...] = ()) -> None:
    """Tar the existing ``paths`` into ``dest`` atomically (a partial tar never replaces one).

    A member whose path has a component named in ``exclude`` is left out (e.g. ``checkpoints``).
    """
    skip = lambda info: None if set(pathlib.Path(info.name).parts) & set(exclude) else info
    tmp = dest.with_suffix(".tmp")
    with tarfile.open(tmp, "w") as tar:
        for p in paths:
            if pathlib.Path(p).exists():
                tar.add(p, filter=skip)
    tmp.replace(dest)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--cmd", action="append", required=True, help="a shell command (repeatable)")
    p.add_argument("--save", action="append", default=[], help="a path to bring back")
    p.add_argument("--exclude", action="append", default=[], help="a path component to skip")
    p.add_argument("--every", type=float, default=45.0, help="seconds between packs")
    p.add_argument("--out", default=os.environ.get("OUT", "out"))
    args = p.parse_args(argv)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    jobs = []
    for i, cmd in enumerate(args.cmd):
        with (out / f"job{i}.log").open("w") as log:  # the child keeps its own descriptor
            jobs.append(subprocess.Popen(cmd, shell=True, stdout=log, stderr=subprocess.STDOUT))
        print(f"job{i} started: {cmd}", flush=True)
    last = time.time()
    while any(j.poll() is None for j in jobs):
        time.sleep(1.0)
        if args.save and time.time() - last > args.every:
            pack(args.save, out / "save.tar", tuple(args.exclude))
            last = time.time()
    if args.save:
        pack(args.save, out / "save.tar", tuple(args.exclude))
    codes = [j.returncode for j in jobs]
    print(f"exit codes {codes}, wall {time.time() - t0:.1f} s", flush=True)
    return max(codes)


if __name__ == "__main__":
    sys.exit(main())
