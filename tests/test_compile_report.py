"""tools/compile_report.py (a helper, not an installed module): per-file sums of the rows that
``PAIL_JAX_COMPILE_REPORT`` writes, beside the test seconds of a ``--durations=0`` log."""

import json
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

from compile_report import main  # noqa: E402


def test_sums_per_file_and_reads_the_durations(tmp_path, capsys):
    rows = [
        {"test": "tests/test_a.py::t1", "trace_s": 1.0, "compile_s": 10.0, "programs": 2.0},
        {"test": "tests/test_a.py::t2", "compile_s": 5.0, "programs": 1.0, "hits": 1.0},
        {"test": "tests/test_b.py::t", "compile_s": 30.0, "programs": 1.0},
    ]
    (tmp_path / "1.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows[:2]))
    (tmp_path / "2.jsonl").write_text(json.dumps(rows[2]) + "\n")
    log = tmp_path / "log"
    log.write_text(
        "12.50s call     tests/test_a.py::t1\n3.00s setup    tests/test_a.py::t2\n"
        "40.00s call     tests/test_b.py::t\nnot a duration line\n"
    )
    assert main([str(tmp_path), str(log)]) == 0
    lines = capsys.readouterr().out.splitlines()
    b, a, total = lines[1].split(), lines[2].split(), lines[3].split()
    assert b[0] == "tests/test_b.py" and b[1:5] == ["40", "0", "0", "30"]  # dearest first
    assert a[0] == "tests/test_a.py" and a[1:] == ["16", "1", "0", "15", "3", "1", "0"]
    assert total[0] == "all" and total[1] == "56" and total[4] == "45"
    assert main([]) == 2
