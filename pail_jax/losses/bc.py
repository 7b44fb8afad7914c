"""Behaviour cloning under a tanh-squashed Gaussian policy (used by BC-PEBBLE)."""

import jax
import jax.numpy as jnp


def tanh_gaussian_log_prob_pre_tanh(u: jax.Array, mean: jax.Array, log_std: jax.Array) -> jax.Array:
    """``log pi(a|s)`` of ``a = tanh(u)``, ``u ~ N(mean, exp(log_std)^2)``, from the pre-tanh
    ``u``, summed over actions: ``log N(u) - sum log(1 - tanh(u)^2)``, the log-determinant
    written stably as ``2 (log 2 - u - softplus(-2u))``. ``u, mean, log_std``: ``[..., A]``;
    returns ``[...]``. The SAC sampler and ``tanh_gaussian_log_prob`` both use it."""
    log_prob = jnp.sum(
        -0.5 * jnp.square((u - mean) * jnp.exp(-log_std)) - log_std - 0.5 * jnp.log(2 * jnp.pi),
        axis=-1,
    )
    return log_prob - jnp.sum(2.0 * (jnp.log(2.0) - u - jax.nn.softplus(-2.0 * u)), axis=-1)


def tanh_gaussian_log_prob(
    mean: jax.Array, log_std: jax.Array, action: jax.Array, *, eps: float = 1e-6
) -> jax.Array:
    """``log pi(a|s)`` of a given action ``a = tanh(u)`` (``u = atanh(a)``), summed over actions.

    ``a`` is clipped to ``(-1 + eps, 1 - eps)`` so demonstrations on the action bound stay
    finite. ``mean, log_std, action``: ``[..., A]``; returns ``[...]``.
    """
    u = jnp.arctanh(jnp.clip(action, -1.0 + eps, 1.0 - eps))
    return tanh_gaussian_log_prob_pre_tanh(u, mean, log_std)


def bc_loss(
    mean: jax.Array, log_std: jax.Array, action: jax.Array, mask: jax.Array | None = None
) -> jax.Array:
    """Negative log-likelihood of demonstrated actions, averaged over valid samples.

    ``mean, log_std, action``: ``[B, A]``; ``mask``: ``[B]`` (padding of trajectory stores).
    Returns a scalar.
    """
    nll = -tanh_gaussian_log_prob(mean, log_std, action)
    if mask is None:
        return jnp.mean(nll)
    return jnp.sum(nll * mask) / jnp.maximum(jnp.sum(mask), 1.0)
