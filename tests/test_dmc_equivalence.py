"""Our jax.numpy rewards and observations equal dm_control's own tasks on the same states."""

import functools

import jax
import numpy as np
import pytest
from dm_control import suite
from dm_control.utils import rewards as dm_rewards
from mujoco import mjx

from envs.dmc import SPECS, DMCTask, suite_task, tolerance

# Sensors computed by the constraint solver (quadruped's accelerometer/gyro "imu" and toe
# force/torque) agree to float32 solver precision, relative to the reading's scale.
SOLVER_KEYS = {"imu", "force_torque"}


@functools.cache
def task(name):
    t = DMCTask(name)
    return t, jax.jit(lambda d: t.observe(mjx.forward(t.model, d)))


def random_states(physics, rng, n):
    """Limited joints in range, unlimited ones perturbed, random velocities/acts/controls;
    quadruped gets a random orientation and heights from free fall to ground contact."""
    m = physics.model
    for i in range(n):
        qpos = m.qpos0 + 0.3 * rng.standard_normal(m.nq)
        lo, hi = m.jnt_range.T
        for j in range(m.njnt):
            if m.jnt_limited[j]:
                qpos[m.jnt_qposadr[j]] = rng.uniform(lo[j], hi[j])
        if m.nq == 23:  # quadruped: free root
            q = rng.standard_normal(4)
            qpos[3:7] = q / np.linalg.norm(q)
            qpos[2] = [1.5, 0.3, 0.2, 0.1, 0.6, 0.25][i % 6]
        yield qpos, rng.standard_normal(m.nv), rng.uniform(-1, 1, m.na), rng.uniform(-1, 1, m.nu)


@pytest.mark.parametrize("name", list(SPECS))
def test_reward_and_observation_match_dm_control(name):
    ours, observe = task(name)
    env = suite.load(*suite_task(name), task_kwargs={"random": 0})
    env.reset()
    physics = env.physics
    rng = np.random.default_rng(1)
    for qpos, qvel, act, ctrl in random_states(physics, rng, 6):
        physics.data.qpos[:], physics.data.qvel[:] = qpos, qvel
        physics.data.act[:], physics.data.ctrl[:] = act, ctrl
        physics.forward()
        ref_obs = env.task.get_observation(physics)
        ref_reward = env.task.get_reward(physics)
        obs, reward = observe(mjx.put_data(physics.model._model, physics.data._data))
        assert abs(float(reward) - ref_reward) < 1e-4
        obs, i = np.asarray(obs), 0
        for key, value in ref_obs.items():
            value = np.asarray(value, np.float64).ravel()
            got = obs[i : i + value.size]
            i += value.size
            scale = 1.0 + np.abs(value).max()
            tol = 2e-3 if key in SOLVER_KEYS else 1e-5
            assert np.abs(got - value).max() / scale < tol, (name, key)
        assert i == obs.size == ours.obs_size


@pytest.mark.parametrize(
    "sigmoid",
    [
        "gaussian",
        "hyperbolic",
        "long_tail",
        "reciprocal",
        "cosine",
        "linear",
        "quadratic",
        "tanh_squared",
    ],
)
def test_tolerance_matches_dm_control(sigmoid):
    x = np.linspace(-3, 4, 141)
    for bounds, margin, vam in [
        ((0.0, 1.0), 0.5, 0.1),
        ((1.0, np.inf), 2.0, 0.3),
        ((0.5, 0.5), 0.0, 0.1),
    ]:
        ref = dm_rewards.tolerance(
            x, bounds=bounds, margin=margin, sigmoid=sigmoid, value_at_margin=vam
        )
        got = tolerance(x, bounds=bounds, margin=margin, sigmoid=sigmoid, value_at_margin=vam)
        np.testing.assert_allclose(np.asarray(got), ref, atol=1e-6)


def test_settle_upright_is_mujocos_torso_zz():
    """``dmc_settle.upright`` (from the root quaternion) is MuJoCo's ``xmat[2, 2]``."""
    import mujoco

    from experiments.dmc_settle import upright

    rng = np.random.default_rng(0)
    qpos = np.zeros((5, 7))
    q = rng.standard_normal((5, 4))
    qpos[:, 3:7] = q / np.linalg.norm(q, axis=1, keepdims=True)
    for row in qpos:
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, row[3:7])
        assert abs(upright(row) - mat[8]) < 1e-12


def test_settle_policy_reads_dm_control_observations_in_our_layout():
    """``dmc_settle``'s policy mode feeds dm_control's observation dict flat, in the suite's
    order (the layout the equivalence test above checks)."""
    import collections

    from experiments.dmc_settle import _flat_observation

    obs = collections.OrderedDict(b=np.array([[1.0, 2.0]]), a=np.array(3.0), c=np.arange(2))
    np.testing.assert_array_equal(_flat_observation(obs), [1.0, 2.0, 3.0, 0.0, 1.0])


def test_an_expert_folder_gives_its_best_snapshot_and_its_config(tmp_path):
    """``experts.best_snapshot``: a snapshot as given, else an expert folder's best evaluation
    (one seed, or the best of several vmapped); ``expert_config_of`` reads the record above it;
    anything else is refused with the reason."""
    import json

    from experiments.experts import best_snapshot, expert_config_of

    def snap(folder, steps):
        path = folder / "snapshots" / f"{steps:09d}"
        path.mkdir(parents=True)
        (path / "_CHECKPOINT_METADATA").write_text("{}")
        return path

    one = tmp_path / "one"
    best = snap(one, 200)
    snap(one, 400)
    (one / "summary.json").write_text(
        json.dumps({"best_eval_env_steps": 200, "config": {"actor_hidden": [8]}})
    )
    assert best_snapshot(one) == best and best_snapshot(best) == best
    assert expert_config_of(best) == {"actor_hidden": [8]}

    four = tmp_path / "four"
    seeds = [{"dir": f"experts/x/seed{i}", "best_eval_env_steps": 100 * (i + 1)} for i in (0, 1)]
    summary = {"best_dir": "experts/x/seed1", "seeds": seeds}  # as written, from the repo root
    four.mkdir()
    (four / "summary.json").write_text(json.dumps(summary))
    (four / "expert_config.json").write_text(json.dumps({"config": {"obs_norm": True}}))
    best = snap(four / "seed1", 200)
    assert best_snapshot(four) == best and expert_config_of(best) == {"obs_norm": True}

    with pytest.raises(ValueError, match="neither an actor snapshot nor an expert folder"):
        best_snapshot(tmp_path / "none")
    (one / "summary.json").write_text(json.dumps({"best_eval_env_steps": 600}))
    with pytest.raises(ValueError, match=r"snapshot .*000000600 is not here"):
        best_snapshot(one)
    with pytest.raises(ValueError, match=r"no expert_config\.json or summary\.json"):
        expert_config_of(one / "snapshots" / "000000400")
