"""SSRR's losses (Chen, Paleja and Gombolay, CoRL 2020; ``CORE-Robotics-Lab/SSRR``): the
noise-performance sigmoid and the snippet-return regression of its reward."""

import jax
import jax.numpy as jnp


def noise_sigmoid(params: jax.Array, noise: jax.Array) -> jax.Array:
    """``y = c / (1 + exp(-k (noise - x0))) + y0`` with ``params = [x0, y0, c, k]``; SSRR's
    model of the (normalised) return of a policy run with action noise ``noise``, ``[...]``."""
    x0, y0, c, k = params[0], params[1], params[2], params[3]
    return c / (1.0 + jnp.exp(-k * (noise - x0))) + y0


def snippet_target(
    performance: jax.Array, length: jax.Array, horizon: int, *, scale: float = 10.0
) -> jax.Array:
    """The regression target of a snippet: ``scale * y_hat * length / horizon``, the fitted
    performance ``y_hat`` of its rollout's noise spread over its share of an episode of
    ``horizon`` steps (``Datasets/NoiseDataset.py``). ``[...]``."""
    return scale * performance * length.astype(jnp.float32) / horizon


def snippet_regression_loss(
    rewards: jax.Array, mask: jax.Array, target: jax.Array, params, *, l2: float = 0.1
) -> jax.Array:
    """``mean_B (sum_t r(s_t) - target)^2 + l2 * sum ||W||^2`` (SSRR's reward loss, one net).

    ``rewards, mask``: ``[B, T]`` per-step rewards of the snippets and their valid steps;
    ``target``: ``[B]``; ``params``: the net's parameters (every leaf in the penalty).
    Returns a scalar."""
    pred = jnp.sum(rewards * mask, axis=-1)
    penalty = sum(jnp.sum(jnp.square(w)) for w in jax.tree_util.tree_leaves(params))
    return jnp.mean(jnp.square(pred - target)) + l2 * penalty
