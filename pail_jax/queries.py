"""Segment-pair query samplers over a trajectory store: uniform, disagreement, entropy.

A segment has length H. Its start is uniform in ``[0, max(length - H, 0)]``; a trajectory shorter
than H gives a segment whose tail is masked, never padded with invented reward.
"""

from collections.abc import Callable

import jax
import jax.numpy as jnp

from pail_jax.buffers.preference import SegmentPair
from pail_jax.buffers.trajectory import TrajectoryStoreState, sample_index
from pail_jax.losses.preference import bt_probability, ensemble_disagreement, segment_return

# (params, obs [..., O], action [..., A]) -> per-member rewards [N, ...]
EnsembleFn = Callable[[object, jax.Array, jax.Array], jax.Array]


def sample_segments(
    store: TrajectoryStoreState,
    key: jax.Array,
    n: int,
    segment_length: int,
    pool: jax.Array | None = None,
) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array, jax.Array | None]:
    """``n`` segments from valid trajectories (uniform over trajectories, then over starts).

    ``pool [C]`` (bool, optional) narrows the trajectories to the valid ones it marks; where it
    marks none, all valid trajectories are used.
    Returns ``(obs [n, H, O], action [n, H, A], oracle_reward [n, H], mask [n, H], pose)``,
    ``pose [n, H, P]`` where the store keeps poses (``TrajectoryBatch.pose``), else ``None``.
    """
    k_traj, k_start = jax.random.split(key)
    weights = store.valid.astype(jnp.float32)
    if pool is not None:
        narrowed = weights * pool.astype(jnp.float32)
        weights = jnp.where(jnp.any(narrowed > 0), narrowed, weights)
    traj = sample_index(k_traj, weights, (n,))
    length = store.trajs.length[traj]
    max_start = jnp.maximum(length - segment_length, 0)
    start = jnp.floor(jax.random.uniform(k_start, (n,)) * (max_start + 1)).astype(jnp.int32)
    start = jnp.minimum(start, max_start)

    def cut(x, i, s):
        return jax.lax.dynamic_slice_in_dim(x[i], s, segment_length, axis=0)

    obs = jax.vmap(cut, (None, 0, 0))(store.trajs.obs, traj, start)
    action = jax.vmap(cut, (None, 0, 0))(store.trajs.action, traj, start)
    oracle = jax.vmap(cut, (None, 0, 0))(store.trajs.oracle_reward, traj, start)
    poses = store.trajs.pose
    pose = None if poses is None else jax.vmap(cut, (None, 0, 0))(poses, traj, start)
    mask = (jnp.arange(segment_length)[None] < (length - start)[:, None]).astype(jnp.float32)
    return obs, action, oracle, mask, pose


def sample_pairs(
    store: TrajectoryStoreState,
    key: jax.Array,
    n: int,
    segment_length: int,
    first_pool: jax.Array | None = None,
) -> tuple[SegmentPair, jax.Array, jax.Array]:
    """``n`` uniform segment pairs, the first segment of each from ``first_pool [C]`` where it
    marks a valid trajectory (see ``sample_segments``). Returns ``(pairs, oracle0 [n, H],
    oracle1 [n, H])``; the pairs' labels are zero until the teacher fills them."""
    k0, k1 = jax.random.split(key)
    o0, a0, r0, m0, p0 = sample_segments(store, k0, n, segment_length, first_pool)
    o1, a1, r1, m1, p1 = sample_segments(store, k1, n, segment_length)
    pairs = SegmentPair(o0, a0, m0, o1, a1, m1, jnp.zeros((n,), jnp.float32), p0, p1)
    return pairs, r0, r1


def pair_member_returns(
    ensemble_fn: EnsembleFn, params, pairs: SegmentPair
) -> tuple[jax.Array, jax.Array]:
    """``([N_members, n], [N_members, n])``: each member's masked return of both segments."""
    ret0 = segment_return(ensemble_fn(params, pairs.obs0, pairs.action0), pairs.mask0)
    ret1 = segment_return(ensemble_fn(params, pairs.obs1, pairs.action1), pairs.mask1)
    return ret0, ret1


def pair_member_probabilities(ensemble_fn: EnsembleFn, params, pairs: SegmentPair) -> jax.Array:
    """``[N_members, n]`` Bradley-Terry ``P[sigma^0 < sigma^1]`` under each member (Eq. 3)."""
    return bt_probability(*pair_member_returns(ensemble_fn, params, pairs))


def _take(pairs: SegmentPair, r0: jax.Array, r1: jax.Array, idx: jax.Array):
    pick = lambda x: x[idx]
    return jax.tree_util.tree_map(pick, pairs), r0[idx], r1[idx]


def disagreement_scores(ensemble_fn: EnsembleFn, params, pairs: SegmentPair) -> jax.Array:
    """Std over members of ``P[sigma^0 < sigma^1]`` per pair, ``[n]`` (disagreement)."""
    return ensemble_disagreement(*pair_member_returns(ensemble_fn, params, pairs))


def entropy_scores(ensemble_fn: EnsembleFn, params, pairs: SegmentPair) -> jax.Array:
    """Binary entropy of the ensemble-mean ``P[sigma^0 < sigma^1]`` per pair, ``[n]``."""
    p = jnp.clip(jnp.mean(pair_member_probabilities(ensemble_fn, params, pairs), 0), 1e-6, 1 - 1e-6)
    return -(p * jnp.log(p) + (1.0 - p) * jnp.log(1.0 - p))


def select_queries(
    store: TrajectoryStoreState,
    key: jax.Array,
    *,
    n: int,
    segment_length: int,
    sampler: str,
    ensemble_fn: EnsembleFn | None = None,
    params=None,
    n_candidates: int | None = None,
    first_pool: jax.Array | None = None,
) -> tuple[SegmentPair, jax.Array, jax.Array]:
    """Pick ``n`` segment pairs to query.

    ``sampler``: ``"uniform"``; ``"disagreement"`` or ``"entropy"``, which draw ``n_candidates``
    uniform pairs and keep the ``n`` of highest score under the ensemble (Lee et al. 2021a).
    ``first_pool [C]`` (optional) draws every pair's first segment from the trajectories it
    marks (e.g. the augmented ones), the second from all of them.
    Returns ``(pairs [n], oracle0 [n, H], oracle1 [n, H])``.
    """
    if sampler == "uniform":
        return sample_pairs(store, key, n, segment_length, first_pool)
    scorers = {"disagreement": disagreement_scores, "entropy": entropy_scores}
    if sampler not in scorers:
        raise ValueError(f"unknown query sampler {sampler!r}; choose from uniform, {list(scorers)}")
    if n_candidates is None or n_candidates < n:
        raise ValueError(f"{sampler} sampling needs n_candidates >= n, got {n_candidates} < {n}")
    pairs, r0, r1 = sample_pairs(store, key, n_candidates, segment_length, first_pool)
    scores = scorers[sampler](ensemble_fn, params, pairs)
    _, idx = jax.lax.top_k(scores, n)
    return _take(pairs, r0, r1, idx)
