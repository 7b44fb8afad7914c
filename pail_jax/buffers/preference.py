"""Preference buffer R: labelled segment pairs (sigma^0, sigma^1, label) of length H."""

from collections.abc import Callable
from typing import NamedTuple

import flax.struct
import jax
import jax.numpy as jnp


@flax.struct.dataclass
class SegmentPair:
    """``[n, H, ...]`` segment pairs with step masks and labels ``[n]`` (P[segment 1 preferred]).

    ``pose0, pose1 [n, H, P]``: the segments' stored poses (``TrajectoryBatch.pose``) in a query
    round's proposal, for the labelling page; ``None`` otherwise and in the buffer, which keeps
    what the fit reads.
    """

    obs0: jax.Array
    action0: jax.Array
    mask0: jax.Array
    obs1: jax.Array
    action1: jax.Array
    mask1: jax.Array
    label: jax.Array
    pose0: jax.Array | None = None
    pose1: jax.Array | None = None


@flax.struct.dataclass
class PreferenceState:
    pairs: SegmentPair  # [capacity, H, ...]
    valid: jax.Array  # [capacity] bool: answered (not skipped) queries
    ptr: jax.Array  # int32 scalar: queries asked so far (skipped ones included)


class PreferenceBuffer(NamedTuple):
    init: Callable[[], PreferenceState]
    add: Callable[[PreferenceState, SegmentPair, jax.Array], PreferenceState]
    capacity: int


def make_preference_buffer(
    capacity: int, segment_length: int, obs_size: int, action_size: int
) -> PreferenceBuffer:
    """A buffer holding the whole query budget; it never wraps (``capacity`` = total queries)."""
    if capacity <= 0 or segment_length <= 0:
        raise ValueError(
            f"preference buffer needs capacity > 0 and segment_length > 0, "
            f"got {capacity}, {segment_length}"
        )

    def init() -> PreferenceState:
        h = segment_length

        def seg(*shape):
            return jnp.zeros((capacity, h, *shape), jnp.float32)

        pairs = SegmentPair(
            obs0=seg(obs_size),
            action0=seg(action_size),
            mask0=seg(),
            obs1=seg(obs_size),
            action1=seg(action_size),
            mask1=seg(),
            label=jnp.zeros((capacity,), jnp.float32),
        )
        return PreferenceState(pairs, jnp.zeros((capacity,), bool), jnp.zeros((), jnp.int32))

    def add(state: PreferenceState, pairs: SegmentPair, answered: jax.Array) -> PreferenceState:
        """Append ``[n]`` queries at the pointer; ``answered [n]`` marks the ones that count for
        training (the skip teacher leaves some unanswered). Writes past capacity are dropped."""
        pairs = pairs.replace(pose0=None, pose1=None)  # the fit reads no poses
        n = pairs.label.shape[0]
        slot = state.ptr + jnp.arange(n)
        new = jax.tree_util.tree_map(
            lambda buf, x: buf.at[slot].set(x.astype(buf.dtype), mode="drop"), state.pairs, pairs
        )
        valid = state.valid.at[slot].set(answered.astype(bool), mode="drop")
        return PreferenceState(new, valid, state.ptr + n)

    return PreferenceBuffer(init, add, capacity)
