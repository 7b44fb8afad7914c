"""experiments.expert_curves: one curve per run or per seed of a ``--seeds`` run, the best eval
per curve, a PNG, and clear errors for a directory without metrics."""

import json

import pytest

from experiments.expert_curves import expert_runs, main, plot


def _metrics(path, evals):
    path.parent.mkdir(parents=True, exist_ok=True)
    rows = [
        {"env_steps": 1000 * (i + 1), "eval/return": r, "eval/return_min": r - 5.0,
         "eval/return_max": r + 5.0}
        for i, r in enumerate(evals)
    ]  # fmt: skip
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))


def test_runs_seeds_and_best(tmp_path):
    _metrics(tmp_path / "one" / "metrics.jsonl", [10.0, 30.0, 20.0])
    for s, evals in ((0, [1.0, 2.0]), (1, [5.0, 4.0]), (10, [7.0])):
        _metrics(tmp_path / "many" / f"seed{s}" / "metrics.jsonl", evals)
    assert [label for label, _ in expert_runs(tmp_path / "many")] == [
        "many/seed0", "many/seed1", "many/seed10",
    ]  # fmt: skip
    out = tmp_path / "fig" / "curve.png"
    rows = plot([tmp_path / "one", tmp_path / "many"], out, "t", target=700.0, band=True)
    assert [(r["run"], r["evals"], r["best"], r["best_env_steps"]) for r in rows] == [
        ("one", 3, 30.0, 2000),
        ("many/seed0", 2, 2.0, 2000),
        ("many/seed1", 2, 5.0, 1000),
        ("many/seed10", 1, 7.0, 1000),
    ]
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_errors(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match=r"no metrics\.jsonl"):
        expert_runs(tmp_path / "empty")
    assert main(["--experts", str(tmp_path / "empty"), "--out", str(tmp_path / "x.png")]) == 2
    assert "error:" in capsys.readouterr().err
    (tmp_path / "blank").mkdir()
    (tmp_path / "blank" / "metrics.jsonl").write_text("")
    with pytest.raises(ValueError, match="no eval rows"):
        plot([tmp_path / "blank"], tmp_path / "y.png", "t")
