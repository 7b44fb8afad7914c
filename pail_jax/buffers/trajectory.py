"""Padded trajectory store: the demonstration set D^d (initial + augmented) and the ring of
recent trajectories that augmentation draws from (Section 4.3).

Trajectories are padded to ``max_len`` and carry their ``length``; ``valid`` marks filled slots.
Steps at or beyond ``length`` are zeros and always masked.
"""

import math
from collections.abc import Callable
from typing import NamedTuple

import flax.struct
import jax
import jax.numpy as jnp


@flax.struct.dataclass
class TrajectoryBatch:
    """``[N, L, ...]`` padded trajectories with ``length [N]`` (int32).

    ``pose [N, L, P]``, for an env with ``pose_size`` P > 0 (``envs.base.pose_size``), holds the
    simulator coordinates its observation leaves out, which only the labelling page's clips read
    (quadruped_walk's root position and quaternion); ``None`` otherwise, so that the other tasks'
    states and programs are as they were.
    """

    obs: jax.Array
    action: jax.Array
    oracle_reward: jax.Array
    length: jax.Array
    pose: jax.Array | None = None

    def step_mask(self) -> jax.Array:
        """``[N, L]`` float mask of the valid steps."""
        return (jnp.arange(self.obs.shape[1]) < self.length[:, None]).astype(jnp.float32)


@flax.struct.dataclass
class TrajectoryStoreState:
    trajs: TrajectoryBatch  # [capacity, L, ...]
    valid: jax.Array  # [capacity] bool
    ptr: jax.Array  # int32 scalar, next write slot
    count: jax.Array  # int32 scalar, total trajectories ever written


# Up to this many categories, and this many comparisons in all, ``sample_index`` compares each
# draw with every CDF entry in one fused kernel; above, a binary search (a loop of log2 N trips,
# each its own kernels and copies: the discriminator update's only loop in the GPU census of
# 2026-12-24, docs/benchmarks.md).
COMPARE_ALL_MAX_CATEGORIES = 2048
COMPARE_ALL_MAX_COMPARISONS = 1 << 24


def searchsorted_method(n_categories: int, n_draws: int) -> str:
    """``jnp.searchsorted``'s method for ``n_draws`` lookups in a CDF of ``n_categories``."""
    small = n_categories <= COMPARE_ALL_MAX_CATEGORIES
    few = n_categories * n_draws <= COMPARE_ALL_MAX_COMPARISONS
    return "compare_all" if small and few else "scan"


def sample_index(key: jax.Array, weights: jax.Array, shape: tuple[int, ...]) -> jax.Array:
    """Draw indices ``i`` with probability ``weights[i] / sum(weights)`` (``weights >= 0``).

    ``weights``: ``[N]``; returns int32 of ``shape``. Inverse-CDF sampling: ``n`` uniforms
    looked up in the ``[N]`` CDF (``jax.random.categorical`` draws a Gumbel variate per
    category and sample, which dominated the train step on CPU). The lookup compares against
    every entry for small ``N`` and searches for large (``searchsorted_method``); both give
    the same index.
    """
    cdf = jnp.cumsum(weights)
    u = jax.random.uniform(key, shape) * cdf[-1]
    method = searchsorted_method(weights.shape[0], math.prod(shape))
    idx = jnp.searchsorted(cdf, u, side="right", method=method)
    return jnp.minimum(idx, weights.shape[0] - 1).astype(jnp.int32)


class TrajectoryStore(NamedTuple):
    init: Callable[[], TrajectoryStoreState]
    add: Callable[[TrajectoryStoreState, TrajectoryBatch, jax.Array], TrajectoryStoreState]
    sample_steps: Callable[..., tuple[jax.Array, jax.Array]]
    capacity: int
    max_len: int
    sample_transitions: Callable[..., tuple[jax.Array, jax.Array, jax.Array]]


def make_trajectory_store(
    capacity: int, max_len: int, obs_size: int, action_size: int, pose_size: int = 0
) -> TrajectoryStore:
    """A fixed-capacity ring of padded trajectories (with ``pose`` where ``pose_size > 0``).
    Sizes are checked here, once."""
    if capacity <= 0 or max_len <= 0:
        raise ValueError(
            f"trajectory store needs capacity > 0 and max_len > 0, got {capacity}, {max_len}"
        )

    def init() -> TrajectoryStoreState:
        trajs = TrajectoryBatch(
            obs=jnp.zeros((capacity, max_len, obs_size), jnp.float32),
            action=jnp.zeros((capacity, max_len, action_size), jnp.float32),
            oracle_reward=jnp.zeros((capacity, max_len), jnp.float32),
            length=jnp.zeros((capacity,), jnp.int32),
            pose=jnp.zeros((capacity, max_len, pose_size), jnp.float32) if pose_size else None,
        )
        zero = jnp.zeros((), jnp.int32)
        return TrajectoryStoreState(trajs, jnp.zeros((capacity,), bool), zero, zero)

    def add(
        state: TrajectoryStoreState, batch: TrajectoryBatch, mask: jax.Array
    ) -> TrajectoryStoreState:
        """Write the entries of ``batch [n, L, ...]`` where ``mask [n]`` holds, in order, at the
        pointer (wrapping). Unmasked entries are dropped; padding is zeroed."""
        mask = mask.astype(bool)
        rank = jnp.cumsum(mask) - 1
        slot = jnp.where(mask, (state.ptr + rank) % capacity, capacity)  # capacity -> dropped
        step_mask = batch.step_mask()
        clean = TrajectoryBatch(
            obs=batch.obs * step_mask[..., None],
            action=batch.action * step_mask[..., None],
            oracle_reward=batch.oracle_reward * step_mask,
            length=batch.length.astype(jnp.int32),
            pose=None if batch.pose is None else batch.pose * step_mask[..., None],
        )
        trajs = jax.tree_util.tree_map(
            lambda buf, x: buf.at[slot].set(x.astype(buf.dtype), mode="drop"), state.trajs, clean
        )
        valid = state.valid.at[slot].set(True, mode="drop")
        n_new = jnp.sum(mask).astype(jnp.int32)
        return TrajectoryStoreState(
            trajs, valid, (state.ptr + n_new) % capacity, state.count + n_new
        )

    def sample_steps(
        state: TrajectoryStoreState, key: jax.Array, weights: jax.Array, batch_size: int
    ) -> tuple[jax.Array, jax.Array]:
        """Draw ``[batch_size]`` (obs, action) steps: trajectory ~ ``weights`` (rho of Eq. 6,
        zero on invalid slots), then a uniform valid timestep of that trajectory."""
        k_traj, k_t = jax.random.split(key)
        traj = sample_index(k_traj, jnp.where(state.valid, weights, 0.0), (batch_size,))
        length = jnp.maximum(state.trajs.length[traj], 1)
        t = jnp.floor(jax.random.uniform(k_t, (batch_size,)) * length).astype(jnp.int32)
        t = jnp.minimum(t, length - 1)
        return state.trajs.obs[traj, t], state.trajs.action[traj, t]

    def sample_transitions(
        state: TrajectoryStoreState, key: jax.Array, weights: jax.Array, batch_size: int
    ) -> tuple[jax.Array, jax.Array, jax.Array]:
        """Draw ``[batch_size]`` (obs, action, next obs) transitions: trajectory ~ ``weights``,
        then a uniform step with a next observation in the trajectory (every step but its
        last; trajectories of one step give their only step as its own next)."""
        k_traj, k_t = jax.random.split(key)
        traj = sample_index(k_traj, jnp.where(state.valid, weights, 0.0), (batch_size,))
        n = jnp.maximum(state.trajs.length[traj] - 1, 1)
        t = jnp.minimum(
            jnp.floor(jax.random.uniform(k_t, (batch_size,)) * n).astype(jnp.int32), n - 1
        )
        nxt = jnp.minimum(t + 1, jnp.maximum(state.trajs.length[traj] - 1, 0))
        obs = state.trajs.obs
        return obs[traj, t], state.trajs.action[traj, t], obs[traj, nxt]

    return TrajectoryStore(init, add, sample_steps, capacity, max_len, sample_transitions)
