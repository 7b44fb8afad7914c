"""Checkpoints, resume, interruption, bad input and numerical faults of ``experiments.run``.

Runs are GridWorld PAIL, 200 iterations of 10 envs in 4 chunks, as subprocesses where a signal
is part of the test.
"""

import json
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import time

import jax
import numpy as np
import pytest

from experiments import experts, run, sweep
from experiments.run import main
from pail_jax.checkpoint import Checkpointer
from pail_jax.cli import RunArgs, parse
from pail_jax.metrics import read_jsonl
from tests.conftest import share_compiles, tensorboard_scalars

ROOT = pathlib.Path(__file__).resolve().parents[1]
# ``scan_updates``: the preset's 5 + 2 updates (unrolled there) compile once each (CI time).
TINY = [
    "--task", "gridworld", "--methods", "pail", "--seeds", "2", "--steps", "2000",
    "--set", "iterations_per_chunk=50", "--set", "warmup_env_steps=1000",
    "--set", "aug_every_env_steps=500", "--set", "n_demos=20", "--set", "queries_initial=20",
    "--set", "queries_per_round=5", "--set", "n_eval_envs=20", "--set", "bt_max_epochs=2",
    "--set", "replay_capacity=2000", "--set", "scan_updates=true", "--no-progress",
]  # fmt: skip
SAVES = ["--save-actors", "--save-rewards", "--replay-sample", "50"]  # the uninterrupted run's


def _rows(out: pathlib.Path) -> list[dict]:
    return [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]


def _start(out: pathlib.Path, *extra: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(
        [sys.executable, "-m", "experiments.run", *TINY, "--out", str(out), *extra],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for_checkpoint(out: pathlib.Path, step: int, proc: subprocess.Popen) -> None:
    target = out / "checkpoints" / "pail" / str(step)
    deadline = time.time() + 600
    while not target.exists():
        assert proc.poll() is None, proc.communicate()
        assert time.time() < deadline, "no checkpoint appeared"
        time.sleep(0.2)


@pytest.fixture(scope="module", autouse=True)
def shared_compiles():
    """The in-process runs of this file share their env, trainers and compiled functions."""
    with pytest.MonkeyPatch.context() as mp:
        shared = share_compiles(mp, run)
        mp.setattr(sweep, "make_train", run.make_train)  # the same trainer for the same config
        yield shared


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> pathlib.Path:
    out = tmp_path_factory.mktemp("full")
    assert main([*TINY, "--out", str(out), *SAVES]) == 0
    return out


def test_run_writes_outputs_and_checkpoints(uninterrupted):
    rows = _rows(uninterrupted)
    assert len(rows) == 4 * 2 and {r["chunk"] for r in rows} == {0, 1, 2, 3}
    assert (uninterrupted / "summary.json").exists()
    assert (uninterrupted / "reward_maps.png").exists()
    weights = read_jsonl(uninterrupted / "demo_weights.jsonl")  # every seed's, not seed 0's only
    assert [(w["method"], w["seed"]) for w in weights] == [("pail", 0), ("pail", 1)]
    steps = Checkpointer(uninterrupted / "checkpoints" / "pail").steps()
    assert steps == [2, 3, 4]  # the last three are kept


def test_a_sweep_lane_is_the_run_of_its_value_and_seed(uninterrupted, tmp_path, capsys):
    """``experiments.sweep`` over beta = 5 (the preset's) and 20, seeds 0 and 1, on the run's
    configuration, stopped after its first chunk (``--max-wall 0``, exit 75, checkpointed) and
    continued with ``--resume``: lane 0 repeats the run's seed 0 metric for metric and lane 1
    (beta 20) differs from its seed 1; every chunk and lane has its row, each lane its
    TensorBoard folder, and the summary each lane's last evaluations; a fresh sweep into the
    folder and a changed one with ``--resume`` are refused."""
    args = ["--field", "beta", "--values", "5,20", "--seeds", "0,1", "--method", "pail"]
    for flag, value in zip(TINY[::2], TINY[1::2], strict=False):
        if flag == "--set":
            args += [flag, value]
    args += ["--set", f"total_env_steps={TINY[TINY.index('--steps') + 1]}", "--no-progress"]
    out = tmp_path / "sweep"
    assert sweep.main([*args, "--out", str(out), "--max-wall", "0"]) == 75
    assert "--max-wall 0 s: checkpoint written to" in capsys.readouterr().err
    assert not (out / "summary.json").exists()
    assert sweep.main([*args, "--out", str(out), "--resume"]) == 0
    rows, ran = read_jsonl(out / "metrics.jsonl"), _rows(uninterrupted)
    assert [(r["chunk"], r["lane"], r["beta"], r["seed"]) for r in rows] == [
        (c, lane, beta, lane) for c in range(4) for lane, beta in enumerate((5.0, 20.0))
    ]
    for r in rows:
        same = next(x for x in ran if (x["chunk"], x["seed"]) == (r["chunk"], r["seed"]))
        common = {k: v for k, v in r.items() if k not in ("lane", "beta", "method")}
        if r["lane"] == 0:
            assert common == {k: same[k] for k in common}, r["chunk"]
        elif r["chunk"] > 0:
            assert r["pref/weight_entropy"] != same["pref/weight_entropy"]
    summary = json.loads((out / "summary.json").read_text())
    assert [i["chunks"] for i in summary["invocations"]] == [{"pail": [0, 0]}, {"pail": [1, 3]}]
    for lane, final in enumerate(summary["final"]):
        mine = [r for r in rows if r["lane"] == lane]
        assert final["beta"] == mine[-1]["beta"] and final["seed"] == lane
        assert final["eval/return"] == mine[-1]["eval/return"]
        last3 = np.mean([r["eval/return"] for r in mine[-3:]])
        np.testing.assert_allclose(final["eval/return_last3"], last3)
    table = json.loads((out / "report.json").read_text())["rows"]  # a group per beta
    assert [(r["beta"], r["seeds"]) for r in table] == [(5.0, [0]), (20.0, [1])]
    want = 100 * summary["final"][1]["eval/arrival_rate_last3"]
    np.testing.assert_allclose(table[1]["arrival %"][0], want, rtol=1e-6)
    assert sorted(p.name for p in (out / "tensorboard").iterdir()) == [
        "beta=20-seed1", "beta=5-seed0"
    ]  # fmt: skip
    # each lane's demonstrations at the end: rho sums to 1, and its entropy is the last chunk's
    # pref/weight_entropy (the same weights, recomputed from the final reward model)
    weights = read_jsonl(out / "demo_weights.jsonl")
    assert [(w["lane"], w["beta"], w["seed"]) for w in weights] == [(0, 5.0, 0), (1, 20.0, 1)]
    run_seed0 = read_jsonl(uninterrupted / "demo_weights.jsonl")[0]  # lane 0 is that run
    for k in ("oracle", "pref", "weight", "initial"):
        np.testing.assert_allclose(weights[0][k], run_seed0[k], rtol=1e-6, atol=1e-9)
    for w in weights:
        rho = np.asarray(w["weight"])
        np.testing.assert_allclose(rho.sum(), 1.0, rtol=1e-5)
        assert len(w["oracle"]) == len(w["pref"]) == len(w["initial"]) == rho.size
        entropy = -np.sum(rho[rho > 0] * np.log(rho[rho > 0]))
        last = next(r for r in rows[::-1] if r["lane"] == w["lane"])
        np.testing.assert_allclose(entropy, last["pref/weight_entropy"], rtol=1e-4, atol=1e-6)
    assert (out / "preference_weights.png").stat().st_size > 0
    capsys.readouterr()
    assert sweep.main([*args, "--out", str(out)]) == 2
    assert "holds another run" in capsys.readouterr().err
    assert sweep.main([*args, "--out", str(out), "--resume", "--set", "sac_batch=64"]) == 2
    assert "config.sac_batch" in capsys.readouterr().err


def test_a_sweeps_cell_dirs_hold_the_run_of_each_dataset(uninterrupted, tmp_path, capsys):
    """``--cell-dirs``: a sweep whose lanes are a dataset's seeds 0 and 1 (the program of the
    beta sweep above, compiled once) writes that dataset's run as ``experiments.run`` wrote
    it: the same rows (``method`` for ``lane``), the same final numbers and table, and a
    summary that says where the lanes ran; a cell that holds a run is refused, and so are
    lanes that are not datasets and seeds alone."""
    args = ["--method", "pail", "--datasets", "M", "--seeds", "0,1"]
    for flag, value in zip(TINY[::2], TINY[1::2], strict=False):
        if flag == "--set":
            args += [flag, value]
    args += ["--set", f"total_env_steps={TINY[TINY.index('--steps') + 1]}", "--no-progress"]
    out, cells = tmp_path / "sweep", str(tmp_path / "cells" / "{dataset}")
    assert sweep.main([*args, "--out", str(out), "--cell-dirs", cells]) == 0
    cell = tmp_path / "cells" / "M"
    assert _rows(cell) == _rows(uninterrupted)
    mine, ran = (json.loads((d / "summary.json").read_text()) for d in (cell, uninterrupted))
    assert mine["final"] == ran["final"] and mine["table"] == ran["table"]
    assert mine["seeds"] == [0, 1] and mine["run"]["methods"] == ran["run"]["methods"]
    assert mine["sweep"]["out"] == str(out) and mine["sweep"]["lanes"] == [0, 1]
    assert mine["sweep"]["share_s"] == pytest.approx(mine["sweep"]["wall_s"])  # all its lanes
    assert mine["sweep"]["wall_s"] > 0 and mine["sweep"]["of"] == 2
    assert mine["wall_s"] == mine["sweep"]["share_s"]
    assert (cell / "table.md").read_text() == (uninterrupted / "table.md").read_text()
    assert (cell / "reward_maps.png").exists()
    ours, theirs = (read_jsonl(d / "demo_weights.jsonl") for d in (cell, uninterrupted))
    assert [(w["method"], w["seed"]) for w in ours] == [("pail", 0), ("pail", 1)]
    for a, b in zip(ours, theirs, strict=True):  # the run's seeds, as the run wrote them
        np.testing.assert_allclose(a["weight"], b["weight"], rtol=1e-6, atol=1e-9)
    capsys.readouterr()
    again = [*args, "--out", str(tmp_path / "again"), "--cell-dirs", cells]
    assert sweep.main(again) == 2
    assert "holds another run" in capsys.readouterr().err
    assert not (tmp_path / "again").exists()
    assert sweep.main([*again, "--field", "beta", "--values", "5,20"]) == 2
    assert "leave --field and --teachers out" in capsys.readouterr().err
    assert sweep.main([*args[:4], "--seeds", "0,0", "--cell-dirs", cells]) == 2
    assert "seeds are distinct" in capsys.readouterr().err


def test_a_checkpoint_without_eval_start_restores(uninterrupted, tmp_path):
    """A checkpoint of the layout before 2026-12-22 (``TrainState`` without ``eval_start``, as
    that code declared it) restores through ``runner.restore_latest``, its evaluation start
    states recomputed from ``eval_key``: the state of today's layout, bit for bit
    (GridWorld)."""
    import flax.struct

    from pail_jax import runner
    from pail_jax.train import TrainState

    @flax.struct.dataclass
    class TrainStateV1:  # the fields of 2026-12-21's TrainState, in its order
        sac: object
        disc: object
        pref: object
        demos: object
        collect: object
        explore: object
        hparams: object
        key: object
        eval_key: object

    assert list(TrainState.__dataclass_fields__)[:-1] == list(TrainStateV1.__dataclass_fields__)
    trainers, _ = run.build(parse(RunArgs, TINY, "run"))
    trainer, seeds = trainers["pail"], [0, 1]
    step, state = runner.restore_latest(
        trainer, seeds, Checkpointer(uninterrupted / "checkpoints" / "pail")
    )
    old = Checkpointer(tmp_path / "old")
    v1 = TrainStateV1(**{f: getattr(state, f) for f in TrainStateV1.__dataclass_fields__})
    old.save(step, v1)
    got = runner.restore_latest(trainer, seeds, old)
    assert got is not None and got[0] == step and state.eval_start is not None
    leaves = jax.tree_util.tree_leaves
    assert len(leaves(got[1])) == len(leaves(state))
    for a, b in zip(leaves(got[1]), leaves(state), strict=True):
        np.testing.assert_array_equal(a, b)


def test_a_checkpoint_and_record_without_the_penalty_scale_resume(uninterrupted, tmp_path):
    """A checkpoint from before ``Hyperparams.disc_grad_penalty_scale`` (2026-12-24; the
    hyperparameters without it, as that code declared them) restores as today's state with the
    scale at 1, bit for bit, and so does one that also lacks ``eval_start``; the run record of
    that code, without the field, agrees with today's where the field keeps the old value."""
    import flax.struct

    from pail_jax import runner
    from pail_jax.config import Hyperparams, with_legacy_fields
    from pail_jax.metrics import config_diff

    names = [f for f in Hyperparams.__dataclass_fields__ if f != "disc_grad_penalty_scale"]
    HyperparamsV1 = flax.struct.dataclass(
        type("HyperparamsV1", (), {"__annotations__": dict.fromkeys(names, object)})
    )
    trainers, _ = run.build(parse(RunArgs, TINY, "run"))
    trainer, seeds = trainers["pail"], [0, 1]
    step, state = runner.restore_latest(
        trainer, seeds, Checkpointer(uninterrupted / "checkpoints" / "pail")
    )
    hp_v1 = HyperparamsV1(**{f: getattr(state.hparams, f) for f in names})
    leaves = jax.tree_util.tree_leaves
    no_start = {f: getattr(state, f) for f in state.__dataclass_fields__ if f != "eval_start"}
    for i, old_state in enumerate([state.replace(hparams=hp_v1), {**no_start, "hparams": hp_v1}]):
        old = Checkpointer(tmp_path / f"old{i}")
        old.save(step, old_state)
        got = runner.restore_latest(trainer, seeds, old)
        assert got is not None and got[0] == step
        np.testing.assert_array_equal(got[1].hparams.disc_grad_penalty_scale, [1.0, 1.0])
        assert len(leaves(got[1])) == len(leaves(state))
        for a, b in zip(leaves(got[1]), leaves(state), strict=True):
            np.testing.assert_array_equal(a, b)
    record = json.loads((uninterrupted / "run_config.json").read_text())
    stored = json.loads(json.dumps(record))
    for part in ("config", "hparams"):  # fields added later, missing from an older record
        field = {"config": "critic_vmap", "hparams": "disc_grad_penalty_scale"}[part]
        del stored["methods"]["pail"][part][field]
    assert config_diff(stored, record) and not config_diff(
        with_legacy_fields(stored, record), record
    )
    record["methods"]["pail"]["config"]["critic_vmap"] = True  # not the older code's value
    assert config_diff(with_legacy_fields(stored, record), record) == [
        "methods.pail.config.critic_vmap (stored None, given True)"
    ]
    # a sweep's record of datasets as lanes: each dataset's hyperparameters too
    given = {**record["methods"]["pail"], "hparams_per_dataset": {
        "M": record["methods"]["pail"]["hparams"]}}  # fmt: skip
    old_sweep = {**stored["methods"]["pail"], "hparams_per_dataset": {
        "M": stored["methods"]["pail"]["hparams"]}}  # fmt: skip
    assert config_diff(with_legacy_fields(old_sweep, given), given) == [
        "config.critic_vmap (stored None, given True)"
    ]


def test_reward_correlation_scores_a_runs_preference_reward(uninterrupted, tmp_path, capsys):
    """Table 4's tool on the run's checkpoint (a copy without what the run saved at its end):
    Pearson r of the preference ensemble's mean reward against the oracle reward, on the run's
    demonstrations and on its whole replay, per seed."""
    import shutil

    from experiments.reward_correlation import main as corr_main
    from experiments.reward_correlation import pearson

    x = np.arange(5.0)
    assert pearson(x, 2 * x + 1) == pytest.approx(1) and pearson(x, -x) == pytest.approx(-1)
    assert np.isnan(pearson(x, np.ones(5)))
    run_dir = tmp_path / "run"
    shutil.copytree(uninterrupted, run_dir, ignore=shutil.ignore_patterns("rewards", "replay"))
    for how in ("demos", "replay"):
        assert corr_main(["--run", str(run_dir), "--eval", how]) == 0
    rows = read_jsonl(run_dir / "reward_correlation.jsonl")
    assert all("chunks" in r for r in rows) and "saved sample" not in rows[1]["eval"]
    assert [r["eval"].split(" ")[0] for r in rows] == ["demos", "replay"]
    assert all(len(r["pearson"]) == 2 and all(-1 <= v <= 1 for v in r["pearson"]) for r in rows)
    assert "pail reward vs oracle on demos: r = " in capsys.readouterr().out


def test_reward_correlation_takes_what_the_run_saved_at_its_end(uninterrupted):
    """``--save-rewards`` and ``--replay-sample 50`` (what travels back from a GPU call, where
    the checkpoints stay): the saved ensemble is the last checkpoint's, so Table 4's
    demonstrations entry is the checkpoint's to float rounding; the replay entry is scored on
    the saved sample, 50 filled slots a seed."""
    from experiments.inspect_demos import restore_run
    from experiments.reward_correlation import (
        demo_transitions,
        learned_reward,
        pearson,
        saved_replay,
        saved_rewards,
    )

    trainer, params, env_steps, _ = saved_rewards(uninterrupted, "pail")
    _, _, state = restore_run(uninterrupted, "pail")
    for a, b in zip(jax.tree_util.tree_leaves(params), jax.tree_util.tree_leaves(state.pref.params),
                    strict=True):  # fmt: skip
        np.testing.assert_array_equal(a, b)
    assert env_steps == 2000
    obs, action, reward = saved_replay(uninterrupted, "pail")
    assert obs.shape[:2] == action.shape[:2] == reward.shape == (2, 50)
    filled = np.asarray(state.collect.replay.data.obs[0, : int(state.collect.replay.size[0])])
    assert all(any(np.array_equal(o, f) for f in filled) for o in obs[0])  # slots of the buffer
    from experiments.reward_correlation import main as corr_main

    for how in ("demos", "replay"):
        assert corr_main(["--run", str(uninterrupted), "--eval", how]) == 0
    rows = read_jsonl(uninterrupted / "reward_correlation.jsonl")
    demos = [r for r in rows if r["eval"] == "demos" and "env_steps" in r]
    held = jax.tree_util.tree_map(lambda x: x[0], state.demos.store.trajs)
    o, a, oracle = demo_transitions(held, trainer.config.n_demos)
    expect = pearson(learned_reward(trainer, state.pref.params, 0, o, a), oracle)
    assert demos and demos[-1]["pearson"][0] == pytest.approx(expect, abs=1e-6)
    assert any("saved sample, 50 a seed" in r["eval"] for r in rows)


def test_tensorboard_events_repeat_the_jsonl(uninterrupted):
    rows = _rows(uninterrupted)
    for seed in (0, 1):
        board = tensorboard_scalars(uninterrupted / "tensorboard" / "pail" / f"seed{seed}")
        mine = [r for r in rows if r["seed"] == seed]
        for tag in ("eval/return", "train/critic_loss", "pref/weight_entropy"):
            expect = [(r["env_steps"], r[tag]) for r in mine]
            assert [s for s, _ in board[tag]] == [s for s, _ in expect], tag
            np.testing.assert_allclose([v for _, v in board[tag]], [v for _, v in expect], 1e-6)


def test_saved_actors_repeat_the_runs_evaluation(uninterrupted, capsys):
    """``--save-actors`` keeps one actor checkpoint per chunk; ``eval_actor`` on the run's own
    evaluation episodes repeats the run's deterministic eval/return, seed by seed; a kick of
    0 sampled steps is the deterministic policy."""
    from experiments.eval_actor import MODES
    from experiments.eval_actor import main as eval_main
    from experiments.experts import list_snapshots

    saved = [s for s, _ in list_snapshots(uninterrupted / "actors" / "pail")]
    assert saved == [500, 1000, 1500, 2000]
    modes = ["--modes", ",".join(MODES), "--kick-steps", "0"]
    assert eval_main(["--run", str(uninterrupted), "--training-episodes", *modes]) == 0
    rows = [json.loads(x) for x in (uninterrupted / "eval_actor.jsonl").read_text().splitlines()]
    assert {(r["seed"], r["mode"]) for r in rows} == {(s, m) for s in (0, 1) for m in MODES}
    last = {r["seed"]: r for r in _rows(uninterrupted) if r["chunk"] == 3}
    for r in rows:
        assert r["env_steps"] == 2000 and r["episodes"] == 20
        if r["mode"] in ("deterministic", "kick"):
            assert r["return_mean"] == pytest.approx(last[r["seed"]]["eval/return"], rel=1e-4)
        assert 0 <= r["policy/abs_mean_action"] <= 1 and r["policy/std"] > 0
        assert np.isfinite(r["policy/entropy"])
    # kick 0 is the deterministic episode: the same states, so the same policy statistics
    by = {(r["seed"], r["mode"]): r for r in rows}
    for seed in (0, 1):
        for k in ("policy/abs_mean_action", "policy/std", "policy/entropy"):
            assert by[seed, "kick"][k] == pytest.approx(by[seed, "deterministic"][k], rel=1e-5)
    for bad, message in (
        (["--method", "mce_irl"], "not in"),
        (["--env-steps", "7"], "no actor at 7 env steps"),
        (["--modes", "greedy"], "--modes takes"),
        (["--kick-steps", "-1"], "--kick-steps must be"),
    ):
        assert eval_main(["--run", str(uninterrupted), *bad]) == 2
        assert message in capsys.readouterr().err


def test_inspect_demos_splits_initial_and_augmented(uninterrupted, capsys):
    """``experiments.inspect_demos`` restores the last checkpoint: per seed 20 initial
    demonstrations (the dataset's first 20, never out) and 2 rounds x 3 augmented ones (of the 3
    rounds, the first comes at 50 iterations, before any 100-step episode has finished), whose
    weights add up to 1."""
    from experiments.demos import dataset_path
    from experiments.inspect_demos import main as inspect_main

    assert inspect_main(["--run", str(uninterrupted)]) == 0
    rows = [json.loads(x) for x in (uninterrupted / "inspect_demos.jsonl").read_text().splitlines()]
    assert [(r["seed"], r["part"]) for r in rows] == [
        (s, p) for s in (0, 1) for p in ("initial", "augmented")
    ]
    data = np.load(dataset_path("gridworld", "M"))
    first = data["oracle_reward"][:20].sum(-1).mean()
    for s in (0, 1):
        initial, augmented = rows[2 * s], rows[2 * s + 1]
        assert initial["count"] == 20 and augmented["count"] == 6 and initial["chunks"] == 4
        assert initial["out_count"] == 0
        assert initial["oracle_return_mean"] == pytest.approx(first, rel=1e-5)
        assert initial["weight"] + augmented["weight"] == pytest.approx(1.0, rel=1e-5)
    assert inspect_main(["--run", str(uninterrupted), "--method", "sac"]) == 2
    assert "not in" in capsys.readouterr().err


def test_sigterm_checkpoints_and_resume_is_bitwise(uninterrupted, tmp_path):
    proc = _start(tmp_path)
    _wait_for_checkpoint(tmp_path, 1, proc)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert "--resume" in err and "Traceback" not in err
    done = Checkpointer(tmp_path / "checkpoints" / "pail").steps()
    assert done and done[-1] < 4
    # the message names the checkpoint that is there (not one an older run left)
    assert (
        f"checkpoint written to {tmp_path.absolute() / 'checkpoints' / 'pail' / str(done[-1])};"
        in err
    )
    assert main([*TINY, "--out", str(tmp_path), "--resume"]) == 0
    assert _rows(tmp_path) == _rows(uninterrupted)
    # timing.jsonl keeps both invocations' chunks; the summary lists both
    timing = [json.loads(x) for x in (tmp_path / "timing.jsonl").read_text().splitlines()]
    first = [r["chunk"] for r in timing if r["invocation"] == 1]
    second = [r["chunk"] for r in timing if r["invocation"] == 2]
    assert first == list(range(len(first))) and len(first) >= done[-1]
    assert second == list(range(done[-1], 4))
    assert all(r["wall_s"] > 0 and r["command"].startswith("python -m") for r in timing)
    invocations = json.loads((tmp_path / "summary.json").read_text())["invocations"]
    assert [i["invocation"] for i in invocations] == [1, 2]
    assert invocations[1]["chunks"] == {"pail": [done[-1], 3]}
    assert "--resume" in invocations[1]["command"]


def test_a_fresh_run_into_a_run_folder_is_refused_or_moved_aside(uninterrupted, tmp_path, capsys):
    """Without --resume, a folder that holds a run is refused (nothing in it changes);
    --overwrite moves it aside whole, and the new run writes checkpoints of its own."""
    out = tmp_path / "run"
    shutil.copytree(uninterrupted, out)
    before = sorted((p.relative_to(out), p.stat().st_mtime) for p in out.rglob("*"))
    capsys.readouterr()
    assert main([*TINY, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "holds another run" in err and "--overwrite" in err
    assert sorted((p.relative_to(out), p.stat().st_mtime) for p in out.rglob("*")) == before
    assert main([*TINY, "--out", str(out), "--max-wall", "0", "--overwrite"]) == 75
    (aside,) = tmp_path.glob("run.old-*")
    assert sorted((p.relative_to(aside), p.stat().st_mtime) for p in aside.rglob("*")) == before
    assert Checkpointer(out / "checkpoints" / "pail").steps() == [1]
    assert [r["chunk"] for r in _rows(out)] == [0, 0]  # chunk 0 of the two seeds, nothing older


def test_sigkill_loses_at_most_one_chunk(uninterrupted, tmp_path):
    proc = _start(tmp_path)
    _wait_for_checkpoint(tmp_path, 2, proc)
    proc.kill()
    proc.communicate()
    saved = Checkpointer(tmp_path / "checkpoints" / "pail").steps()[-1]
    written = max(r["chunk"] for r in _rows(tmp_path)) + 1
    assert written - saved <= 1  # at most the chunk in flight is lost
    assert main([*TINY, "--out", str(tmp_path), "--resume"]) == 0
    assert _rows(tmp_path) == _rows(uninterrupted)


def test_truncated_checkpoint_falls_back_to_previous(uninterrupted, tmp_path):
    """A newest checkpoint cut short (its files a third of their size) is passed over: the
    state restored is the previous checkpoint's, bit for bit."""
    from experiments.inspect_demos import restore_run

    cut, gone = tmp_path / "cut", tmp_path / "gone"
    for copy in (cut, gone):
        shutil.copytree(uninterrupted, copy)
    shutil.rmtree(gone / "checkpoints" / "pail" / "4")  # the reference: checkpoint 3 is newest
    files = [p for p in (cut / "checkpoints" / "pail" / "4").rglob("*") if p.is_file()]
    files = [p for p in files if p.stat().st_size > 64]
    assert files
    for p in files:
        p.write_bytes(p.read_bytes()[: p.stat().st_size // 3])
    _, chunks, restored = restore_run(cut, "pail")
    _, expected_chunks, expected = restore_run(gone, "pail")
    assert chunks == expected_chunks == 3
    for a, b in zip(
        jax.tree_util.tree_leaves(restored), jax.tree_util.tree_leaves(expected), strict=True
    ):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_planted_nan_stops_with_message(tmp_path, capsys):
    code = main([*TINY, "--out", str(tmp_path), "--set", "lr_critic=1e30"])
    err = capsys.readouterr().err
    assert code == 3
    assert "seed" in err and "non-finite" in err and "last good checkpoint" in err
    steps = Checkpointer(tmp_path / "checkpoints" / "pail").steps()
    assert steps, "no good checkpoint was kept"
    rows = _rows(tmp_path)
    assert all(np.isfinite(v) for r in rows for k, v in r.items() if isinstance(v, float))


def test_resume_with_other_config_names_fields(uninterrupted, capsys):
    code = main([*TINY, *SAVES, "--out", str(uninterrupted), "--resume", "--set", "beta=7"])
    err = capsys.readouterr().err
    assert code == 2 and "methods.pail.hparams.beta" in err


def test_a_run_records_its_datasets_digest_and_resumes_only_on_that_build(uninterrupted, capsys):
    """``run_config.json`` holds ``demos_sha256``, the digest of the dataset's arrays (a card's
    ``arrays_sha256``); ``--resume`` on another build of the dataset is refused, and a run
    recorded before the field existed still resumes."""
    from experiments.demos import arrays_sha256, dataset_path, with_later_keys

    path = uninterrupted / "run_config.json"
    record = json.loads(path.read_text())
    with np.load(dataset_path("gridworld", "M")) as z:
        assert record["demos_sha256"] == arrays_sha256({k: z[k] for k in z.files})
    try:
        path.write_text(json.dumps({**record, "demos_sha256": "0" * 64}))
        assert main([*TINY, *SAVES, "--out", str(uninterrupted), "--resume"]) == 2
        assert "demos_sha256" in capsys.readouterr().err
    finally:
        path.write_text(json.dumps(record, indent=2) + "\n")
    older = {k: v for k, v in record.items() if k != "demos_sha256"}
    assert with_later_keys(older, record) == record and with_later_keys(record, older) == record


def test_a_resume_keeps_what_the_run_saves(uninterrupted, capsys):
    """``run_config.json`` records ``--save-actors``, ``--save-rewards`` and ``--replay-sample``
    (``outputs``): a ``--resume`` that drops or adds one is refused, naming it, since the later
    chunks would save otherwise than the earlier; a run recorded before ``outputs`` existed
    resumes as given."""
    from experiments.demos import with_later_keys

    record = json.loads((uninterrupted / "run_config.json").read_text())
    assert record["outputs"] == {"save_actors": True, "save_rewards": True, "replay_sample": 50}
    assert main([*TINY, "--out", str(uninterrupted), "--resume", "--save-actors"]) == 2
    err = capsys.readouterr().err
    assert "outputs.save_rewards" in err and "outputs.replay_sample" in err
    assert "outputs.save_actors" not in err and "methods" not in err
    older = {k: v for k, v in record.items() if k != "outputs"}
    assert with_later_keys(older, record) == record


@pytest.mark.parametrize(
    "cli, args, message",
    [
        ("run", ["--task", "gridworld", "--dataset", "H"], "valid datasets: M"),
        # a small run meets the preset's chunk: the error proposes one that fits
        ("run", ["--task", "gridworld", "--steps", "6000"], "iterations_per_chunk=200 (3 chunks)"),
        ("run", ["--task", "gridworld", "--set", "segment_length=200"], "longer than the episode"),
        ("run", ["--task", "gridworld", "--set", "beta=0"], "beta must be > 0"),
        ("run", ["--task", "gridworld", "--set", "beta=-1"], "beta must be > 0"),
        ("run", ["--task", "gridworld", "--set", "tau=2"], "tau must be in (0, 1], got 2"),
        ("run", ["--task", "gridworld", "--set", "pref_discount=0"], "pref_discount must be in"),
        ("run", ["--task", "gridworld", "--set", "pref_weight=-1"], "pref_weight must be >= 0"),
        ("run", ["--task", "gridworld", "--set", "sail_alpha=0"], "sail_alpha must be > 0"),
        ("run", ["--task", "gridworld", "--set", "bt_batch=0"], "bt_batch must be at least 1"),
        ("run", ["--task", "gridworld", "--set", "queries_initial=400000"], "trajectory pairs"),
        ("run", ["--task", "gridworld", "--set", "n_envs=7"], "n_envs=7 must be positive and"),
        ("run", ["--task", "gridworld", "--set", "colour=red"], "unknown field 'colour'"),
        ("run", ["--task", "gridworld", "--set", "n_envs=ten"], "'ten' is not a int"),
        ("run", ["--task", "gridworld", "--set", "disc_hidden=64,x"], "'64,x' is not a tuple"),
        ("run", ["--task", "gridworld", "--set", "beta=high"], "'high' is not a float"),
        ("run", ["--task", "gridworld", "--set", "auto_alpha=ture"], "'ture' is not a bool"),
        ("run", ["--task", "gridworld", "--set", "teacher.mistake_prob=2"], "in [0, 1], got 2"),
        ("run", ["--task", "gridworld", "--set", "teacher.colour=1"], "teacher.mistake_prob"),
        ("run", ["--task", "gridworld", "--wandb", "proj"], "needs the wandb package"),
        ("run", ["--task", "gridworld", "--demos", "/nonexistent.npz"], "does not exist"),
        (
            "run",
            ["--task", "gridworld", "--methods", "pebble", "--labeller", "oracle-host"],
            "PEBBLE's sessions",
        ),
        # experiments.experts checks --set like experiments.run, before any compile
        ("experts", ["--task", "ant", "--set", "colour=red"], "unknown field 'colour'"),
        ("experts", ["--task", "ant", "--set", "target_entropy_per_dim=x"], "'x' is not a float"),
        ("experts", ["--task", "ant", "--set", "n_envs=7"], "n_envs=7 must be positive"),
    ],
)
def test_bad_input_gives_one_sentence(cli, args, message, capsys, tmp_path):
    cli_main = {"run": main, "experts": experts.main}[cli]
    assert cli_main([*args, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and err.count("\n") == 1


def test_bad_demo_file_is_named(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    np.savez(
        bad,
        obs=np.zeros((600, 100, 3), np.float32),
        action=np.zeros((600, 100, 2)),
        oracle_reward=np.zeros((600, 100)),
        length=np.full(600, 100),
    )
    assert main(["--task", "gridworld", "--demos", str(bad), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "shape (600, 100, 4)" in err


def test_interrupt_flags_signals_and_restores_handlers():
    """``Interrupt`` (used by ``experiments.run`` and ``experiments.experts``) turns SIGTERM
    into a flag inside the context and puts the previous handler back on exit."""
    from pail_jax.runner import Interrupt

    before = signal.getsignal(signal.SIGTERM)
    with Interrupt() as interrupt:
        assert not interrupt
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.05)
        assert interrupt and interrupt.signum == signal.SIGTERM
    assert signal.getsignal(signal.SIGTERM) is before


def test_chunk_stops_checkpoint_where_a_run_stops(capsys):
    """``ChunkStops`` (run, sweep and experts): a checkpoint every ``every`` chunks and after
    the last; a signal or the wall budget stops the run after the chunk it came in, saved
    there; a signal after the last chunk still gives the signal's exit status."""
    from pail_jax.runner import ChunkStops, Interrupt, WallBudget

    class Saved:  # a Checkpointer's save/steps/directory
        directory = pathlib.Path("ck")

        def __init__(self):
            self.saved = []

        def save(self, step, state):
            self.saved.append(step)

        def steps(self):
            return self.saved

    ckpt, interrupt = Saved(), Interrupt()
    stops = ChunkStops(ckpt, 5, 2, interrupt, WallBudget(None, time.perf_counter()))
    for c in range(2):
        stops.after_chunk(c, None)
    assert ckpt.saved == [2] and not stops() and stops.exit_status() is None
    interrupt.signum = signal.SIGTERM  # comes during chunk 2
    stops.after_chunk(2, None)
    assert ckpt.saved == [2, 3] and stops()
    assert stops.exit_status() == 128 + signal.SIGTERM
    assert "checkpoint written to ck/3" in capsys.readouterr().err
    ckpt = Saved()  # --max-wall 0: stops after the first chunk, not after the last
    stops = ChunkStops(ckpt, 2, 5, Interrupt(), WallBudget(0, time.perf_counter()))
    stops.after_chunk(0, None)
    assert ckpt.saved == [1] and stops() and stops.exit_status() == 75
    ckpt = Saved()
    stops = ChunkStops(ckpt, 1, 5, Interrupt(), WallBudget(0, time.perf_counter()))
    stops.after_chunk(0, None)
    assert ckpt.saved == [1] and not stops() and stops.exit_status() is None
    stops.interrupt.signum = signal.SIGINT  # after the last chunk's decision
    assert stops.exit_status() == 128 + signal.SIGINT


def test_wall_budget_leaves_the_compile_out_of_a_chunk():
    """``--max-wall``'s estimate of the next chunk is the last chunk's duration less what it
    spent compiling (jax's monitoring events, ``runner.COMPILE_EVENTS``). 8 s spent of 10 s
    allowed: an 8 s first chunk would not fit again, unless 7.9 s of it was its compile; a
    real compile in the chunk adds to ``compile_seconds``; tracing does not count."""
    from pail_jax.runner import COMPILE_EVENTS, WallBudget, compile_seconds

    budget = WallBudget(10, time.perf_counter() - 8)
    jax.monitoring.record_event_duration_secs("/jax/core/compile/jaxpr_trace_duration", 7.9)
    budget.check(last=False)
    assert budget
    budget = WallBudget(10, time.perf_counter() - 8)
    for event in COMPILE_EVENTS:
        jax.monitoring.record_event_duration_secs(event, 3.95)
    budget.check(last=False)
    assert not budget
    budget.check(last=True)  # a last chunk never counts as stopped
    assert not budget
    before = compile_seconds()
    jax.jit(lambda x: x * 3 + 1)(np.arange(5.0)).block_until_ready()
    assert compile_seconds() > before


def test_set_parses_layer_sizes_and_flags():
    from pail_jax.config import apply_overrides
    from pail_jax.presets import expert_preset, gridworld_preset

    sets = ["disc_hidden=128,32", "scan_updates=false", "beta=7"]
    cfg, hp = apply_overrides(*gridworld_preset("pail"), sets)
    assert cfg.disc_hidden == (128, 32) and cfg.scan_updates is False and hp.beta == 7.0
    cfg, _ = apply_overrides(*expert_preset("ant"), ["target_entropy_per_dim=-0.25"])
    assert cfg.target_entropy_per_dim == -0.25
    assert expert_preset("ant")[0].target_entropy_per_dim == -1.0  # SAC's -A by default
    sets = ["teacher.mistake_prob=0.1", "teacher.rationality=1", "auto_alpha=YES", "beta=inf"]
    cfg, hp = apply_overrides(*gridworld_preset("pail"), sets)
    assert hp.teacher.mistake_prob == 0.1 and hp.teacher.rationality == 1.0
    assert cfg.auto_alpha is True and hp.beta == float("inf")
    assert apply_overrides(*gridworld_preset("pail"), ["auto_alpha=0"])[0].auto_alpha is False
    assert apply_overrides(*gridworld_preset("pail"), ["eval_points=2"])[0].eval_points == 2
    with pytest.raises(ValueError, match="is for benchmarks only"):
        apply_overrides(*gridworld_preset("pail"), ["eval_points=0"])


def test_max_wall_stops_checkpointed_and_resumes(uninterrupted, tmp_path, capsys):
    """``--max-wall 0``: every chunk would end past the limit, so the run stops after its first,
    checkpointed, with status 75; ``--resume`` then finishes it as if it had never stopped."""
    assert main([*TINY, "--out", str(tmp_path), "--max-wall", "0"]) == 75
    assert "--resume" in capsys.readouterr().err
    assert Checkpointer(tmp_path / "checkpoints" / "pail").steps() == [1]
    assert [r["chunk"] for r in _rows(tmp_path)] == [0, 0]
    assert not (tmp_path / "summary.json").exists()
    assert main([*TINY, "--out", str(tmp_path), "--resume"]) == 0
    assert _rows(tmp_path) == _rows(uninterrupted)
    assert main([*TINY, "--out", str(tmp_path), "--max-wall", "-1"]) == 2


def test_resume_without_checkpoints_starts_over_and_says_so(uninterrupted, tmp_path, capsys):
    """The records of a run stopped by ``--max-wall`` without its checkpoints (they stay on a
    lent machine that is gone): ``--resume`` says so in one line and runs it from step 0, to
    the same rows as a run never stopped."""
    assert main([*TINY, "--out", str(tmp_path), "--max-wall", "0"]) == 75
    shutil.rmtree(tmp_path / "checkpoints")
    capsys.readouterr()
    assert main([*TINY, "--out", str(tmp_path), "--resume"]) == 0
    err = capsys.readouterr().err
    assert "--resume found 2 rows" in err and "starts again from step 0" in err
    assert _rows(tmp_path) == _rows(uninterrupted)


def test_complete_run_without_its_last_rows_says_so(uninterrupted, tmp_path, capsys):
    """A finished run resumed with a ``metrics.jsonl`` that lacks the last chunk (as happened
    when a device call carried an older copy): status 4 and one sentence, no traceback."""
    import shutil

    out = tmp_path / "run"
    shutil.copytree(uninterrupted, out)
    rows = [r for r in _rows(out) if r["chunk"] < 3]
    (out / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert main([*TINY, *SAVES, "--out", str(out), "--resume"]) == 4
    err = capsys.readouterr().err
    assert "has no rows of pail's last chunk (3)" in err and "Traceback" not in err
