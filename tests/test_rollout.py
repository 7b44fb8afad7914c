"""``rollout(copies=C)``: C policies side by side on the same episodes, as one batch."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs.base import VecEnv
from pail_jax.rollout import rollout, start_keys


def test_copies_run_the_same_episodes_side_by_side(tiny_env):
    """Copy c of ``rollout(..., n, copies=C)`` (envs ``c * n .. c * n + n - 1``) is the plain
    ``rollout(..., n)`` of copy c's policy: the same initial states and action keys."""
    n, scales = 4, jnp.array([1.0, -0.5, 0.25])
    w = jax.random.normal(jax.random.PRNGKey(1), (tiny_env.obs_size, 2))
    policy = lambda scale: lambda obs, k: jnp.tanh(obs @ w) * scale + 0.1 * jax.random.normal(k)

    def side_by_side(obs, k):  # the copy of each env from its position in the batch
        return policy(jnp.repeat(scales, n)[:, None])(obs, k)

    key = jax.random.PRNGKey(3)
    both, metrics = rollout(tiny_env, side_by_side, key, n, copies=len(scales))
    assert both.obs.shape[0] == len(scales) * n
    for c, scale in enumerate(scales):
        alone, alone_metrics = rollout(tiny_env, policy(scale), key, n)
        part = lambda x, c=c: x[c * n : (c + 1) * n]
        leaves = jax.tree_util.tree_leaves
        for a, b in zip(leaves(alone), leaves(both), strict=True):
            np.testing.assert_allclose(part(b), a, rtol=1e-6, atol=1e-6)
        for k in alone_metrics:
            np.testing.assert_allclose(part(metrics[k]), alone_metrics[k], rtol=1e-6, atol=1e-6)
    assert not np.allclose(both.action[:n], both.action[n : 2 * n])  # the copies differ


def test_given_start_states_are_the_episodes_it_would_reset(tiny_env):
    """``rollout(..., start=...)`` with the states of ``start_keys`` (as a run's init keeps
    them, from the collecting envs' one vmapped reset: ``VecEnv.reset_with``) runs the episodes
    it resets itself, with the same action keys; ``reset_with``'s envs are ``reset``'s."""
    n, key = 4, jax.random.PRNGKey(5)
    policy = lambda obs, k: jax.random.uniform(k, (obs.shape[0], 2), minval=-1.0, maxval=1.0)
    vec = VecEnv(tiny_env, 3)
    envs, start = vec.reset_with(jax.random.PRNGKey(7), start_keys(key, n))
    leaves = jax.tree_util.tree_leaves
    for a, b in zip(leaves(envs), leaves(vec.reset(jax.random.PRNGKey(7))), strict=True):
        np.testing.assert_array_equal(a, b)
    given, reset_here = (
        rollout(tiny_env, policy, key, n, start=start),
        rollout(tiny_env, policy, key, n),
    )
    for a, b in zip(leaves(given), leaves(reset_here), strict=True):
        np.testing.assert_array_equal(a, b)


def test_policy_stats_average_the_visited_steps_only():
    """``eval_actor.policy_stats``: a narrow Gaussian at mean 0 (tanh is about the identity
    there) has the Gaussian's entropy; the steps after an episode ended are left out."""
    import math
    from types import SimpleNamespace

    from experiments.eval_actor import policy_stats

    sigma, a = 0.01, 3
    # obs[..., 0] = 1 on the visited steps, 0 after: the policy there is another one
    obs = jnp.zeros((64, 100, 2)).at[:, :60, 0].set(1.0)
    mask = (jnp.arange(100) < 60).astype(jnp.float32)[None].repeat(64, axis=0)

    def apply(params, o):
        visited = o[..., :1]
        mean = jnp.where(visited > 0, 0.0, 2.0) * jnp.ones((*o.shape[:-1], a))
        log_std = jnp.where(visited > 0, math.log(sigma), 0.0) * jnp.ones((*o.shape[:-1], a))
        return mean, log_std

    s = policy_stats(SimpleNamespace(apply=apply), None, obs, mask, jax.random.PRNGKey(0))
    assert float(s["abs_mean_action"]) == 0.0
    assert float(s["std"]) == pytest.approx(sigma, rel=1e-5)
    gaussian = a * (0.5 * math.log(2 * math.pi * math.e) + math.log(sigma))
    assert float(s["entropy"]) == pytest.approx(gaussian, abs=0.05)
