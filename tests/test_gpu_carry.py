"""tools/gpu_carry.py, a helper for device calls (not an installed module): in a repository of
its own, ``keep`` deletes the data a job does not read (GridWorld's always stays; with
``--drop-results`` the other runs' records too), the size
counts the working tree and ``.gpu/``, ``restore`` checks the deleted files out again, and
``bundle`` (and ``size``) fails where ``.gpu/site`` lacks a module ``dm_control.suite`` imports."""

import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

import gpu_carry  # noqa: E402

SUITE_INIT = (
    "import collections\nfrom dm_control.suite import cheetah\nfrom dm_control.suite import dog\n"
)


def _repo(root: pathlib.Path) -> None:
    files = {
        "experiments/data/hopper_M.npz": 100,
        "experiments/data/hopper_M.json": 10,
        "experiments/data/walker2d_M.npz": 200,
        "experiments/data/gridworld_M.npz": 50,
        "experiments/data/experts/hopper/snapshots/1/d": 300,
        "results/hopper-H/metrics.jsonl": 40,
        "results/gridworld-pail/metrics.jsonl": 30,
        "README.md": 5,
    }
    for name, size in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_bytes(b"x" * size)
    (root / ".gitignore").write_text(".gpu/\n")
    (root / ".gpu").mkdir()
    (root / ".gpu" / "w.whl").write_bytes(b"x" * 1000)
    suite = root / ".gpu/site/dm_control/suite"  # as dm_control's: one module a line
    suite.mkdir(parents=True)
    (suite / "__init__.py").write_text(SUITE_INIT)
    for name in ("cheetah.py", "dog.py"):
        (suite / name).write_text("")
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run(["git", "init", "-q"], cwd=root, check=True)
    subprocess.run(["git", "add", "-A"], cwd=root, check=True)
    subprocess.run([*git, "commit", "-qm", "data"], cwd=root, check=True)


def test_keep_size_and_restore(tmp_path, monkeypatch, capsys):
    _repo(tmp_path)
    monkeypatch.setattr(gpu_carry, "ROOT", tmp_path)
    full = gpu_carry.carried_bytes()
    assert full == 100 + 10 + 200 + 50 + 300 + 40 + 30 + 5 + len(".gpu/\n") + 1000 + len(SUITE_INIT)
    assert gpu_carry.main(["keep", "hopper_M"]) == 0
    left = (tmp_path / "experiments/data").rglob("*")
    assert sorted(p.name for p in left if p.is_file()) == [
        "gridworld_M.npz", "hopper_M.json", "hopper_M.npz",
    ]  # fmt: skip
    marker = (tmp_path / gpu_carry.TRIMMED).stat().st_size  # experiments.table reads it
    assert gpu_carry.carried_bytes() == full - 200 - 300 + marker
    assert "carry 0.0 MB of 67.1 MB" in capsys.readouterr().out
    assert gpu_carry.main(["keep", "ant_L"]) == 2  # matches nothing: nothing deleted
    # a second keep brings back what the first deleted and it names
    assert gpu_carry.main(["keep", "hopper_M", "walker2d"]) == 0
    assert (tmp_path / "experiments/data/walker2d_M.npz").stat().st_size == 200
    assert gpu_carry.carried_bytes() == full - 300 + marker
    assert gpu_carry.main(["keep", "hopper_M", "--drop-results", "hopper-H"]) == 0
    assert not (tmp_path / "results/gridworld-pail/metrics.jsonl").exists()
    assert (tmp_path / "results/hopper-H/metrics.jsonl").exists()
    assert gpu_carry.carried_bytes() == full - 200 - 300 - 30 + marker
    assert gpu_carry.main(["restore"]) == 0
    assert gpu_carry.carried_bytes() == full and not (tmp_path / gpu_carry.TRIMMED).exists()
    monkeypatch.setattr(gpu_carry, "LIMIT", full - 1)
    capsys.readouterr()
    assert gpu_carry.main(["restore"]) == 0  # the whole tree: not measured as a carry
    assert capsys.readouterr().out == "restored 0 files\n"
    assert gpu_carry.main(["size"]) == 1
    assert "--drop-results" in capsys.readouterr().err


def test_resume_extracts_only_the_runs_records(tmp_path, monkeypatch, capsys):
    """``resume SAVE_TAR``: a run's JSON records into the tree, not its actors or events."""
    import tarfile

    src = tmp_path / "src"
    run = src / "results/r"
    for name in ("run_config.json", "metrics.jsonl", "timing.jsonl", "learning_curve.png",
                 "actors/pail/1/_METADATA.json", "tensorboard/pail/events.json"):  # fmt: skip
        (run / name).parent.mkdir(parents=True, exist_ok=True)
        (run / name).write_text("{}\n")
    tar = tmp_path / "save.tar"
    with tarfile.open(tar, "w") as t:
        t.add(src / "results", arcname="results")
    tree = tmp_path / "tree"
    tree.mkdir()
    monkeypatch.setattr(gpu_carry, "ROOT", tree)
    got = gpu_carry.resume_files(tar)
    assert sorted(got) == [f"results/r/{n}" for n in ("metrics.jsonl", "run_config.json",
                                                      "timing.jsonl")]  # fmt: skip
    files = sorted(str(p.relative_to(tree)) for p in tree.rglob("*") if p.is_file())
    assert files == sorted(got)
    # a second part (device_batch --parts) adds its records too
    (src / "results/r2").mkdir()
    (src / "results/r2/summary.json").write_text("{}\n")
    with tarfile.open(tmp_path / "save.1.tar", "w") as t:
        t.add(src / "results/r2/summary.json", arcname="results/r2/summary.json")
    subprocess.run(["git", "init", "-q"], cwd=tree, check=True)  # main then prints the size
    assert gpu_carry.main(["resume", str(tar), str(tmp_path / "save.1.tar")]) == 0
    assert (tree / "results/r2/summary.json").is_file()
    assert gpu_carry.main(["resume", str(tmp_path / "missing.tar")]) == 2
    assert "error:" in capsys.readouterr().err


def test_resume_refuses_a_member_outside_the_tree(tmp_path, monkeypatch, capsys):
    """A save.tar member whose path leaves the working tree: exit 2, nothing written."""
    import io
    import tarfile

    tar = tmp_path / "save.tar"
    with tarfile.open(tar, "w") as t:
        info = tarfile.TarInfo("../outside.json")
        info.size = 3
        t.addfile(info, io.BytesIO(b"{}\n"))
    tree = tmp_path / "tree"
    tree.mkdir()
    monkeypatch.setattr(gpu_carry, "ROOT", tree)
    assert gpu_carry.main(["resume", str(tar)]) == 2
    assert "error:" in capsys.readouterr().err
    assert not (tmp_path / "outside.json").exists()


def test_a_bundle_without_a_module_the_suite_imports_fails_here(tmp_path, monkeypatch, capsys):
    # the bundle of 2026-12-23 and before left out dm_control/suite/dog.py: every DMC task then
    # failed on the machine, after its start
    _repo(tmp_path)
    monkeypatch.setattr(gpu_carry, "ROOT", tmp_path)
    assert gpu_carry.main(["bundle"]) == 0 and gpu_carry.main(["size"]) == 0
    (tmp_path / ".gpu/site/dm_control/suite/dog.py").unlink()
    assert gpu_carry.bundle_missing(tmp_path / ".gpu/site") == ["dm_control.suite.dog"]
    assert gpu_carry.main(["bundle"]) == 1
    assert "lacks dm_control.suite.dog" in capsys.readouterr().err
    assert gpu_carry.main(["size"]) == 1  # before every call in docs/gpu.md's recipe
