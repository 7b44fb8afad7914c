"""``rollout(copies=C)``: C policies side by side on the same episodes, as one batch."""

import jax
import jax.numpy as jnp
import numpy as np

from pail_jax.rollout import rollout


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
