"""Imperfect demonstrations (Appendix D.2) for the MuJoCo and DMC tasks, from expert snapshots.

Every snapshot of ``experiments.experts`` is rolled out for ``episodes_per_snapshot`` episodes
with its stochastic policy. Each trajectory's return is normalised with the task's min/max
(MuJoCo: the worst and best training-episode returns of the expert run; DMC: 0 and 1000), and
the trajectories whose normalised return falls in a dataset's bin form that dataset's pool:

  MuJoCo L [0.1, 0.6), M [0.35, 0.85), H [0.6, 1.0]; Ant L [0.3, 0.7), M [0.5, 0.9),
  H [0.7, 1.0]; DMC M [0.45, 0.95).

A pool holds up to ``pool_size`` trajectories drawn at random from the bin (at least
``MIN_POOL``), stored in random order: experiments take the first ``n_demos``.
"""

import pathlib

import jax
import numpy as np

import envs
from envs.base import pose_size
from pail_jax.networks import policy_action
from pail_jax.presets import expert_preset
from pail_jax.rollout import rollout
from pail_jax.train import make_train

MIN_POOL = 20
BINS_MUJOCO = {"L": (0.1, 0.6), "M": (0.35, 0.85), "H": (0.6, 1.0)}
BINS = {
    **{t: BINS_MUJOCO for t in ("hopper", "walker2d", "halfcheetah", "humanoid")},
    "ant": {"L": (0.3, 0.7), "M": (0.5, 0.9), "H": (0.7, 1.0)},
    **{t: {"M": (0.45, 0.95)} for t in envs.DMC_TASKS},
}


def in_bin(x: np.ndarray, bounds: tuple[float, float]) -> np.ndarray:
    """``lo <= x < hi``, except that a bin ending at 1.0 includes 1.0 (H is [0.6, 1.0])."""
    lo, hi = bounds
    return (x >= lo) & ((x < hi) | ((hi >= 1.0) & (x <= hi)))


def rollout_snapshots(
    task: str,
    snapshots: list[tuple[int, pathlib.Path]],
    *,
    seed: int,
    episodes_per_snapshot: int,
    solver: str | None = None,
) -> dict[str, np.ndarray]:
    """Stochastic-policy episodes of every snapshot: padded arrays plus ``snapshot [N]`` (and
    ``pose`` for a task that stores poses, ``envs.base.pose_size``)."""
    from experiments.experts import load_actor

    env = envs.make(task, solver)
    cfg, hp = expert_preset(task)
    nets = make_train(cfg, env, None, hp).networks
    like = nets.actor.init(jax.random.PRNGKey(0))

    @jax.jit
    def episodes(params, key):
        act = lambda obs, k: policy_action(nets.actor, params, obs, k, stochastic=True)
        return rollout(env, act, key, episodes_per_snapshot)[0]

    out: dict[str, list] = {"obs": [], "action": [], "oracle_reward": [], "length": []}
    if pose_size(env):
        out["pose"] = []
    steps = []
    for i, (step, path) in enumerate(snapshots):
        trajs = jax.device_get(
            episodes(load_actor(path, like), jax.random.PRNGKey(seed * 7919 + i))
        )
        for k in out:
            out[k].append(np.asarray(getattr(trajs, k)))
        steps.append(np.full(episodes_per_snapshot, step))
    arrays = {k: np.concatenate(v) for k, v in out.items()}
    arrays["snapshot"] = np.concatenate(steps)
    return arrays


def build_pools(
    arrays: dict[str, np.ndarray],
    task: str,
    lo: float,
    hi: float,
    *,
    seed: int,
    pool_size: int,
    n_demos: int = 10,
) -> tuple[dict, dict]:
    """Bin the normalised returns; returns ``({dataset: arrays}, {dataset: card fields})``."""
    ret = arrays["oracle_reward"].sum(axis=1)
    norm = (ret - lo) / (hi - lo)
    rng = np.random.default_rng(seed)
    pools, cards = {}, {}
    for name, bounds in BINS[task].items():
        idx = np.flatnonzero(in_bin(norm, bounds))
        take = rng.permutation(idx)[:pool_size]
        first = norm[take[:n_demos]]
        cards[name] = {
            "bin": list(bounds),
            "candidates_in_bin": int(idx.size),
            "pool": int(take.size),
            "enough": bool(take.size >= MIN_POOL),
            "snapshot_steps": sorted({int(s) for s in arrays["snapshot"][take]}),
            f"demo_avg_first{n_demos}": float(first.mean()) if first.size else None,
            f"demo_best_first{n_demos}": float(first.max()) if first.size else None,
            "demo_avg_pool": float(norm[take].mean()) if take.size else None,
            "demo_best_pool": float(norm[take].max()) if take.size else None,
        }
        if take.size:
            fields = ("obs", "action", "oracle_reward", "length", "pose")
            pools[name] = {k: arrays[k][take] for k in fields if k in arrays}
            pools[name]["normalised_return"] = norm[take].astype(np.float32)
    return pools, cards
