"""``python -m experiments.reward_correlation --run results/walker2d-M [--eval-run R]``: how
well a learned preference reward follows the oracle one (the paper's Table 4).

Restores the latest checkpoint of ``--run``'s ``--method`` and scores transitions with its
reward ensemble's mean r-hat(s, a) (Eq. 3-4); the Pearson correlation with the oracle reward
over them is the table's entry. The transitions: ``--eval demos`` the demonstrations the run
trained on (D^d as loaded, its ``n_demos`` trajectories; Table 4's "Demonstrations"), or
``--eval replay`` the replay buffer of ``--eval-run``'s ``--eval-method`` at its latest
checkpoint (Table 4's "R.B. of PEBBLE" / "R.B. of BC-PEBBLE"). Seed s's reward is scored on
seed s's buffer. Prints the per-seed correlations and their mean and std, and appends a row
to ``<run>/reward_correlation.jsonl``.
"""

import argparse
import pathlib
import sys

import jax
import jax.numpy as jnp
import numpy as np

from experiments.inspect_demos import restore_run
from pail_jax.metrics import JsonlWriter


def pearson(x: np.ndarray, y: np.ndarray) -> float:
    """Pearson's r of two ``[N]`` samples (``nan`` when either is constant)."""
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    dx, dy = x - x.mean(), y - y.mean()
    den = np.sqrt((dx * dx).sum() * (dy * dy).sum())
    return float((dx * dy).sum() / den) if den > 0 else float("nan")


def demo_transitions(trainer, state, seed: int):
    """``(obs [N, O], action [N, A], oracle reward [N])`` of the run's initial D^d (the
    trajectories' valid steps), as seed ``seed`` holds it."""
    trajs = jax.tree_util.tree_map(lambda x: np.asarray(x[seed]), state.demos.store.trajs)
    n0 = trainer.config.n_demos
    steps = np.arange(trajs.obs.shape[1])[None] < trajs.length[:n0, None]
    return trajs.obs[:n0][steps], trajs.action[:n0][steps], trajs.oracle_reward[:n0][steps]


def replay_transitions(state, seed: int):
    """``(obs, action, oracle reward)`` of seed ``seed``'s filled replay slots."""
    replay = jax.tree_util.tree_map(lambda x: np.asarray(x[seed]), state.collect.replay)
    n = int(replay.size)
    return replay.data.obs[:n], replay.data.action[:n], replay.data.reward[:n]


def learned_reward(trainer, state, seed: int, obs, action, batch: int = 65536) -> np.ndarray:
    """The ensemble-mean r-hat of seed ``seed`` at ``(obs [N, O], action [N, A])``: ``[N]``."""
    params = jax.tree_util.tree_map(lambda x: x[seed], state.pref.params)
    apply = jax.jit(lambda o, a: jnp.mean(trainer.networks.reward.apply(params, o, a), axis=0))
    return np.concatenate(
        [
            np.asarray(apply(obs[i : i + batch], action[i : i + batch]))
            for i in range(0, len(obs), batch)
        ]
    )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--run", required=True, help="the run whose preference reward is scored")
    p.add_argument("--method", default="pail")
    p.add_argument("--eval", choices=("demos", "replay"), default="demos")
    p.add_argument("--eval-run", default=None, help="--eval replay: whose buffer (default --run)")
    p.add_argument("--eval-method", default=None, help="--eval replay: of which method")
    args = p.parse_args(argv)
    run_dir = pathlib.Path(args.run)
    try:
        trainer, chunks, state = restore_run(run_dir, args.method)
        if args.eval == "replay":
            eval_dir = pathlib.Path(args.eval_run or args.run)
            eval_method = args.eval_method or args.method
            _, _, eval_state = restore_run(eval_dir, eval_method)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    seeds = int(np.asarray(state.key).shape[0])
    rs = []
    for s in range(seeds):
        if args.eval == "demos":
            obs, action, oracle = demo_transitions(trainer, state, s)
        else:
            obs, action, oracle = replay_transitions(eval_state, s % eval_state.key.shape[0])
        rs.append(pearson(learned_reward(trainer, state, s, obs, action), oracle))
    on = "demos" if args.eval == "demos" else f"replay of {eval_dir}/{eval_method}"
    row = {
        "run": str(run_dir),
        "method": args.method,
        "chunks": chunks,
        "eval": on,
        "pearson": rs,
        "mean": float(np.mean(rs)),
        "std": float(np.std(rs)),
    }
    JsonlWriter(run_dir / "reward_correlation.jsonl", append=True).write(row)
    print(f"{args.method} reward vs oracle on {on}: r = {row['mean']:.3f} ± {row['std']:.3f} "
          f"(seeds {', '.join(f'{r:.3f}' for r in rs)})")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
