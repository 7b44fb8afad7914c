"""The shipped GridWorld dataset 'M' and the loader's checks."""

import json
import pathlib

import numpy as np
import pytest

from envs.gridworld import GridWorld
from experiments.demos import DemoFileError, dataset_path, load_demos


def _load(path, **kw):
    return load_demos(path, obs_size=4, action_size=2, max_len=100, **kw)


def test_shipped_gridworld_dataset_matches_its_card():
    env = GridWorld()
    demos = _load(dataset_path("gridworld", "M"))
    card = json.loads(dataset_path("gridworld", "M").with_suffix(".json").read_text())
    assert demos.obs.shape == (600, 100, 4) and card["n_trajectories"] == 600
    pos, target = demos.obs[..., :2], demos.obs[:, 0, 2:]
    # Every trajectory stays inside the boundary (positions after each step included).
    next_pos = pos + env.config.max_step * np.clip(demos.action, -1, 1)
    assert np.linalg.norm(next_pos, axis=-1).max() <= env.config.radius
    inside = np.linalg.norm(target, axis=-1) <= env.config.radius
    dist = np.linalg.norm(next_pos - target[:, None], axis=-1)
    arrived = (dist <= env.config.arrive_radius).any(axis=1)
    rate = arrived[inside].mean()
    assert 0.55 <= rate <= 0.62
    assert rate == pytest.approx(card["arrival_rate"], abs=1e-6)
    # Stored oracle rewards are the env's rewards of those steps.
    np.testing.assert_allclose(
        demos.oracle_reward, env.reward(next_pos, target[:, None]), rtol=1e-4, atol=1e-4
    )


def test_loader_rejects_bad_files(tmp_path):
    good = {
        "obs": np.zeros((3, 100, 4), np.float32),
        "action": np.zeros((3, 100, 2), np.float32),
        "oracle_reward": np.zeros((3, 100), np.float32),
        "length": np.full(3, 100, np.int32),
    }
    cases = {
        "missing": ({k: v for k, v in good.items() if k != "action"}, "lacks the field"),
        "nan": ({**good, "obs": np.full((3, 100, 4), np.nan, np.float32)}, "NaN"),
        "dtype": ({**good, "obs": good["obs"].astype(np.int32)}, "floating point"),
        "obs_size": ({**good, "obs": np.zeros((3, 100, 5), np.float32)}, r"shape \(3, 100, 4\)"),
        "length": ({**good, "length": np.full(3, 101, np.int32)}, r"in \[1, 100\]"),
    }
    for name, (arrays, match) in cases.items():
        path = tmp_path / f"{name}.npz"
        np.savez(path, **arrays)
        with pytest.raises(DemoFileError, match=match):
            _load(path)
    path = tmp_path / "good.npz"
    np.savez(path, **good)
    assert _load(path, n=2).obs.shape == (2, 100, 4)
    with pytest.raises(DemoFileError, match="fewer than the 5"):
        _load(path, n=5)
    with pytest.raises(DemoFileError, match="does not exist"):
        _load(tmp_path / "absent.npz")


def test_ship_snapshots_keeps_every_kth_and_the_default_source_follows(tmp_path, monkeypatch):
    """``make_demos --ship-every``: the snapshot subset, the summary, the default source dir."""
    from experiments import demos, make_demos

    src = tmp_path / "experts" / "humanoid"
    for step in range(60_000, 660_000, 60_000):  # 10 fake snapshots
        (src / "snapshots" / f"{step:09d}").mkdir(parents=True)
        (src / "snapshots" / f"{step:09d}" / "params").write_text(str(step))
    (src / "summary.json").write_text('{"best_eval_return": 1.0}')
    monkeypatch.setattr(demos, "SHIPPED_EXPERTS", tmp_path / "data" / "experts")
    monkeypatch.chdir(tmp_path)
    assert make_demos.default_expert_dir("humanoid") == pathlib.Path("experts/humanoid")
    kept = make_demos.ship_snapshots(src, demos.shipped_expert_dir("humanoid"), 3)
    assert kept == [180_000, 360_000, 540_000]
    dst = tmp_path / "data" / "experts" / "humanoid"
    assert sorted(p.name for p in (dst / "snapshots").iterdir()) == [f"{s:09d}" for s in kept]
    assert (dst / "snapshots" / "000360000" / "params").read_text() == "360000"
    assert json.loads((dst / "summary.json").read_text()) == {"best_eval_return": 1.0}
    # Once shipped, the shipped subset is what `make demos` rebuilds from.
    assert make_demos.default_expert_dir("humanoid") == dst
    # Shipping again replaces the subset; bad K are refused with one sentence.
    assert make_demos.ship_snapshots(src, dst, 5) == [300_000, 600_000]
    assert len(list((dst / "snapshots").iterdir())) == 2
    for every, words in ((0, "at least 1"), (11, "fewer than")):
        with pytest.raises(ValueError, match=words):
            make_demos.ship_snapshots(src, dst, every)
    # The missing-dataset message names the rebuild, or the expert run where nothing is shipped.
    monkeypatch.setattr(demos, "DATA_DIR", tmp_path / "data")
    assert "make demos TASK=humanoid" in demos.missing_dataset_message("humanoid", "M")
    assert "make experts TASK=ant" in demos.missing_dataset_message("ant", "M")
    assert "make demos TASK=gridworld" in demos.missing_dataset_message("gridworld", "M")


def test_card_episodes_repeat_the_cards_build(tmp_path, monkeypatch):
    """A rebuild from shipped snapshots takes its episodes per snapshot from the task's cards
    (all of them must agree); without cards there is no count to take."""
    from experiments import make_demos

    monkeypatch.setattr(make_demos, "DATA_DIR", tmp_path)
    assert make_demos.card_episodes("ant") is None
    for name in ("L", "M", "H"):
        (tmp_path / f"ant_{name}.json").write_text('{"episodes_per_snapshot": 32}')
    (tmp_path / "hopper_M.json").write_text('{"episodes_per_snapshot": 16}')
    assert make_demos.card_episodes("ant") == 32
    (tmp_path / "ant_H.json").write_text('{"episodes_per_snapshot": 16}')
    with pytest.raises(ValueError, match="disagree"):
        make_demos.card_episodes("ant")


def test_arrays_sha256_sees_values_dtypes_and_names():
    from experiments.demos import arrays_sha256

    a = {"obs": np.arange(6, dtype=np.float32).reshape(2, 3), "length": np.array([1, 2])}
    base = arrays_sha256(a)
    assert base == arrays_sha256({k: v.copy() for k, v in reversed(a.items())})
    assert base != arrays_sha256({**a, "obs": a["obs"] + 1e-3})
    assert base != arrays_sha256({**a, "obs": a["obs"].astype(np.float64)})
    assert base != arrays_sha256({**a, "obs": a["obs"].reshape(3, 2)})
    assert base != arrays_sha256({"observation": a["obs"], "length": a["length"]})


def test_loader_reads_poses_where_the_env_stores_them(tmp_path):
    """``pose [N, L, P]`` is read for an env with ``pose_size`` P (quadruped's root), checked like
    the other fields, and ``None`` where the file has none: the labelling page then refuses."""
    from types import SimpleNamespace

    from pail_jax.labelling.labellers import check_demo_poses

    good = {
        "obs": np.zeros((3, 100, 4), np.float32),
        "action": np.zeros((3, 100, 2), np.float32),
        "oracle_reward": np.zeros((3, 100), np.float32),
        "length": np.full(3, 100, np.int32),
    }
    path = tmp_path / "posed.npz"
    np.savez(path, **good, pose=np.ones((3, 100, 7), np.float32))
    assert _load(path, pose_size=7).pose.shape == (3, 100, 7)
    assert _load(path).pose is None  # an env without poses ignores them
    np.savez(path, **good, pose=np.ones((3, 100, 6), np.float32))
    with pytest.raises(DemoFileError, match=r"pose must have shape \(3, 100, 7\)"):
        _load(path, pose_size=7)
    np.savez(path, **good)
    demos = _load(path, pose_size=7)
    assert demos.pose is None
    env = SimpleNamespace(name="quadruped_walk", pose_size=7)
    with pytest.raises(ValueError, match=r"has no poses.*make demos TASK=quadruped_walk"):
        check_demo_poses(env, demos, path)
    check_demo_poses(SimpleNamespace(name="hopper"), demos, path)  # hopper stores none


def test_a_rebuild_that_differs_from_its_card_is_named(tmp_path):
    """``make demos`` from shipped snapshots warns, in one sentence with the Demo values before
    and after, when the rebuilt arrays differ from the card already there."""
    import json

    from experiments.make_demos import rebuild_warning

    card = {"arrays_sha256": "a" * 64, "demo_avg_first10": 0.5, "demo_best_first10": 0.8}
    path = tmp_path / "ant_M.json"
    assert rebuild_warning(path, card) is None  # no card yet
    path.write_text(json.dumps(card))
    assert rebuild_warning(path, dict(card)) is None
    got = rebuild_warning(path, {**card, "arrays_sha256": "b" * 64, "demo_best_first10": 0.7})
    assert "ant_M differs from its card" in got and "0.500/0.800 -> 0.500/0.700" in got
