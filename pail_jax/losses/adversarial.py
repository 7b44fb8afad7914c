"""Discriminator losses for adversarial imitation (PAIL Eq. 7, GAIL, gradient penalty)."""

from collections.abc import Callable

import jax
import jax.numpy as jnp


def l2_penalty(params) -> jax.Array:
    """``0.5 * sum ||w||^2`` over every leaf of ``params`` (the weight-decay part of psi)."""
    leaves = jax.tree_util.tree_leaves(params)
    return 0.5 * sum(jnp.sum(jnp.square(x)) for x in leaves)


def mce_irl_discriminator_loss(
    agent_reward: jax.Array,
    demo_reward: jax.Array,
    *,
    params=None,
    weight_decay: float = 0.0,
) -> jax.Array:
    """Maximum-causal-entropy IRL reward loss, the discriminator side of Eq. 7 / Algorithm 1.

    ``E_{(s,a)~B}[r(s,a)] - E_{(s,a)~D_rho}[r(s,a)] + psi(r)``: the reward goes up on (reweighted)
    demonstrations and down on agent samples. psi is a weight decay on ``params`` (coefficient
    ``weight_decay``) plus the bounded output of the reward network (see ``networks``), which keeps
    the linear objective finite. The expert batch is already drawn by rho, so both means are plain.

    Args:
      agent_reward: ``[B]`` rewards of replay-buffer samples.
      demo_reward: ``[B_e]`` rewards of demonstration samples drawn by rho (Eq. 6).
      params: reward-network parameters, needed for a (possibly traced) ``weight_decay``.
    Returns: scalar loss.
    """
    loss = jnp.mean(agent_reward) - jnp.mean(demo_reward)
    if params is None:
        if not isinstance(weight_decay, int | float) or weight_decay != 0:
            raise ValueError("a weight_decay needs the reward network's params")
        return loss
    return loss + weight_decay * l2_penalty(params)


def gail_discriminator_loss(agent_logits: jax.Array, demo_logits: jax.Array) -> jax.Array:
    """GAIL logistic loss ``-log D(demo) - log(1 - D(agent))`` with ``D = sigmoid(logit)``.

    Ho & Ermon (2016), Eq. 17 written with logits for stability. ``agent_logits [B]``,
    ``demo_logits [B_e]``; returns a scalar. The matching policy reward is ``-log(1 - D)``, i.e.
    ``softplus(logit)``.
    """
    return jnp.mean(jax.nn.softplus(-demo_logits)) + jnp.mean(jax.nn.softplus(agent_logits))


def gradient_penalty(
    fn: Callable[[jax.Array], jax.Array],
    agent_x: jax.Array,
    demo_x: jax.Array,
    key: jax.Array,
    *,
    target: float = 1.0,
) -> jax.Array:
    """WGAN-GP style penalty ``E[(||grad_x f(x_hat)|| - target)^2]`` on random interpolates.

    Gulrajani et al. (2017), Eq. 3, as used by DAC (Kostrikov et al., 2019). ``fn`` maps one input
    ``[D]`` to a scalar; ``agent_x, demo_x``: ``[B, D]``. Returns a scalar.
    """
    eps = jax.random.uniform(key, (agent_x.shape[0], 1))
    x_hat = eps * agent_x + (1.0 - eps) * demo_x
    grads = jax.vmap(jax.grad(fn))(x_hat)
    norms = jnp.sqrt(jnp.sum(jnp.square(grads), axis=-1) + 1e-12)
    return jnp.mean(jnp.square(norms - target))
