"""The shipped GridWorld dataset 'M' and the loader's checks."""

import json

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
