"""``python tools/device_batch.py --save DIR ... --cmd "..." --cmd "..."``: one device call.

A helper for running on a lent remote GPU machine (docs/gpu.md), kept outside the installed
packages: it is not part of the library. Standard library only.

Runs every ``--cmd`` as its own process at the same time (on one GPU that was slow: three expert
jobs ran at 720-1 614 env steps/s each, README; one job per call is the rule), writes each
job's output to ``$OUT/job<i>.log``, and packs the ``--save`` paths into ``$OUT/save.tar``
(written to a temporary name, then renamed) whenever a file under them changes (checked every
second, at most one pack per ``--every`` seconds), once more when the jobs end, and on SIGTERM
or SIGINT (then the jobs get the signal too), so a call that is cut off or times out still
brings back what the jobs had written. A cheetah_run run once lost its last chunk's metrics:
they were written 14 s before the limit, after the last of the packs that then came every 30 s.
``$OUT`` returns flat files only, hence the tar. A file over the device tool's 16 MiB comes
back not at all, so the tar is kept under ``--max-mib`` (default 16): when the saved files do
not fit, the smallest go in first (metrics, summaries, logs), what does not fit goes into
``save.1.tar`` and ``save.2.tar`` (``--parts``, default 3: the tool returns 8 files and 64 MiB
in all, the logs included), and the rest are named on stdout as left out. (A quadruped expert
with 1024-unit networks lost its whole record on 2026-12-16: its policy snapshots made a tar
over the limit; cheetah_run M's actor snapshots of 2026-12-24 did not fit one tar.) Extract
every part: ``for t in save*.tar; do tar xf $t; done``. Exits with the largest job exit
status, or 128 + the signal number.

Only what the call wrote comes back: a file under ``--save`` whose size and modification time
are those it had when the call started (it came with the carry, and no job touched it) stays
out of the tars (``--all-files``: everything, as before 2026-12-24). Two calls of one session
had both saved ``bench/``; the second's carry was made before the first's tar was extracted, so
its tar held the carry's older copies of the first call's files and, extracted after it, put
them back. The tars are smaller too.
"""

import argparse
import os
import pathlib
import signal
import subprocess
import sys
import tarfile
import time
from collections.abc import Iterator


def walk(paths: list[str], exclude: tuple[str, ...] = ()) -> Iterator[str]:
    """Yield every folder and file under ``paths`` (sorted, parents first), leaving out folders
    and files named in ``exclude`` (and what is under such a folder); a path that is gone is
    skipped."""
    for p in paths:
        if not os.path.isdir(p):
            if os.path.exists(p):
                yield p
            continue
        for root, dirs, files in os.walk(p):
            dirs[:] = sorted(d for d in dirs if d not in exclude)
            yield root
            for name in sorted(f for f in files if f not in exclude):
                yield os.path.join(root, name)


TAR_BLOCK = 512
MIB = 1 << 20
OUT_FILES, OUT_MIB = 8, 64  # what the device tool returns from $OUT: files, MiB in all


def tar_bytes(size: int) -> int:
    """An upper bound on what one member of ``size`` bytes adds to a tar: its header, room for a
    pax header (long names, sub-second times) and its data padded to whole blocks."""
    return (3 + -(-size // TAR_BLOCK)) * TAR_BLOCK


def fitting(entries: list[tuple[str, int]], budget: int, parts: int = 1) -> list[set[str]]:
    """The files of ``entries`` (``(path, size)``, ``size`` -1 for a folder) that go into each
    of up to ``parts`` tars of at most ``budget`` bytes: every folder in the first, then files
    from the smallest up, each into the first tar it fits (a file larger than one tar fits
    none). Returns one set per tar, the empty ones dropped from the end (the first is kept)."""
    # the end-of-archive blocks and the padding to tarfile's last whole record
    fixed = 2 * TAR_BLOCK + tarfile.RECORDSIZE
    used = [fixed + sum(tar_bytes(0) for _, size in entries if size < 0)]
    used += [fixed] * (parts - 1)
    taken: list[set[str]] = [set() for _ in range(parts)]
    for path, size in sorted((e for e in entries if e[1] >= 0), key=lambda e: (e[1], e[0])):
        cost = tar_bytes(size)
        fit = next((i for i in range(parts) if used[i] + cost <= budget), None)
        if fit is None:
            continue
        used[fit] += cost
        taken[fit].add(path)
    while len(taken) > 1 and not taken[-1]:
        taken.pop()
    return taken


def part_name(dest: pathlib.Path, i: int) -> pathlib.Path:
    """The ``i``-th tar of ``dest``: ``save.tar``, then ``save.1.tar``, ``save.2.tar``, ..."""
    return dest if i == 0 else dest.with_name(f"{dest.stem}.{i}{dest.suffix}")


def pack(
    paths: list[str],
    dest: pathlib.Path,
    exclude: tuple[str, ...] = (),
    max_bytes: int | None = None,
    parts: int = 1,
    unchanged: dict[str, tuple[int, int]] | None = None,
) -> list[str]:
    """Tar the existing ``paths`` into ``dest`` atomically (a partial tar never replaces one);
    return the files left out because the tar would be over ``max_bytes`` (smallest files are
    kept first; ``None``: no limit). With ``parts`` > 1, what does not fit ``dest`` goes into
    ``save.1.tar`` ... (``part_name``), each under ``max_bytes`` too, and a part an earlier
    pack wrote that this one does not need is removed.

    ``unchanged``: ``path -> (size, mtime_ns)`` as ``signature`` listed them at the call's
    start; a file still at those values is not packed (nor named as left out).

    Folders and files named in ``exclude`` are left out (e.g. ``checkpoints``). A file or
    folder that a job removes while the tar is written (orbax renames its
    ``*.orbax-checkpoint-tmp`` folders when a save commits) is skipped: once, that race
    stopped ``pack`` with ``FileNotFoundError`` and took the call's packing down with it.
    """
    entries = []
    for path in walk(paths, exclude):
        try:
            st = os.stat(path)
        except FileNotFoundError:
            continue
        if os.path.isdir(path):
            entries.append((path, -1))
        elif unchanged is None or unchanged.get(path) != (st.st_size, st.st_mtime_ns):
            entries.append((path, st.st_size))
    files = {p for p, size in entries if size >= 0}
    taken = [files] if max_bytes is None else fitting(entries, max_bytes, parts)
    for i, mine in enumerate(taken):
        tmp = dest.with_suffix(".tmp")
        with tarfile.open(tmp, "w") as tar:
            for path, size in entries:
                if (size < 0 and i > 0) or (size >= 0 and path not in mine):
                    continue
                try:
                    tar.add(path, recursive=False)
                except FileNotFoundError:
                    continue
        tmp.replace(part_name(dest, i))
    for i in range(len(taken), parts):
        part_name(dest, i).unlink(missing_ok=True)
    return sorted(files - set().union(*taken))


def signature(paths: list[str], exclude: tuple[str, ...] = ()) -> tuple:
    """``(path, size, mtime_ns)`` of every file under ``paths``, folders named in ``exclude``
    not entered: it changes when a file that ``pack`` would take is written."""
    rows = []
    for path in walk(paths, exclude):
        try:
            st = os.stat(path)
        except FileNotFoundError:  # removed between the listing and the stat
            continue
        if not os.path.isdir(path):
            rows.append((path, st.st_size, st.st_mtime_ns))
    return tuple(rows)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--cmd", action="append", required=True, help="a shell command (repeatable)")
    p.add_argument("--save", action="append", default=[], help="a path to bring back")
    p.add_argument("--exclude", action="append", default=[], help="a path component to skip")
    p.add_argument("--every", type=float, default=5.0, help="least seconds between packs")
    p.add_argument("--out", default=os.environ.get("OUT", "out"))
    p.add_argument(
        "--max-mib",
        type=float,
        default=16.0,
        help="largest save.tar (the device tool returns no file over 16 MiB)",
    )
    p.add_argument(
        "--parts",
        type=int,
        default=3,
        help="tars at most (save.tar, save.1.tar, ...): the tool returns 8 files and 64 MiB in "
        "all, the job logs included",
    )
    p.add_argument(
        "--all-files",
        action="store_true",
        help="pack every file under --save, also those the call did not change",
    )
    p.add_argument(
        "--grace",
        type=float,
        default=20.0,
        help="seconds the jobs get to stop after a signal before they are killed",
    )
    args = p.parse_args(argv)
    if args.parts < 1 or args.parts + len(args.cmd) > OUT_FILES:
        p.error(f"--parts {args.parts}: 1 or more, and with a log per --cmd at most {OUT_FILES}")
    if args.parts * args.max_mib > OUT_MIB:
        p.error(f"--parts {args.parts} of --max-mib {args.max_mib:g}: over {OUT_MIB} MiB in all")
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    exclude = tuple(args.exclude)
    start = signature(args.save, exclude)  # before any job writes
    unchanged = None if args.all_files else {path: (size, t) for path, size, t in start}
    jobs = []
    for i, cmd in enumerate(args.cmd):
        with (out / f"job{i}.log").open("w") as log:  # the child keeps its own descriptor
            jobs.append(subprocess.Popen(cmd, shell=True, stdout=log, stderr=subprocess.STDOUT))
        print(f"job{i} started: {cmd}", flush=True)
    caught: list[int] = []
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda signum, _frame: caught.append(signum))
    reported: list[str] = []

    def save() -> None:
        limit = int(args.max_mib * MIB)
        left = pack(args.save, out / "save.tar", exclude, limit, args.parts, unchanged)
        if left and left != reported:  # each new set once, not at every pack
            print(
                f"{args.parts} tars of {args.max_mib:g} MiB: left out {len(left)} files: "
                + " ".join(left),
                flush=True,
            )
        reported[:] = left

    last, seen = 0.0, start
    while any(j.poll() is None for j in jobs) and not caught:
        time.sleep(1.0)
        if not args.save or time.time() - last < args.every:
            continue
        now = signature(args.save, exclude)
        if now != seen:
            save()
            last, seen = time.time(), now
    if caught:
        if args.save:  # first what is there, in case the rest of the time runs out
            save()
        for j in jobs:
            if j.poll() is None:
                j.send_signal(caught[0])
        for j in jobs:
            try:
                j.wait(timeout=args.grace)
            except subprocess.TimeoutExpired:
                j.kill()
                j.wait()
    if args.save:
        save()
    if caught:
        print(f"{signal.Signals(caught[0]).name}: jobs stopped, files packed", flush=True)
        return 128 + caught[0]
    codes = [j.returncode for j in jobs]
    print(f"exit codes {codes}, wall {time.time() - t0:.1f} s", flush=True)
    return max(codes)


if __name__ == "__main__":
    sys.exit(main())
