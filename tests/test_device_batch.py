"""experiments.device_batch: parallel jobs, logs per job, packed save paths, worst exit code."""

import sys
import tarfile

from experiments.device_batch import main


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
