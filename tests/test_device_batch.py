"""tools/device_batch.py, a helper for device calls (not an installed module): parallel jobs,
logs per job, packed save paths (on change, at the end and on SIGTERM), worst exit code."""

import os
import pathlib
import shutil
import signal
import subprocess
import sys
import tarfile
import time

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

import device_batch  # noqa: E402
from device_batch import main, pack  # noqa: E402


def test_jobs_run_in_parallel_and_save_is_packed(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "keep" / "checkpoints").mkdir(parents=True)
    (tmp_path / "keep" / "checkpoints" / "big").write_text("x")
    py = sys.executable
    write = f"{py} -c \"import pathlib; pathlib.Path('keep/a.txt').write_text('x')\""
    fail = f"{py} -c \"print('bye'); raise SystemExit(3)\""
    out = tmp_path / "out"
    code = main(
        [
            "--cmd",
            write,
            "--cmd",
            fail,
            "--save",
            "keep",
            "--save",
            "absent",
            "--exclude",
            "checkpoints",
            "--out",
            str(out),
        ]
    )
    assert code == 3
    assert (out / "job1.log").read_text().strip() == "bye"
    with tarfile.open(out / "save.tar") as tar:
        assert "keep/a.txt" in tar.getnames()
        assert not any("checkpoints" in n for n in tar.getnames())
    assert not (out / "save.tmp").exists()


def test_only_what_the_call_wrote_comes_back(tmp_path, monkeypatch):
    """A file under --save that no job touched (it came with the carry) stays out of the tar, so
    a later call's tar cannot put an older copy back over an earlier call's; --all-files packs
    it too."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bench").mkdir()
    (tmp_path / "bench" / "old.jsonl").write_text("carried\n")
    (tmp_path / "bench" / "rows.jsonl").write_text("carried\n")
    append = (
        f"{sys.executable} -c \"import pathlib; p = pathlib.Path('bench/rows.jsonl'); "
        "p.write_text(p.read_text() + 'new'); pathlib.Path('bench/made.jsonl').write_text('x')\""
    )
    for flags, names in [
        ([], ["bench", "bench/made.jsonl", "bench/rows.jsonl"]),
        (["--all-files"], ["bench", "bench/made.jsonl", "bench/old.jsonl", "bench/rows.jsonl"]),
    ]:
        out = tmp_path / f"out{len(flags)}"
        assert main(["--cmd", append, "--save", "bench", "--out", str(out), *flags]) == 0
        with tarfile.open(out / "save.tar") as tar:
            assert sorted(tar.getnames()) == names


def test_pack_skips_what_is_removed_while_it_runs(tmp_path, monkeypatch):
    """A folder listed and then removed before it is added (an orbax tmp folder renamed on
    commit) is left out; the rest is packed and the tar is complete."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "keep" / "gone.orbax-checkpoint-tmp").mkdir(parents=True)
    (tmp_path / "keep" / "gone.orbax-checkpoint-tmp" / "b").write_text("y")
    (tmp_path / "keep" / "a.txt").write_text("x")
    listed = list(device_batch.walk(["keep"]))
    assert "keep/gone.orbax-checkpoint-tmp/b" in listed
    shutil.rmtree("keep/gone.orbax-checkpoint-tmp")
    monkeypatch.setattr(device_batch, "walk", lambda paths, exclude=(): iter(listed))
    pack(["keep"], tmp_path / "save.tar")
    with tarfile.open(tmp_path / "save.tar") as tar:
        assert sorted(tar.getnames()) == ["keep", "keep/a.txt"]
        assert tar.extractfile("keep/a.txt").read() == b"x"
    assert device_batch.signature(["keep"]) == device_batch.signature(["keep", "absent"])


def test_a_changed_file_is_packed_while_the_job_runs(tmp_path, monkeypatch):
    """The job writes a file and waits until that file is in save.tar: only a pack made while
    it runs can let it finish."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "keep").mkdir()
    job = (
        f'{sys.executable} -c "import pathlib, tarfile, time; '
        "pathlib.Path('keep/m.jsonl').write_text('1'); t = pathlib.Path('out/save.tar'); "
        "[time.sleep(0.2) for _ in range(300) "
        "if not (t.exists() and 'keep/m.jsonl' in tarfile.open(t).getnames())]; "
        'raise SystemExit(0 if t.exists() else 5)"'
    )
    assert main(["--cmd", job, "--save", "keep", "--every", "0", "--out", "out"]) == 0


def test_sigterm_packs_and_stops_the_jobs(tmp_path):
    """SIGTERM to device_batch: the job gets it (and writes on its way out), the files are
    packed, and the exit status is 128 + 15."""
    (tmp_path / "keep").mkdir()
    job = (
        f'{sys.executable} -c "import pathlib, signal, sys, time; '
        "signal.signal(signal.SIGTERM, lambda *a: (pathlib.Path('keep/bye').write_text('x'), "
        "sys.exit(0))); pathlib.Path('keep/hello').write_text('x'); time.sleep(60)\""
    )
    cli = ["--cmd", f"exec {job}", "--save", "keep", "--out", "out"]
    proc = subprocess.Popen(
        [sys.executable, str(ROOT / "tools" / "device_batch.py"), *cli],
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    deadline = time.time() + 30
    while not (tmp_path / "keep" / "hello").exists():
        assert time.time() < deadline and proc.poll() is None
        time.sleep(0.1)
    time.sleep(1.5)  # the signal handlers are installed once the job has started
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) == 128 + signal.SIGTERM
    with tarfile.open(tmp_path / "out" / "save.tar") as tar:
        assert {"keep/hello", "keep/bye"} <= set(tar.getnames())


def test_pack_keeps_under_the_limit_smallest_first(tmp_path, monkeypatch):
    """Over ``max_bytes`` the small records still come back and the big files are named as left
    out (a tar over the device tool's 16 MiB comes back not at all)."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "keep" / "snapshots").mkdir(parents=True)
    (tmp_path / "keep" / "metrics.jsonl").write_text("m" * 700)
    (tmp_path / "keep" / "summary.json").write_text("s" * 30)
    (tmp_path / "keep" / "snapshots" / "big").write_bytes(b"b" * 40_000)
    (tmp_path / "keep" / "snapshots" / "bigger").write_bytes(b"c" * 90_000)
    limit = 60 * 1024
    left = pack(["keep"], tmp_path / "save.tar", max_bytes=limit)
    assert left == ["keep/snapshots/bigger"]
    assert (tmp_path / "save.tar").stat().st_size <= limit
    with tarfile.open(tmp_path / "save.tar") as tar:
        names = set(tar.getnames())
    assert {"keep/metrics.jsonl", "keep/summary.json", "keep/snapshots/big"} <= names
    assert "keep/snapshots/bigger" not in names
    assert pack(["keep"], tmp_path / "all.tar") == []


def test_what_one_tar_cannot_hold_goes_into_the_next_parts(tmp_path, monkeypatch):
    """With ``parts`` 3 the files that do not fit ``save.tar`` go into ``save.1.tar`` and
    ``save.2.tar``, each under the limit; only a file larger than one tar is left out, and a
    part that a later pack no longer needs is removed."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "keep" / "actors").mkdir(parents=True)
    (tmp_path / "keep" / "summary.json").write_text("s" * 30)
    for i in range(4):
        (tmp_path / "keep" / "actors" / f"a{i}").write_bytes(b"a" * 40_000)
    (tmp_path / "keep" / "huge").write_bytes(b"h" * 200_000)
    limit = 60 * 1024
    left = pack(["keep"], tmp_path / "save.tar", max_bytes=limit, parts=3)
    assert left == ["keep/actors/a3", "keep/huge"]  # the three tars hold three actors
    names = []
    for part in ("save.tar", "save.1.tar", "save.2.tar"):
        assert (tmp_path / part).stat().st_size <= limit
        with tarfile.open(tmp_path / part) as tar:
            names += [m.name for m in tar.getmembers() if m.isfile()]
    assert sorted(names) == ["keep/actors/a0", "keep/actors/a1", "keep/actors/a2",
                             "keep/summary.json"]  # fmt: skip
    (tmp_path / "keep" / "huge").unlink()
    shutil.rmtree(tmp_path / "keep" / "actors")
    assert pack(["keep"], tmp_path / "save.tar", max_bytes=limit, parts=3) == []
    assert not (tmp_path / "save.1.tar").exists() and not (tmp_path / "save.2.tar").exists()
    # the tool's own limits: 8 files (the logs too) and 64 MiB in all
    job = ["--cmd", "true", "--out", str(tmp_path / "o")]
    for bad in (["--parts", "0"], ["--parts", "8"], ["--parts", "5"]):
        with pytest.raises(SystemExit, match="2"):
            main([*job, *bad])
