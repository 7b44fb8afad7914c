"""Transition replay buffer B: a ring over preallocated arrays."""

from collections.abc import Callable
from typing import NamedTuple

import flax.struct
import jax
import jax.numpy as jnp


@flax.struct.dataclass
class Transition:
    """One transition or a batch of them (leading ``[B]``).

    ``reward`` is the environment's oracle reward: only the teacher, evaluation and the
    oracle-reward SAC used to train experts read it; PAIL relabels with the discriminator.
    ``terminated`` is a true termination; truncated steps carry their real ``next_obs``.
    """

    obs: jax.Array
    action: jax.Array
    reward: jax.Array
    next_obs: jax.Array
    terminated: jax.Array


@flax.struct.dataclass
class ReplayState:
    data: Transition  # each leaf [capacity, ...]
    ptr: jax.Array  # int32 scalar, next write position
    size: jax.Array  # int32 scalar, number of filled slots


class ReplayBuffer(NamedTuple):
    init: Callable[[], ReplayState]
    add: Callable[[ReplayState, Transition], ReplayState]
    sample: Callable[[ReplayState, jax.Array, int], Transition]
    can_sample: Callable[[ReplayState, int], jax.Array]


def make_replay_buffer(capacity: int, obs_size: int, action_size: int) -> ReplayBuffer:
    """Uniform replay over the last ``capacity`` transitions. Sizes are checked here, once."""
    if capacity <= 0 or obs_size <= 0 or action_size <= 0:
        raise ValueError(
            f"replay buffer needs positive sizes, got capacity={capacity}, "
            f"obs_size={obs_size}, action_size={action_size}"
        )

    def init() -> ReplayState:
        f32 = jnp.float32
        data = Transition(
            obs=jnp.zeros((capacity, obs_size), f32),
            action=jnp.zeros((capacity, action_size), f32),
            reward=jnp.zeros((capacity,), f32),
            next_obs=jnp.zeros((capacity, obs_size), f32),
            terminated=jnp.zeros((capacity,), f32),
        )
        return ReplayState(data, jnp.zeros((), jnp.int32), jnp.zeros((), jnp.int32))

    def add(state: ReplayState, batch: Transition) -> ReplayState:
        """Write a ``[n]`` batch at the pointer, wrapping around; ``n <= capacity``."""
        n = batch.obs.shape[0]
        idx = (state.ptr + jnp.arange(n)) % capacity
        data = jax.tree_util.tree_map(
            lambda buf, x: buf.at[idx].set(x.astype(buf.dtype)), state.data, batch
        )
        return ReplayState(data, (state.ptr + n) % capacity, jnp.minimum(state.size + n, capacity))

    def sample(state: ReplayState, key: jax.Array, batch_size: int) -> Transition:
        """Uniform ``[batch_size]`` sample over filled slots (with replacement)."""
        idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(state.size, 1))
        return jax.tree_util.tree_map(lambda buf: buf[idx], state.data)

    def can_sample(state: ReplayState, batch_size: int) -> jax.Array:
        return state.size >= batch_size

    return ReplayBuffer(init, add, sample, can_sample)
