"""Whole-episode rollouts of a policy on ``n`` envs (evaluation and demonstration making)."""

from collections.abc import Callable

import jax
import jax.numpy as jnp

from envs.base import Env, EnvState, pose_size
from pail_jax.buffers.trajectory import TrajectoryBatch


def start_keys(key: jax.Array, n: int) -> jax.Array:
    """The ``[n, 2]`` reset keys of ``rollout(env, ..., key, n)``'s episodes: ``jax.vmap(
    env.reset)(start_keys(key, n))`` are its start states, to hand it as ``start``."""
    return jax.random.split(jax.random.split(jax.random.split(key)[0])[0], n)


def rollout(
    env: Env,
    action_fn: Callable[[jax.Array, jax.Array], jax.Array],
    key: jax.Array,
    n: int,
    timed: bool = False,
    copies: int = 1,
    start: EnvState | None = None,
) -> tuple[TrajectoryBatch, dict[str, jax.Array]]:
    """Run ``n`` episodes to termination or the time limit, without auto-reset.

    ``action_fn(obs [n, O], key) -> action [n, A]``; with ``timed``, ``action_fn(obs, key, t)``
    also gets the step index ``t`` (a scalar). Returns padded trajectories ``[n, L, ...]``
    (steps after the episode ended are zeros, ``length`` says where) and the per-step task
    metrics ``[n, L]`` (masked the same way). An env with a ``pose`` (``envs.base.pose_size``)
    also fills ``trajs.pose [n, L, P]``.

    ``copies = C`` runs the same ``n`` initial states ``C`` times side by side, as one batch of
    ``C * n`` envs (copy-major: env ``c * n + i`` starts where episode ``i`` does), with the
    same action keys: ``action_fn`` then sees ``[C * n, ...]`` and so does every output. C
    policies evaluated on the same episodes (``phases.evaluate_actors``) are one rollout, not a
    vmap of C rollouts (whose scan jax batches again, which made tracing it slower).

    ``start`` (leaves ``[n, ...]``): the episodes' start states, ``jax.vmap(env.reset)`` of
    ``start_keys(key, n)`` computed elsewhere (a run's fixed evaluation episodes, computed once
    at init), so that the program has no reset of its own to trace and compile.
    """
    k_act = jax.random.split(key)[1]
    env0 = jax.vmap(env.reset)(start_keys(key, n)) if start is None else start
    if copies > 1:
        env0 = jax.tree_util.tree_map(lambda x: jnp.tile(x, (copies,) + (1,) * (x.ndim - 1)), env0)
        n = copies * n

    def step(carry, x):
        s, alive = carry
        k, t = x
        action = action_fn(s.obs, k, t) if timed else action_fn(s.obs, k)
        nxt = jax.vmap(env.step)(s, action)
        done = (nxt.terminated + nxt.truncated) > 0
        mask = alive.astype(jnp.float32)
        # ``where``, not a product: a physics state stepped past its end may hold inf/NaN.
        reward = jnp.where(alive, nxt.reward, 0.0)
        pose = jax.vmap(env.pose)(s) if with_pose else None
        return (nxt, alive & ~done), (s.obs, action, reward, nxt.metrics, mask, pose)

    with_pose = pose_size(env) > 0
    keys = jax.random.split(k_act, env.episode_length)
    xs = (keys, jnp.arange(env.episode_length))
    carry = (env0, jnp.ones((n,), bool))
    _, (obs, action, reward, metrics, mask, pose) = jax.lax.scan(step, carry, xs)
    swap = lambda x: jnp.swapaxes(x, 0, 1)
    mask = swap(mask)
    keep = lambda x: jnp.where(mask.reshape(mask.shape + (1,) * (x.ndim - 2)) > 0, x, 0.0)
    trajs = TrajectoryBatch(
        obs=keep(swap(obs)),
        action=keep(swap(action)),
        oracle_reward=swap(reward),
        length=jnp.sum(mask, axis=1).astype(jnp.int32),
        pose=None if pose is None else keep(swap(pose)),
    )
    metrics = jax.tree_util.tree_map(lambda x: keep(swap(x)), metrics)
    return trajs, metrics
