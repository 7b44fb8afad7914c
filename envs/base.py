"""The ``Env`` protocol shared by every task, and the auto-resetting vectorised wrapper.

An env is a set of pure functions over an ``EnvState`` pytree. ``terminated`` (the task ended)
and ``truncated`` (the time limit) are separate flags; learners bootstrap through truncation.
"""

from typing import Any, Protocol

import flax.struct
import jax
import jax.numpy as jnp


@flax.struct.dataclass
class EnvState:
    """State of one env (or ``[n]`` of them when batched).

    obs: ``[O]`` observation; reward: oracle reward of the last step; terminated, truncated:
    float flags of the last step; t: steps taken in this episode; metrics: per-step task flags
    (e.g. GridWorld's ``arrived``/``out``); internal: the task's own state.
    """

    obs: jax.Array
    reward: jax.Array
    terminated: jax.Array
    truncated: jax.Array
    t: jax.Array
    metrics: dict[str, jax.Array]
    internal: Any


class Env(Protocol):
    """What the trainer needs of a task."""

    name: str
    obs_size: int
    action_size: int
    episode_length: int
    reset_pool: int  # 0: a fresh reset per finished episode; P > 0: draw from P start states
    # Optional: ``pose_size = P > 0`` and ``pose(state) -> [P]`` give the simulator coordinates
    # that the observation leaves out and a clip of the task needs (quadruped_walk's root);
    # trajectories then store them per step (``TrajectoryBatch.pose``). Absent means 0.

    def reset(self, key: jax.Array) -> EnvState: ...

    def step(self, state: EnvState, action: jax.Array) -> EnvState: ...

    def episode_metrics(
        self, metrics: dict[str, jax.Array], rewards: jax.Array, mask: jax.Array
    ) -> dict[str, jax.Array]:
        """Summaries of ``[E, T]`` per-step metrics over E finished evaluation episodes."""
        ...


def pose_size(env: Env) -> int:
    """``P``, the per-step coordinates ``env.pose`` gives (0 for an env without ``pose``)."""
    return int(getattr(env, "pose_size", 0))


@flax.struct.dataclass
class VecEnvState:
    env: EnvState  # batched [n]
    key: jax.Array  # [n] reset keys
    pool: EnvState | None = None  # batched [P] start states (``reset_pool > 0``)


@flax.struct.dataclass
class StepOutput:
    """What one vectorised step returns for the learner, all ``[n, ...]``.

    ``next_obs`` is the true next observation (before any auto-reset), so truncated transitions
    can bootstrap from it.
    """

    next_obs: jax.Array
    reward: jax.Array
    terminated: jax.Array
    truncated: jax.Array
    metrics: dict[str, jax.Array]


class VecEnv:
    """``n`` copies of ``env`` stepped together with vmap; finished episodes reset in place.

    Under ``vmap`` a reset cannot be skipped for the envs that did not finish, so a fresh
    ``env.reset`` per step costs one reset per env per step. That is free for GridWorld but not
    for MJX tasks, whose reset runs the physics (dm_control's cheetah settles for 200 steps). An
    env with ``reset_pool = P > 0`` is instead reset to one of P independent start states drawn
    once in ``reset``, picked uniformly at random per finished episode (brax's AutoResetWrapper
    reuses one start state per env; a pool keeps more of the start distribution).
    """

    def __init__(self, env: Env, n: int):
        if n <= 0:
            raise ValueError(f"n_envs must be positive, got {n}")
        self.env, self.n = env, n
        self.pool_size = int(getattr(env, "reset_pool", 0))

    def reset(self, key: jax.Array) -> VecEnvState:
        return self.reset_with(key)[0]

    def reset_with(
        self, key: jax.Array, extra: jax.Array | None = None
    ) -> tuple[VecEnvState, EnvState | None]:
        """``reset(key)``, and with ``extra`` (``[E, 2]`` keys) also ``jax.vmap(env.reset)(extra)``
        from the same vmapped reset (a run's evaluation episodes: MJX resets are costly to trace
        and compile, so a program holds one)."""
        k_env, k_next = jax.random.split(key)
        parts = [jax.random.split(k_env, self.n)]
        if self.pool_size:
            k_next, k_pool = jax.random.split(k_next)
            parts.append(jax.random.split(k_pool, self.pool_size))
        if extra is not None:
            parts.append(extra)
        every = jax.vmap(self.env.reset)(jnp.concatenate(parts))
        take = lambda a, b: jax.tree_util.tree_map(lambda x: x[a:b], every)
        end = self.n + self.pool_size
        pool = take(self.n, end) if self.pool_size else None
        vec = VecEnvState(take(0, self.n), jax.random.split(k_next, self.n), pool)
        return vec, take(end, None) if extra is not None else None

    def step(self, state: VecEnvState, action: jax.Array) -> tuple[VecEnvState, StepOutput]:
        nxt = jax.vmap(self.env.step)(state.env, action)
        out = StepOutput(nxt.obs, nxt.reward, nxt.terminated, nxt.truncated, nxt.metrics)
        done = (nxt.terminated + nxt.truncated) > 0
        keys = jax.vmap(jax.random.split)(state.key)
        if self.pool_size:
            idx = jax.vmap(lambda k: jax.random.randint(k, (), 0, self.pool_size))(keys[:, 0])
            fresh = jax.tree_util.tree_map(lambda x: x[idx], state.pool)
        else:
            fresh = jax.vmap(self.env.reset)(keys[:, 0])

        def pick(a, b):
            d = done.reshape(done.shape + (1,) * (a.ndim - 1))
            return jnp.where(d, a, b)

        env_state = jax.tree_util.tree_map(pick, fresh, nxt)
        return VecEnvState(env_state, keys[:, 1], state.pool), out
