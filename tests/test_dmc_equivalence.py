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


def test_settle_policy_reads_dm_control_observations_in_our_layout(tmp_path):
    """``dmc_settle``'s policy mode feeds dm_control's observation dict flat, in the suite's
    order (the layout the equivalence test above checks), and a snapshot with no expert record
    above it is refused with the reason."""
    import collections

    from experiments.dmc_settle import _flat_observation, snapshot_policy

    obs = collections.OrderedDict(b=np.array([[1.0, 2.0]]), a=np.array(3.0), c=np.arange(2))
    np.testing.assert_array_equal(_flat_observation(obs), [1.0, 2.0, 3.0, 0.0, 1.0])
    (tmp_path / "snapshots" / "000100").mkdir(parents=True)
    with pytest.raises(ValueError, match=r"no expert_config\.json or summary\.json"):
        snapshot_policy("quadruped_walk", tmp_path / "snapshots" / "000100")
