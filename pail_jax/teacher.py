"""Scripted teachers: the oracle and the B-Pref variants (Lee et al. 2021b, Section 3.3).

A teacher is a pure function ``(key, oracle rewards of both segments, masks, params) -> labels``
and runs inside the jitted train step. Labels follow ``losses.preference``: the probability that
segment 1 is preferred. Order of operations as in B-Pref: skip, myopic returns, rational or
stochastic choice, mistake flip, equal.
"""

import flax.struct
import jax
import jax.numpy as jnp


@flax.struct.dataclass
class TeacherParams:
    """Traced teacher parameters; the defaults give the oracle (perfectly rational) teacher.

    rationality: B-Pref's ``beta``. Finite and > 0: stochastic,
      ``P[1 preferred] = sigmoid(beta (R1 - R0))``; ``inf`` (or <= 0): deterministic.
    myopic_gamma: step ``t`` of a segment with ``l`` valid steps weighs ``gamma^(l - 1 - t)``.
    mistake_prob: probability of flipping a hard label.
    skip_threshold: a query is skipped (label invalid) when both segment returns are below it.
    equal_threshold: ``|R1 - R0| < threshold`` gives the label 0.5.
    """

    rationality: jax.Array | float = float("inf")
    myopic_gamma: jax.Array | float = 1.0
    mistake_prob: jax.Array | float = 0.0
    skip_threshold: jax.Array | float = -float("inf")
    equal_threshold: jax.Array | float = 0.0


def teacher_labels(
    key: jax.Array,
    rewards0: jax.Array,
    rewards1: jax.Array,
    mask0: jax.Array,
    mask1: jax.Array,
    params: TeacherParams,
) -> tuple[jax.Array, jax.Array]:
    """Label segment pairs from their oracle rewards.

    Args:
      rewards0, rewards1: ``[B, H]`` oracle rewards of the two segments.
      mask0, mask1: ``[B, H]`` valid-step masks (early termination leaves the tail masked).
    Returns: ``(label [B] float32 in {0, 0.5, 1}, answered [B] bool)``; ``answered`` is False
      for skipped queries.
    """
    k_stoch, k_mistake = jax.random.split(key)
    r0, r1 = rewards0 * mask0, rewards1 * mask1
    ret0, ret1 = jnp.sum(r0, -1), jnp.sum(r1, -1)
    answered = jnp.maximum(ret0, ret1) >= params.skip_threshold

    def myopic(r, mask):
        n_valid = jnp.sum(mask, -1, keepdims=True)
        power = jnp.maximum(n_valid - 1 - jnp.arange(r.shape[-1]), 0)
        return jnp.sum(r * jnp.power(params.myopic_gamma, power), -1)

    m0, m1 = myopic(r0, mask0), myopic(r1, mask1)
    beta = params.rationality
    stochastic = jnp.isfinite(beta) & (beta > 0)
    p1 = jax.nn.sigmoid(jnp.where(stochastic, beta, 1.0) * (m1 - m0))
    drawn = jax.random.bernoulli(k_stoch, p1).astype(jnp.float32)
    rational = (m1 > m0).astype(jnp.float32)
    label = jnp.where(stochastic, drawn, rational)
    flip = jax.random.bernoulli(k_mistake, params.mistake_prob, label.shape)
    label = jnp.where(flip, 1.0 - label, label)
    label = jnp.where(jnp.abs(ret1 - ret0) < params.equal_threshold, 0.5, label)
    return label, answered


def segment_margin(trajs, segment_length: int) -> jax.Array:
    """The scale of B-Pref's relative thresholds: the mean oracle return per step of ``trajs``
    (a ``TrajectoryBatch``, ``[N, L]``) times the segment length. B-Pref takes the agent's mean
    training return per step (rising as it learns); ours is the initial demonstrations', fixed
    for the run, so the thresholds stay traced constants."""
    steps = jnp.sum(trajs.step_mask())
    return jnp.sum(trajs.oracle_reward * trajs.step_mask()) / jnp.maximum(steps, 1) * segment_length


def bpref_teacher(name: str, margin: float | jax.Array) -> TeacherParams:
    """B-Pref's named teacher ``name`` (``pail_jax.tasks.TEACHERS``) with the values of its
    experiments: ``oracle`` (rational), ``stoc`` (beta = 1), ``mistake`` (10 % of hard labels
    flipped), ``skip`` (a query is skipped when both segment returns are below 0.1 of
    ``margin``), ``equal`` (0.5 when the returns differ by less than 0.1 of ``margin``) and
    ``myopic`` (gamma = 0.9). ``margin``: ``segment_margin`` of the run's demonstrations."""
    table = {
        "oracle": {},
        "stoc": {"rationality": 1.0},
        "mistake": {"mistake_prob": 0.1},
        "skip": {"skip_threshold": 0.1 * margin},
        "equal": {"equal_threshold": 0.1 * margin},
        "myopic": {"myopic_gamma": 0.9},
    }
    if name not in table:
        raise ValueError(f"unknown teacher {name!r}; valid teachers: {', '.join(table)}")
    return TeacherParams(**table[name])
