"""GridWorld imperfect dataset 'M' (Appendix D.2): SAC snapshots plus a hand-designed policy.

1. Train SAC on the oracle reward (our trainer, method ``sac``) and keep the actor after every
   chunk: ``n_chunks`` snapshots from random to good.
2. Roll out every snapshot (deterministic policy, tanh of the mean) and keep only trajectories
   that never leave the boundary.
3. Roll out the hand-designed optimal policy: head for the target, or for the point just inside
   the boundary nearest an outside target.
4. Mix: snapshot trajectories from the earliest training stages whose pooled arrival rate is at
   least 10 points under 58.4 % (spread evenly over those stages), and the number of optimal
   ones that brings the arrival rate on inside targets closest to 58.4 % (the paper's value).
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from envs.gridworld import GridWorld
from pail_jax.networks import policy_action
from pail_jax.presets import gridworld_preset
from pail_jax.rollout import rollout
from pail_jax.runner import run_seeds, take_seed
from pail_jax.train import make_train

TARGET_ARRIVAL = 0.584  # the paper's dataset 'M' (Appendix D.2)
N_TRAJ = 600


def optimal_action(env: GridWorld, obs: jax.Array, margin: float = 0.1) -> jax.Array:
    """The hand-designed policy: straight to the target, or to the boundary point nearest it."""
    c = env.config
    pos, target = obs[..., :2], obs[..., 2:]
    norm = jnp.linalg.norm(target, axis=-1, keepdims=True)
    limit = c.radius - margin
    goal = jnp.where(norm > limit, target * limit / jnp.maximum(norm, 1e-6), target)
    return jnp.clip((goal - pos) / c.max_step, -1.0, 1.0)


def _stats(trajs, metrics) -> dict[str, np.ndarray]:
    arrived = np.asarray(metrics["arrived"]).max(1)
    out = np.asarray(metrics["out"]).max(1)
    inside = np.asarray(metrics["target_inside"])[:, 0]
    ret = np.asarray(trajs.oracle_reward).sum(1)
    return {"arrived": arrived, "out": out, "inside": inside, "return": ret}


def make_gridworld_demos(seed: int = 0, episodes_per_snapshot: int = 100) -> tuple[dict, dict]:
    """Returns ``(arrays for the .npz, card statistics)``. Deterministic given ``seed``."""
    env = GridWorld()
    cfg, hp = gridworld_preset("sac")
    trainer = make_train(cfg, env, None, hp)
    snapshots = []
    _, history, _ = run_seeds(
        trainer,
        [seed],
        on_chunk=lambda c, s, m: snapshots.append(take_seed(s.sac.actor, 0)),
        desc="gridworld expert (SAC, oracle reward)",
    )
    actor = trainer.networks.actor

    def snapshot_rollout(params, key):
        act = lambda obs, k: policy_action(actor, params, obs, k, stochastic=False)
        return rollout(env, act, key, episodes_per_snapshot)

    keys = jax.random.split(jax.random.PRNGKey(seed + 1), len(snapshots))
    stacked = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *snapshots)
    s_trajs, s_metrics = jax.jit(jax.vmap(snapshot_rollout))(stacked, keys)
    flat = lambda x: np.asarray(x).reshape((-1, *x.shape[2:]))
    s_trajs = jax.tree_util.tree_map(flat, s_trajs)
    s_metrics = jax.tree_util.tree_map(flat, s_metrics)
    s_stats = _stats(s_trajs, s_metrics)
    snap_id = np.repeat(np.arange(len(snapshots)), episodes_per_snapshot)

    o_trajs, o_metrics = jax.jit(
        lambda k: rollout(env, lambda obs, _: optimal_action(env, obs), k, N_TRAJ)
    )(jax.random.PRNGKey(seed + 2))
    o_trajs = jax.tree_util.tree_map(np.asarray, o_trajs)
    o_stats = _stats(o_trajs, jax.tree_util.tree_map(np.asarray, o_metrics))
    assert o_stats["out"].max() == 0, "the hand-designed policy left the boundary"

    rng = np.random.default_rng(seed)
    kept = s_stats["out"] == 0

    def arrival_of(sel: np.ndarray) -> float:
        hits = (s_stats["arrived"] * s_stats["inside"])[sel].sum()
        return hits / max(s_stats["inside"][sel].sum(), 1)

    pool_rate = lambda stages: arrival_of(kept & (snap_id < stages))
    stage_rate = lambda k: arrival_of(kept & (snap_id == k))

    # The earliest stages whose pooled arrival rate sits clearly below the target, so that the
    # optimal trajectories have room to lift the mix to it.
    n_stages = max(k for k in range(1, len(snapshots) + 1) if pool_rate(k) <= TARGET_ARRIVAL - 0.1)
    keep = np.flatnonzero(kept & (snap_id < n_stages))
    # Spread the snapshot part evenly over the training stages used.
    per_snap = [rng.permutation(keep[snap_id[keep] == k]) for k in range(n_stages)]
    order = np.array([i for group in zip(*per_snap, strict=False) for i in group])
    order = np.concatenate([order, rng.permutation(np.setdiff1d(keep, order))])

    best = None
    for n_opt in range(0, N_TRAJ + 1):
        snap_idx = order[: N_TRAJ - n_opt]
        if len(snap_idx) < N_TRAJ - n_opt:
            continue
        inside = np.concatenate([s_stats["inside"][snap_idx], o_stats["inside"][:n_opt]])
        arrived = np.concatenate([s_stats["arrived"][snap_idx], o_stats["arrived"][:n_opt]])
        rate = (arrived * inside).sum() / max(inside.sum(), 1)
        if best is None or abs(rate - TARGET_ARRIVAL) < abs(best[1] - TARGET_ARRIVAL):
            best = (n_opt, rate, snap_idx)
    n_opt, rate, snap_idx = best

    def cat(field):
        return np.concatenate([getattr(s_trajs, field)[snap_idx], getattr(o_trajs, field)[:n_opt]])

    source = np.concatenate([snap_id[snap_idx], np.full(n_opt, -1)])
    perm = rng.permutation(N_TRAJ)  # shuffle so any prefix mixes sources
    arrays = {
        "obs": cat("obs")[perm].astype(np.float32),
        "action": cat("action")[perm].astype(np.float32),
        "oracle_reward": cat("oracle_reward")[perm].astype(np.float32),
        "length": cat("length")[perm].astype(np.int32),
        "source": source[perm].astype(np.int32),
    }
    inside = np.concatenate([s_stats["inside"][snap_idx], o_stats["inside"][:n_opt]])[perm]
    arrived = np.concatenate([s_stats["arrived"][snap_idx], o_stats["arrived"][:n_opt]])[perm]
    out = np.concatenate([s_stats["out"][snap_idx], o_stats["out"][:n_opt]])[perm]
    returns = arrays["oracle_reward"].sum(1)
    card = {
        "task": "gridworld",
        "dataset": "M",
        "seed": seed,
        "n_trajectories": N_TRAJ,
        "n_optimal": int(n_opt),
        "n_snapshot": int(N_TRAJ - n_opt),
        "n_snapshots_trained": len(snapshots),
        "n_snapshots_used": int(n_stages),
        "snapshot_env_steps": [
            int((k + 1) * cfg.iterations_per_chunk * cfg.n_envs) for k in range(n_stages)
        ],
        "snapshot_arrival_rates": [round(float(stage_rate(k)), 4) for k in range(n_stages)],
        "expert_final_eval_arrival_rate": float(history[-1]["eval/arrival_rate"][0]),
        "arrival_rate": float((arrived * inside).sum() / inside.sum()),
        "out_rate": float(out.mean()),
        "n_inside_targets": int(inside.sum()),
        "return_mean": float(returns.mean()),
        "return_min": float(returns.min()),
        "return_max": float(returns.max()),
        "optimal_return_mean": float(o_stats["return"][:n_opt].mean()) if n_opt else None,
        "snapshot_return_mean": float(s_stats["return"][snap_idx].mean()),
        "env_config": dataclasses.asdict(env.config),
    }
    return arrays, card
