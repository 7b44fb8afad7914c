"""Behaviour cloning under a tanh-squashed Gaussian policy (used by BC-PEBBLE)."""

import jax
import jax.numpy as jnp

_LOG_SQRT_2PI = 0.5 * jnp.log(2.0 * jnp.pi)


def tanh_gaussian_log_prob(
    mean: jax.Array, log_std: jax.Array, action: jax.Array, *, eps: float = 1e-6
) -> jax.Array:
    """``log pi(a|s)`` of ``a = tanh(u)``, ``u ~ N(mean, exp(log_std)^2)``, summed over actions.

    ``log N(u) - sum log(1 - tanh(u)^2)`` with ``u = atanh(a)``; ``a`` is clipped to
    ``(-1 + eps, 1 - eps)`` so demonstrations on the action bound stay finite.
    ``mean, log_std, action``: ``[..., A]``; returns ``[...]``.
    """
    a = jnp.clip(action, -1.0 + eps, 1.0 - eps)
    u = jnp.arctanh(a)
    z = (u - mean) * jnp.exp(-log_std)
    gauss = -0.5 * jnp.square(z) - log_std - _LOG_SQRT_2PI
    log_det = jnp.log(1.0 - jnp.square(a) + eps)
    return jnp.sum(gauss - log_det, axis=-1)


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
