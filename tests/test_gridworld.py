import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
from envs.base import VecEnv
from envs.gridworld import GridWorld, GridWorldConfig


def test_registry():
    assert "gridworld" in envs.names()
    with pytest.raises(ValueError, match=r"valid tasks: .*gridworld"):
        envs.make("nope")


def test_reset_step_shapes_and_dynamics():
    env = GridWorld()
    s = jax.jit(env.reset)(jax.random.PRNGKey(0))
    assert s.obs.shape == (4,) and float(jnp.linalg.norm(s.obs[:2])) <= 0.2 + 1e-6
    s2 = jax.jit(env.step)(s, jnp.array([2.0, -1.0]))  # clipped to (1, -1) * max_step
    np.testing.assert_allclose(s2.obs[:2] - s.obs[:2], [0.05, -0.05], atol=1e-6)
    np.testing.assert_allclose(s2.obs[2:], s.obs[2:])
    assert int(s2.t) == 1 and float(s2.terminated) == 0.0


def test_reward_inside_and_outside():
    env = GridWorld()
    c = env.config
    target = jnp.array([0.5, 0.0])
    np.testing.assert_allclose(env.reward(jnp.array([0.2, 0.0]), target), c.d_max - 0.3, rtol=1e-6)
    np.testing.assert_allclose(
        env.reward(jnp.array([0.9, 0.0]), jnp.array([0.9, 0.0])), -c.penalty * c.d_max, rtol=1e-6
    )


def test_truncation_and_auto_reset():
    env = GridWorld(GridWorldConfig(episode_length=3))
    vec = VecEnv(env, 2)
    s = vec.reset(jax.random.PRNGKey(0))
    step = jax.jit(vec.step)
    for _ in range(3):
        s, out = step(s, jnp.zeros((2, 2)))
    np.testing.assert_array_equal(out.truncated, 1.0)
    np.testing.assert_array_equal(out.terminated, 0.0)
    np.testing.assert_array_equal(s.env.t, 0)  # reset in place


def test_metrics_definitions():
    env = GridWorld()
    s = env.reset(jax.random.PRNGKey(0))
    s = s.replace(
        internal=s.internal.replace(pos=jnp.array([0.75, 0.0]), target=jnp.array([0.85, 0.0]))
    )
    s = env.step(s, jnp.array([1.0, 0.0]))  # to 0.8: on the boundary, inside, 0.05 away
    assert float(s.metrics["arrived"]) == 1.0 and float(s.metrics["out"]) == 0.0
    s = env.step(s, jnp.array([1.0, 0.0]))  # 0.85: outside
    assert float(s.metrics["arrived"]) == 0.0 and float(s.metrics["out"]) == 1.0
    assert float(s.metrics["target_inside"]) == 0.0


def test_random_targets_sometimes_outside():
    env = GridWorld()
    states = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(0), 2000))
    frac = float(states.metrics["target_inside"].mean())
    assert frac == pytest.approx(0.8**2 / 0.9**2, abs=0.04)
    radius = jnp.linalg.norm(states.obs[:, 2:], axis=-1)
    assert float(radius.max()) <= 0.9 + 1e-6


def test_episode_metrics_by_hand():
    """4 episodes of 3 steps (the last step of episode 3 is padding): 2 arrive of 3 inside
    targets; episode 1 (inside target) is out for 1 step, episode 3 (outside target) for 2
    steps; its padded step, marked out, does not count."""
    env = GridWorld()
    f = lambda rows: jnp.asarray(rows, jnp.float32)
    metrics = {
        "arrived": f([[0, 1, 1], [0, 0, 0], [0, 0, 1], [0, 0, 0]]),
        "out": f([[0, 0, 0], [0, 1, 0], [0, 0, 0], [1, 1, 1]]),
        "target_inside": f([[1] * 3, [1] * 3, [1] * 3, [0] * 3]),
    }
    mask = f([[1, 1, 1], [1, 1, 1], [1, 1, 1], [1, 1, 0]])
    m = env.episode_metrics(metrics, jnp.ones((4, 3)), mask)
    np.testing.assert_allclose(m["arrival_rate"], 2 / 3, rtol=1e-6)
    np.testing.assert_allclose(m["out_rate"], 2 / 4)
    np.testing.assert_allclose(m["out_rate_target_outside"], 1 / 4)
    np.testing.assert_allclose(m["out_steps"], (1 + 2) / 2)
    np.testing.assert_allclose(m["return"], (3 + 3 + 3 + 2) / 4)
