"""``experiments.locomotion_report --run``: the learning curve and progress of a run from its
``metrics.jsonl`` alone, over the chunks every seed has (no compile)."""

import json

import numpy as np
import pytest

from experiments.locomotion_report import main, normalisation


def _write_run(out, rows, total=300):
    out.mkdir(exist_ok=True)
    config = {"total_env_steps": total}
    run = {"task": "hopper", "dataset": "M", "seeds": 2, "methods": {"pail": {"config": config}}}
    (out / "run_config.json").write_text(json.dumps(run))
    (out / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))


def _row(seed, chunk, ret):
    env_steps = 100 * (chunk + 1)
    return {
        "chunk": chunk,
        "seed": seed,
        "method": "pail",
        "env_steps": env_steps,
        "eval/return": ret,
    }


def test_a_cut_off_run_is_reported_over_the_chunks_all_seeds_have(tmp_path, capsys):
    returns = {0: [100.0, 500.0, 900.0, 1300.0], 1: [200.0, 600.0, 1000.0]}  # seed 1 lacks chunk 3
    _write_run(
        tmp_path, [_row(s, c, r) for s, rs in returns.items() for c, r in enumerate(rs)], 400
    )
    assert main(["--run", str(tmp_path)]) == 0
    lo, hi = normalisation("hopper")
    progress = json.loads((tmp_path / "progress.json").read_text())["pail"]
    per_seed = [(np.mean(returns[s][:3]) - lo) / (hi - lo) for s in (0, 1)]
    assert progress["per_seed"] == pytest.approx(per_seed, rel=1e-6)
    assert progress["final_normalised_return"][0] == pytest.approx(np.mean(per_seed), rel=1e-6)
    assert progress["env_steps"] == [100, 300] and progress["complete"] is False
    assert "(up to 300 of 400 steps)" in capsys.readouterr().out
    assert (tmp_path / "learning_curve.png").stat().st_size > 0


def test_up_to_reports_a_window_and_writes_nothing(tmp_path, capsys):
    """``--up-to``: the evaluations at or before the given env steps alone, each seed's number
    printed, the run's own files untouched."""
    returns = {0: [100.0, 500.0, 900.0, 1300.0], 1: [200.0, 600.0, 1000.0, 1400.0]}
    rows = [_row(s, c, r) for s, rs in returns.items() for c, r in enumerate(rs)]
    _write_run(tmp_path, rows, 400)
    assert main(["--run", str(tmp_path), "--up-to", "300"]) == 0
    lo, hi = normalisation("hopper")
    per_seed = [(np.mean(returns[s][:3]) - lo) / (hi - lo) for s in (0, 1)]
    out = capsys.readouterr().out
    assert "(up to 300 of 400 steps)" in out
    assert f"pail per seed: {per_seed[0]:.3f}, {per_seed[1]:.3f}" in out
    assert not (tmp_path / "progress.json").exists()
    assert not (tmp_path / "learning_curve.png").exists()


def test_bad_runs_are_refused(tmp_path, capsys):
    assert main(["--run", str(tmp_path / "none")]) == 2
    assert "must be an experiments.run output" in capsys.readouterr().err
    _write_run(tmp_path, [])
    assert main(["--run", str(tmp_path)]) == 2
    assert "no metric rows" in capsys.readouterr().err


def test_curves_draw_every_eval_point_and_the_final_keeps_the_chunk_ends():
    """With ``evalpoints/*`` in the rows, ``points=True`` gives every evaluation in order, and
    the default (what the final number is the mean of) the chunk ends only."""
    from experiments.locomotion_report import curves

    rows = []
    for seed in (0, 1):
        for c in range(2):
            row = _row(seed, c, 10.0 * c + seed + 5.0)
            at = [100 * c + 50, 100 * c + 100]
            row |= {
                "evalpoints/env_steps": at,
                "evalpoints/return": [10.0 * c + seed, row["eval/return"]],
            }
            rows.append(row)
    steps, ret = curves(rows, "pail", 0.0, 1.0, points=True)
    np.testing.assert_array_equal(steps, [50, 100, 150, 200])
    np.testing.assert_array_equal(ret, [[0.0, 5.0, 10.0, 15.0], [1.0, 6.0, 11.0, 16.0]])
    steps, ret = curves(rows, "pail", 0.0, 1.0)
    np.testing.assert_array_equal(steps, [100, 200])
    np.testing.assert_array_equal(ret, [[5.0, 15.0], [6.0, 16.0]])


def test_falls_counts_each_seeds_evaluations_under_a_return(tmp_path, capsys):
    """``--falls RETURN --falls-from STEPS``: per seed, how many evaluation points from STEPS on
    returned under RETURN (the chunk ends where the rows have no ``evalpoints``); nothing
    written."""
    rows = []
    for seed, rets in {0: [[50.0, 900.0], [10.0, 20.0]], 1: [[900.0, 900.0], [900.0, 5.0]]}.items():
        for c, pts in enumerate(rets):
            row = _row(seed, c, pts[-1])
            row["evalpoints/env_steps"] = [100 * c + 50, 100 * c + 100]
            row["evalpoints/return"] = pts
            rows.append(row)
    _write_run(tmp_path, rows, 200)
    assert main(["--run", str(tmp_path), "--falls", "100", "--falls-from", "100"]) == 0
    out = capsys.readouterr().out
    assert "pail evaluations under 100 from 100 steps, per seed: 2/3, 1/3; 3 of 6" in out
    assert not (tmp_path / "progress.json").exists()
    from experiments.locomotion_report import falls

    assert falls([_row(0, 0, 5.0), _row(0, 1, 500.0)], "pail", 100.0) == [(1, 2)]


def test_a_sweeps_lanes_are_read_by_their_group_with_falls_and_up_to(tmp_path, capsys):
    """An ``experiments.sweep`` folder: ``--falls`` and ``--up-to`` report each lane group (the
    key that tells its lanes apart, here the teacher) a row; without them it is refused (exit
    2), its table and curves being ``experiments.sweep_report``'s."""
    run = {"task": "hopper", "method": "pail", "dataset": "M", "field": None, "seeds": [0, 1]}
    run["config"] = {"total_env_steps": 200}
    (tmp_path / "run_config.json").write_text(json.dumps(run))
    rows = []
    for lane, (teacher, seed) in enumerate([("oracle", 0), ("oracle", 1), ("myopic", 0)]):
        for c in range(2):
            row = _row(seed, c, 5.0 if (teacher, c) == ("myopic", 1) else 900.0)
            del row["method"]
            rows.append(row | {"lane": lane, "teacher": teacher})
    (tmp_path / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert main(["--run", str(tmp_path), "--falls", "100"]) == 0
    out = capsys.readouterr().out
    assert "teacher=oracle evaluations under 100 from 0 steps, per seed: 0/2, 0/2; 0 of 4" in out
    assert "teacher=myopic evaluations under 100 from 0 steps, per seed: 1/2; 1 of 2" in out
    assert "| hopper, M | " in out and "| teacher=myopic |" in out
    assert main(["--run", str(tmp_path), "--up-to", "100"]) == 0
    assert "teacher=myopic | " in capsys.readouterr().out
    assert main(["--run", str(tmp_path)]) == 2
    assert "is an experiments.sweep output" in capsys.readouterr().err
    assert not (tmp_path / "progress.json").exists()
