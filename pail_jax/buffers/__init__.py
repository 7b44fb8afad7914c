"""Fixed-capacity buffers as pure functions over frozen state pytrees (flashbax style)."""

from pail_jax.buffers.preference import (
    PreferenceBuffer,
    PreferenceState,
    SegmentPair,
    make_preference_buffer,
)
from pail_jax.buffers.replay import ReplayBuffer, ReplayState, Transition, make_replay_buffer
from pail_jax.buffers.trajectory import (
    TrajectoryBatch,
    TrajectoryStore,
    TrajectoryStoreState,
    make_trajectory_store,
    sample_index,
)

__all__ = [
    "PreferenceBuffer",
    "PreferenceState",
    "ReplayBuffer",
    "ReplayState",
    "SegmentPair",
    "TrajectoryBatch",
    "TrajectoryStore",
    "TrajectoryStoreState",
    "Transition",
    "make_preference_buffer",
    "make_replay_buffer",
    "make_trajectory_store",
    "sample_index",
]
