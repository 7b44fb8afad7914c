"""Preference returns, the softmax reweighting of Eq. 6 and the augmentation draw of Eq. 10."""

import jax
import jax.numpy as jnp


def discounted_return(
    rewards: jax.Array, mask: jax.Array, *, discount: jax.Array | float
) -> jax.Array:
    """``sum_t gamma^t r_t`` over the valid steps of padded trajectories (Section 4.1, r^p(tau)).

    ``rewards, mask``: ``[..., L]``. Returns ``[...]``.
    """
    t = jnp.arange(rewards.shape[-1])
    return jnp.sum(rewards * mask * jnp.power(discount, t), axis=-1)


def softmax_weights(returns: jax.Array, valid: jax.Array, beta: jax.Array | float) -> jax.Array:
    """Eq. 6: ``rho(tau) = exp(r^p(tau) / beta) / Z`` over the valid trajectories.

    The closed-form maximiser of Eq. 5. Computed with the max subtracted, so large returns or a
    small beta never overflow. ``beta = inf`` gives uniform weights (MCE-IRL); invalid entries get
    weight 0. ``returns, valid``: ``[N]``; returns ``[N]`` summing to 1 (when any entry is valid).
    """
    logits = jnp.where(jnp.isinf(beta), 0.0, returns / beta)
    logits = jnp.where(valid, logits, -jnp.inf)
    return jax.nn.softmax(logits)


def augmentation_draw(
    key: jax.Array,
    returns: jax.Array,
    valid: jax.Array,
    beta_aug: jax.Array | float,
    *,
    m: int,
) -> jax.Array:
    """Eq. 10: draw ``m`` distinct trajectories with probability ``softmax(r^p / beta_aug)``.

    Sampling without replacement uses the Gumbel-top-k trick: ``argtop_m(r^p / beta_aug + G)``.
    ``beta_aug = 0`` is the limit the paper uses (Appendix D.5): the ``m`` best by preference
    return, deterministically. ``returns, valid``: ``[M]``. Returns ``[m]`` int32 indices; invalid
    entries are picked only when fewer than ``m`` are valid (callers mask them out).
    """
    gumbel = jax.random.gumbel(key, returns.shape)
    safe_beta = jnp.where(beta_aug > 0, beta_aug, 1.0)
    scores = jnp.where(beta_aug > 0, returns / safe_beta + gumbel, returns)
    scores = jnp.where(valid, scores, -jnp.inf)
    _, idx = jax.lax.top_k(scores, m)
    return idx.astype(jnp.int32)
