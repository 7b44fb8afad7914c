"""``experiments.experts`` stopped and resumed: the same metrics, episodes and snapshots as a
run straight through, for one seed and for two vmapped (tiny hopper experts, in process).

Apart from ``test_resume.py`` so that pytest-xdist's ``--dist loadfile`` can run this long test
(hopper's MJX programs) beside that file's GridWorld runs.
"""

import dataclasses
import json

import jax
import numpy as np
import pytest

from experiments import experts, make_demos
from pail_jax.checkpoint import Checkpointer
from pail_jax.metrics import read_jsonl
from tests.conftest import share_compiles

EXPERT = [
    "--task", "hopper", "--steps", "64", "--chunk", "4", "--set", "n_envs=8",
    "--set", "warmup_env_steps=32", "--set", "n_policy_updates=1", "--set", "actor_hidden=16,16",
    "--set", "critic_hidden=16,16", "--set", "sac_batch=16", "--set", "disc_batch=16",
    "--set", "replay_capacity=256",
    "--set", "n_eval_envs=2", "--no-progress",
]  # fmt: skip


def test_expert_resume_repeats_the_uninterrupted_run(tmp_path, capsys, monkeypatch):
    """An expert run stopped after its first of 2 chunks (``--max-wall 0``) and continued with
    ``--resume`` writes the same metrics, episodes and snapshots as one run straight through
    (CPU, bitwise), compiling its chunk once (a restored MJX state has uncommitted stand-ins
    for zero-size arrays, which made the resumed first chunk compile a second program);
    ``--resume`` refuses a changed configuration or a folder without a run, runs a finished
    expert on to a larger ``--steps`` exactly as a run started with it, and leaves a finished
    run as it is when there is nothing left to train."""
    # The runs share one environment, one trainer per configuration and one set of jitted
    # functions per program; the chunk's compile cache then holds one program only if the
    # restored state is laid out like a fresh one. The ``--steps 96`` runs differ from the
    # others only in the run's length, which an expert's chunk does not read (its lowered
    # program is the 64-step one's but for function names), so they run the 64-step program:
    # one compile less.
    program = lambda cfg: dataclasses.replace(cfg, total_env_steps=0, aug_every_env_steps=0)
    _, trainers, jitted = share_compiles(monkeypatch, experts, program)
    full, cut = tmp_path / "full", tmp_path / "cut"
    assert experts.main([*EXPERT, "--out", str(full)]) == 0
    assert experts.main([*EXPERT, "--out", str(cut), "--max-wall", "0"]) == 75
    first = json.loads((cut / "summary.json").read_text())
    assert first["stopped_by"] == "max_wall" and first["env_steps_done"] == 32
    assert Checkpointer(cut / experts.CHECKPOINTS).steps() == [1]
    assert experts.main([*EXPERT, "--out", str(cut), "--resume"]) == 0
    assert len(trainers) == 1 and len(jitted) == 1
    assert next(iter(jitted.values()))[1]._cache_size() == 1
    summary = json.loads((cut / "summary.json").read_text())
    assert summary["completed"] and summary["stopped_by"] is None
    assert [i["chunks"] for i in summary["invocations"]] == [[0, 1], [1, 2]]
    for name in ("metrics.jsonl", "episodes.jsonl"):
        assert (cut / name).read_text() == (full / name).read_text(), name
    like = experts.load_actor(full / experts.SNAPSHOTS / "000000064", None)
    again = experts.load_actor(cut / experts.SNAPSHOTS / "000000064", None)
    assert jax.tree_util.tree_all(jax.tree_util.tree_map(np.array_equal, like, again))
    # ``--seeds 2``, stopped after its first chunk and resumed: seed 0 in ``two/seed0`` is the
    # one-seed run (its episodes bitwise; the vmapped program sums the chunk's losses, and under
    # the suite's XLA flags the evaluation's rewards, in another order, so the metrics agree to
    # float precision), seed 1 is another run, the top summary names the best.
    two = tmp_path / "two"
    assert experts.main([*EXPERT, "--seeds", "2", "--out", str(two), "--max-wall", "0"]) == 75
    assert experts.main([*EXPERT, "--seeds", "2", "--out", str(two), "--resume"]) == 0
    assert sorted(p.name for p in two.iterdir()) == [
        experts.CHECKPOINTS, experts.CONFIG, "seed0", "seed1", "summary.json"
    ]  # fmt: skip
    assert (two / "seed0" / "episodes.jsonl").read_text() == (full / "episodes.jsonl").read_text()
    rows = [read_jsonl(d / "metrics.jsonl") for d in (full, two / "seed0", two / "seed1")]
    for one_seed, seed0, seed1 in zip(*rows, strict=True):
        assert seed0["eval/return"] != seed1["eval/return"]
        assert seed1["seed"] == 1
        for k, v in one_seed.items():
            assert np.isclose(seed0[k], v, rtol=1e-5, equal_nan=True), k
    again = experts.load_actor(two / "seed0" / experts.SNAPSHOTS / "000000064", None)
    # to float precision, not bitwise: on the install locked on 2026-12-16 one kernel of the
    # two-seed program differs from the one-seed program's in its last bits (a vmapped
    # reduction order; the code of before that day shows the same on that install)
    for a, b in zip(jax.tree_util.tree_leaves(like), jax.tree_util.tree_leaves(again), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-7)
    top = json.loads((two / "summary.json").read_text())
    best = max(top["seeds"], key=lambda r: r["best_eval_return"])
    assert top["best_seed"] == best["seed"] and top["best_dir"] == str(two / f"seed{best['seed']}")
    seed1 = json.loads((two / "seed1" / "summary.json").read_text())
    assert seed1["seed"] == 1 and [i["chunks"] for i in seed1["invocations"]] == [[0, 1], [1, 2]]
    assert f"--experts {top['best_dir']}" in make_demos.several_seeds_hint(two)
    assert make_demos.several_seeds_hint(full) == ""
    capsys.readouterr()
    assert experts.main([*EXPERT, "--out", str(two)]) == 2  # a fresh run into a run's folder
    assert "holds another run" in capsys.readouterr().err
    assert experts.main([*EXPERT, "--out", str(two), "--overwrite"]) == 0  # afresh: moved aside
    assert not list(two.glob("seed*")) and make_demos.several_seeds_hint(two) == ""
    (aside,) = tmp_path.glob("two.old-*")
    assert sorted(p.name for p in aside.glob("seed*")) == ["seed0", "seed1"]
    assert (two / "metrics.jsonl").read_text() == (full / "metrics.jsonl").read_text()
    capsys.readouterr()
    changed = [*EXPERT, "--set", "sac_batch=32", "--out", str(cut), "--resume"]
    assert experts.main(changed) == 2
    assert "config.sac_batch (stored 16, given 32)" in capsys.readouterr().err
    assert experts.main([*EXPERT, "--out", str(tmp_path / "none"), "--resume"]) == 2
    assert "no expert run" in capsys.readouterr().err
    # A finished expert run on to 3 chunks by ``--resume --steps 96`` = 3 chunks from the start.
    longer, straight = [*EXPERT, "--steps", "96"], tmp_path / "straight"
    assert experts.main([*longer, "--out", str(straight)]) == 0
    assert experts.main([*longer, "--out", str(full), "--resume"]) == 0
    summary = json.loads((full / "summary.json").read_text())
    assert summary["completed"] and summary["env_steps_done"] == 96
    assert [i["chunks"] for i in summary["invocations"]] == [[0, 2], [2, 3]]
    for name in ("metrics.jsonl", "episodes.jsonl"):
        assert (full / name).read_text() == (straight / name).read_text(), name
    capsys.readouterr()
    before = {p.name: p.read_bytes() for p in full.iterdir() if p.is_file()}
    assert experts.main([*longer, "--out", str(full), "--resume"]) == 0  # finished: a no-op
    assert "nothing to train" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in full.iterdir() if p.is_file()} == before
    assert experts.main([*EXPERT, "--out", str(full), "--resume"]) == 2
    assert "config.total_env_steps (stored 96, given 64)" in capsys.readouterr().err
    # every run went through one jitted chunk: one program for one seed, one for two
    assert len(jitted) == 1 and next(iter(jitted.values()))[1]._cache_size() == 2


@pytest.mark.parametrize(
    "flag, value, message",
    [
        ("--seeds", "0", "--seeds must be at least 1, got 0"),
        ("--steps", "0", "--steps must be at least 1, got 0"),
        ("--seed", "-1", "--seed must be >= 0, got -1"),
    ],
)
def test_experts_refuse_bad_counts_and_seeds_before_compiling(
    flag, value, message, tmp_path, capsys
):
    assert experts.main(["--task", "hopper", flag, value, "--out", str(tmp_path / "x")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
