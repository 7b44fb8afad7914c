"""Discriminator losses for adversarial imitation (PAIL Eq. 7, GAIL, gradient penalty) and
SAIL's adaptively selected demonstration weights."""

import math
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
    demo_weight: jax.Array | None = None,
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
      demo_weight: ``[B_e]`` per-sample weights of the demonstration term (SAIL's ``w``;
        ``None`` = 1), treated as constants.
    Returns: scalar loss.
    """
    if demo_weight is not None:
        demo_reward = jax.lax.stop_gradient(demo_weight) * demo_reward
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


def sail_threshold(
    rewards: jax.Array,
    valid: jax.Array,
    t: jax.Array,
    *,
    t0: jax.Array | float,
    horizon: jax.Array | float,
    power: jax.Array | float = 3.0,
) -> jax.Array:
    """SAIL's selection threshold (Wang, Xu and Du, IJCAI 2021; ``core/irl.py``):
    ``k(t) = k_mid - ((t - t0) / T)^n (k_mid - k_min)`` with ``k_mid`` the lower median and
    ``k_min`` the minimum of the reward over every valid demonstration pair.

    ``rewards, valid``: ``[N]`` (flattened demonstration steps and their mask); ``t`` the env
    step; ``t0`` the warm-up (weights are 1 before it, ``sail_weights``), ``horizon`` T and
    ``power`` n. Returns a scalar (``k_mid`` before ``t0``)."""
    n_valid = jnp.sum(valid)
    ordered = jnp.sort(jnp.where(valid, rewards, jnp.inf))
    k_mid = ordered[jnp.maximum((n_valid - 1) // 2, 0)]  # torch.median: the lower median
    k_min = ordered[0]
    frac = jnp.clip((t - t0) / horizon, 0.0, 1.0)
    return k_mid - frac**power * (k_mid - k_min)


def sail_weights(
    rewards: jax.Array,
    threshold: jax.Array,
    t: jax.Array,
    *,
    t0: jax.Array | float,
    mode: str = "soft",
    alpha: jax.Array | float = math.e,
) -> jax.Array:
    """SAIL's per-pair demonstration weights for ``rewards [B]`` at ``threshold`` k:
    ``"hard"``: ``1[r >= k]``; ``"soft"``: ``1 / (1 + alpha^(k - r))``; all 1 before ``t0``.
    Returns ``[B]`` (no gradient flows through them)."""
    if mode == "hard":
        w = (rewards >= threshold).astype(jnp.float32)
    elif mode == "soft":
        w = 1.0 / (1.0 + jnp.power(alpha, threshold - rewards))
    else:
        raise ValueError(f"SAIL weights are 'soft' or 'hard', got {mode!r}")
    return jax.lax.stop_gradient(jnp.where(t < t0, 1.0, w))


def airl_shaped_reward(
    g: jax.Array,
    h: jax.Array,
    h_next: jax.Array,
    terminated: jax.Array,
    *,
    discount: float,
) -> jax.Array:
    """AIRL's state-only ``f(s, s') = g(s) + gamma h(s') - h(s)`` (Fu, Luo and Levine 2018,
    Eq. 4 with a state-only reward), with no ``h(s')`` after a termination. All ``[B]``."""
    return g + discount * (1.0 - terminated) * h_next - h


def airl_discriminator_loss(
    agent_f: jax.Array, agent_log_pi: jax.Array, demo_f: jax.Array, demo_log_pi: jax.Array
) -> jax.Array:
    """AIRL's discriminator ``D = exp f / (exp f + pi(a|s))``, i.e. the logistic loss of GAIL on
    the logit ``f - log pi`` (``gail_discriminator_loss``). ``agent_*``: ``[B]``, ``demo_*``:
    ``[B_e]``; ``log_pi`` is the current policy's, treated as a constant. Returns a scalar."""
    sg = jax.lax.stop_gradient
    return gail_discriminator_loss(agent_f - sg(agent_log_pi), demo_f - sg(demo_log_pi))
