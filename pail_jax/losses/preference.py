"""Bradley-Terry preference losses over masked segments (PAIL Eq. 3-4; Christiano et al., 2017).

Label convention (as in B-Pref): ``label`` is the probability that segment 1 is the preferred one.
``label = 1`` is the paper's ``y = 0`` (sigma^0 < sigma^1), ``label = 0`` is ``y = 1``, and
``label = 0.5`` is the "equally preferable" answer of the B-Pref teacher.
"""

import jax
import jax.numpy as jnp


def segment_return(rewards: jax.Array, mask: jax.Array) -> jax.Array:
    """Sum of per-step rewards over the valid steps of a segment.

    ``rewards, mask``: ``[..., H]``; masked steps (beyond an early termination) add nothing.
    Returns ``[...]``.
    """
    return jnp.sum(rewards * mask, axis=-1)


def bt_probability(return0: jax.Array, return1: jax.Array) -> jax.Array:
    """Eq. 3: ``P[sigma^0 < sigma^1] = exp R1 / (exp R0 + exp R1) = sigmoid(R1 - R0)``."""
    return jax.nn.sigmoid(return1 - return0)


def bt_loss(
    rewards0: jax.Array,
    rewards1: jax.Array,
    mask0: jax.Array,
    mask1: jax.Array,
    label: jax.Array,
) -> jax.Array:
    """Cross-entropy of the Bradley-Terry model against (soft) labels, per pair (Eq. 4).

    Args:
      rewards0, rewards1: ``[B, H]`` predicted per-step rewards of the two segments.
      mask0, mask1: ``[B, H]`` valid-step masks.
      label: ``[B]`` probability that segment 1 is preferred (0, 1, or 0.5 for "equal").
    Returns: ``[B]`` ``-(label log P[0<1] + (1 - label) log P[1<0])``.
    """
    logit = segment_return(rewards1, mask1) - segment_return(rewards0, mask0)
    return label * jax.nn.softplus(-logit) + (1.0 - label) * jax.nn.softplus(logit)


def ensemble_disagreement(return0: jax.Array, return1: jax.Array) -> jax.Array:
    """Std over ensemble members of ``P[sigma^0 < sigma^1]`` (disagreement, Lee et al. 2021a).

    ``return0, return1``: ``[N_members, B]`` segment returns per member. Returns ``[B]``.
    """
    return jnp.std(bt_probability(return0, return1), axis=0)


def discriminator_preference_loss(
    logits0: jax.Array,
    logits1: jax.Array,
    mask0: jax.Array,
    mask1: jax.Array,
    label: jax.Array,
    valid: jax.Array,
) -> jax.Array:
    """AILP's preference term (Taranovic et al., ICLR 2023): the Bradley-Terry cross-entropy of
    Eq. 4 with the discriminator's per-step logit phi(s, a) ~ log p_D / p_pi as the reward, i.e.
    ``E_R[BT(sum_t phi(sigma^0_t), sum_t phi(sigma^1_t); y)]`` over answered pairs.

    ``logits0, logits1, mask0, mask1``: ``[B, H]``; ``label``: ``[B]`` P[segment 1 preferred];
    ``valid``: ``[B]`` which pairs count (answered queries). Returns the mean over valid pairs
    (0 when none is valid).
    """
    per = bt_loss(logits0, logits1, mask0, mask1, label)
    w = valid.astype(per.dtype)
    return jnp.sum(per * w) / jnp.maximum(jnp.sum(w), 1.0)
