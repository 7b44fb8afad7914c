"""Every registered MJX task: jit reset/step, shapes, random steps without NaN, termination vs
truncation (GridWorld has its own tests). The episodes are cut to ``EPISODE`` steps (a task's
is 1 000): the same code truncates them, in a quarter of the steps (CI time)."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
from envs.base import VecEnv

N = 2
EPISODE = 150  # the time limit here
STEPS = 250  # one truncation per env where nothing terminates
TASKS = [*envs.MUJOCO_TASKS, *envs.DMC_TASKS]
# brax's tasks with an unhealthy termination (halfcheetah never terminates).
TERMINATING = {"hopper", "walker2d", "ant", "humanoid"}


@functools.cache
def random_run(name: str):
    env = envs.make(name)
    assert env.episode_length == 1000
    env.episode_length = EPISODE
    env.reset_pool = 4  # fewer start states than a run's 256: CI time (cheetah settles 200 steps)
    vec = VecEnv(env, N)

    @jax.jit  # with the suite's XLA flags (tests/conftest.py)
    def run(key):
        state = vec.reset(key)

        def body(s, k):
            a = jax.random.uniform(k, (N, env.action_size), minval=-1.0, maxval=1.0)
            t = s.env.t
            s, out = vec.step(s, a)
            return s, (out.next_obs, out.reward, out.terminated, out.truncated, t)

        return state, jax.lax.scan(body, state, jax.random.split(key, STEPS))[1]

    return env, run(jax.random.PRNGKey(0))


@pytest.mark.parametrize("name", TASKS)
def test_shapes_and_finite(name):
    env, (state, (obs, reward, terminated, truncated, _t)) = random_run(name)
    assert state.env.obs.shape == (N, env.obs_size)
    assert state.env.obs.dtype == jnp.float32
    assert obs.shape == (STEPS, N, env.obs_size)
    assert reward.shape == terminated.shape == truncated.shape == (STEPS, N)
    assert np.all(np.isfinite(np.asarray(obs))), f"{name}: non-finite observation"
    assert np.all(np.isfinite(np.asarray(reward))), f"{name}: non-finite reward"


@pytest.mark.parametrize("name", TASKS)
def test_termination_and_truncation(name):
    env, (_, (_, _, terminated, truncated, t)) = random_run(name)
    terminated, truncated, t = map(np.asarray, (terminated, truncated, t))
    assert not np.any((terminated > 0) & (truncated > 0)), "a step both terminated and truncated"
    # truncation happens exactly at the time limit (t counts steps before this one)
    np.testing.assert_array_equal(truncated > 0, (t + 1 == env.episode_length) & (terminated == 0))
    if name in TERMINATING:
        assert terminated.sum() > 0, f"{name}: random actions never ended an episode"
    else:
        assert terminated.sum() == 0
        assert truncated[EPISODE - 1].all() and truncated.sum() == N


def test_registry_errors():
    with pytest.raises(ValueError, match="valid tasks"):
        envs.make("hoper")
    assert set(TASKS) <= set(envs.names())
