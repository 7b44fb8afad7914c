"""Soft actor-critic losses (Haarnoja et al., 2018b, arXiv:1812.05905).

Termination and truncation are separate signals: only a true termination stops bootstrapping.
A transition cut by the time limit is stored with ``terminated = 0`` and its real next state, so
its target bootstraps as usual.
"""

import jax
import jax.numpy as jnp


def sac_target(
    reward: jax.Array,
    terminated: jax.Array,
    next_q1: jax.Array,
    next_q2: jax.Array,
    next_log_prob: jax.Array,
    *,
    alpha: jax.Array | float,
    discount: jax.Array | float,
) -> jax.Array:
    """Soft Bellman target ``y = r + gamma (1 - term) (min Q'(s', a') - alpha log pi(a'|s'))``.

    Eq. 3 of arXiv:1812.05905 with clipped double-Q. All inputs are ``[B]``; ``next_q*`` come from
    the target critic at ``a' ~ pi(.|s')``. The result is wrapped in ``stop_gradient``.
    """
    soft_value = jnp.minimum(next_q1, next_q2) - alpha * next_log_prob
    target = reward + discount * (1.0 - terminated) * soft_value
    return jax.lax.stop_gradient(target)


def sac_critic_loss(q1: jax.Array, q2: jax.Array, target: jax.Array) -> jax.Array:
    """Twin-Q regression loss ``0.5 (Q1 - y)^2 + 0.5 (Q2 - y)^2`` per element.

    Eq. 5 of arXiv:1812.05905. ``q1, q2, target``: ``[B]``; returns ``[B]`` (caller reduces).
    """
    return 0.5 * (jnp.square(q1 - target) + jnp.square(q2 - target))


def sac_actor_loss(
    log_prob: jax.Array, q1: jax.Array, q2: jax.Array, *, alpha: jax.Array | float
) -> jax.Array:
    """Policy loss ``alpha log pi(a|s) - min(Q1, Q2)(s, a)`` per element, ``a ~ pi`` reparam.

    Eq. 7 of arXiv:1812.05905. Inputs ``[B]``; returns ``[B]``.
    """
    return alpha * log_prob - jnp.minimum(q1, q2)


def sac_alpha_loss(
    log_alpha: jax.Array, log_prob: jax.Array, *, target_entropy: float
) -> jax.Array:
    """Temperature loss ``-log_alpha (log pi(a|s) + target_entropy)`` per element.

    Eq. 18 of arXiv:1812.05905 written in ``log_alpha`` for positivity. ``log_prob``: ``[B]``, held
    constant (``stop_gradient``). Returns ``[B]``.
    """
    return -log_alpha * jax.lax.stop_gradient(log_prob + target_entropy)
