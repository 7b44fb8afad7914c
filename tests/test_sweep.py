"""``experiments.sweep``: bad input, and a tiny GridWorld sweep over beta (2 lanes in one
program) stopped by ``--max-wall`` and resumed, against the same sweep straight through."""

import json

import numpy as np

from experiments import sweep
from experiments.sweep import main
from pail_jax.metrics import read_jsonl
from tests.conftest import share_compiles

TINY = [
    "--field", "beta", "--values", "0.5,20", "--seeds", "0,1", "--no-progress",
    "--set", "total_env_steps=1000", "--set", "iterations_per_chunk=50",
    "--set", "warmup_env_steps=500", "--set", "aug_every_env_steps=500", "--set", "n_demos=20",
    "--set", "queries_initial=10", "--set", "queries_per_round=5", "--set", "n_eval_envs=10",
    "--set", "bt_max_epochs=2", "--set", "replay_capacity=1000", "--set", "actor_hidden=16,16",
    "--set", "critic_hidden=16,16", "--set", "disc_hidden=16,16", "--set", "reward_hidden=16,16",
]  # fmt: skip


def test_sweep_rejects_untraced_field(capsys):
    assert main(["--field", "n_envs", "--values", "1,2"]) == 2
    assert "not a traced hyperparameter" in capsys.readouterr().err


def test_sweep_needs_a_seed_per_value(capsys):
    assert main(["--field", "beta", "--values", "1,2", "--seeds", "0"]) == 2
    assert "one seed per value" in capsys.readouterr().err


def test_sweep_refuses_a_value_the_field_cannot_take(capsys):
    assert main(["--field", "beta", "--values", "1,0"]) == 2
    assert "beta must be > 0" in capsys.readouterr().err


def test_a_sweep_stopped_and_resumed_repeats_the_straight_one(tmp_path, monkeypatch, capsys):
    """Stopped after its first of 2 chunks (``--max-wall 0``, exit 75, checkpointed) and
    continued with ``--resume``: the same rows, bitwise, as the sweep straight through, one
    program for both; each lane has its own value (the weights differ) and a TensorBoard
    folder; the summary holds each lane's last evaluations; a fresh sweep into the folder and
    a changed one with ``--resume`` are refused."""
    _, _, jitted = share_compiles(monkeypatch, sweep)
    full, cut = tmp_path / "full", tmp_path / "cut"
    assert main([*TINY, "--out", str(full)]) == 0
    assert main([*TINY, "--out", str(cut), "--max-wall", "0"]) == 75
    assert "--max-wall 0 s: checkpoint written to" in capsys.readouterr().err
    assert not (cut / "summary.json").exists()
    assert main([*TINY, "--out", str(cut), "--resume"]) == 0
    assert len(jitted) == 1 and next(iter(jitted.values()))[1]._cache_size() == 1
    rows = read_jsonl(cut / "metrics.jsonl")
    assert rows == read_jsonl(full / "metrics.jsonl")
    assert [(r["chunk"], r["lane"], r["beta"], r["seed"]) for r in rows] == [
        (0, 0, 0.5, 0), (0, 1, 20.0, 1), (1, 0, 0.5, 0), (1, 1, 20.0, 1)
    ]  # fmt: skip
    assert {"eval/arrival_rate", "train/critic_loss", "pref/weight_entropy"} <= set(rows[0])
    assert rows[2]["pref/weight_entropy"] != rows[3]["pref/weight_entropy"]
    summary = json.loads((cut / "summary.json").read_text())
    assert [i["chunks"] for i in summary["invocations"]] == [{"pail": [0, 0]}, {"pail": [1, 1]}]
    for lane, final in enumerate(summary["final"]):
        last = [r for r in rows if r["lane"] == lane]
        assert final["beta"] == last[-1]["beta"] and final["seed"] == last[-1]["seed"]
        assert final["eval/return"] == last[-1]["eval/return"]
        mean = np.mean([r["eval/return"] for r in last])
        np.testing.assert_allclose(final["eval/return_last3"], mean)
    assert sorted(p.name for p in (cut / "tensorboard").iterdir()) == [
        "beta=0.5-seed0", "beta=20-seed1"
    ]  # fmt: skip
    capsys.readouterr()
    assert main([*TINY, "--out", str(cut)]) == 2
    assert "holds another run" in capsys.readouterr().err
    assert main([*TINY, "--out", str(cut), "--resume", "--set", "sac_batch=64"]) == 2
    assert "config.sac_batch" in capsys.readouterr().err
