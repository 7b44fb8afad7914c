"""``python -m experiments.reward_correlation --run results/walker2d-M [--eval-run R]``: how
well a learned preference reward follows the oracle one (the paper's Table 4).

Scores transitions with ``--run``'s ``--method``'s reward ensemble mean r-hat(s, a) (Eq. 3-4);
the Pearson correlation with the oracle reward over them is the table's entry. The ensemble is
the one the run saved at its end (``experiments.run --save-rewards``: ``<run>/rewards/<method>/``)
where there is one, else its latest checkpoint's. The transitions: ``--eval demos`` the
demonstrations the run trained on (its ``n_demos`` initial trajectories, as loaded; Table 4's
"Demonstrations"), or ``--eval replay`` the replay buffer of ``--eval-run``'s ``--eval-method``:
the sample its run saved (``--replay-sample N``: ``<eval-run>/replay/<eval-method>.npz``) where
there is one, else the whole buffer at its latest checkpoint (Table 4's "R.B. of PEBBLE" /
"R.B. of BC-PEBBLE"). Seed s's reward is scored on seed s's buffer. The saved files are small
and travel back from a GPU call, where the checkpoints (the buffers) are left behind. Prints
the per-seed correlations and their mean and std, and appends a row to
``<run>/reward_correlation.jsonl``.
"""

import argparse
import pathlib
import sys

import jax
import jax.numpy as jnp
import numpy as np

from experiments.inspect_demos import restore_run, run_trainer
from pail_jax.metrics import JsonlWriter


def pearson(x: np.ndarray, y: np.ndarray) -> float:
    """Pearson's r of two ``[N]`` samples (``nan`` when either is constant)."""
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    dx, dy = x - x.mean(), y - y.mean()
    den = np.sqrt((dx * dx).sum() * (dy * dy).sum())
    return float((dx * dy).sum() / den) if den > 0 else float("nan")


def demo_transitions(trajs, n_demos: int):
    """``(obs [N, O], action [N, A], oracle reward [N])`` of the initial D^d (the first
    ``n_demos`` trajectories' valid steps) of ``trajs`` (one seed's, or the dataset's)."""
    trajs = jax.tree_util.tree_map(np.asarray, trajs)
    steps = np.arange(trajs.obs.shape[1])[None] < trajs.length[:n_demos, None]
    return (
        trajs.obs[:n_demos][steps],
        trajs.action[:n_demos][steps],
        trajs.oracle_reward[:n_demos][steps],
    )


def replay_transitions(state, seed: int):
    """``(obs, action, oracle reward)`` of seed ``seed``'s filled replay slots."""
    replay = jax.tree_util.tree_map(lambda x: np.asarray(x[seed]), state.collect.replay)
    n = int(replay.size)
    return replay.data.obs[:n], replay.data.action[:n], replay.data.reward[:n]


def saved_rewards(run_dir: pathlib.Path, method: str):
    """``(trainer, reward params [S, ...], env steps, the initial D^d)`` of the ensemble
    ``--save-rewards`` saved at the run's end, or ``None`` where the run saved none."""
    from experiments.experts import list_snapshots, load_actor
    from experiments.run import read_run

    snaps = list_snapshots(run_dir / "rewards" / method)
    if not snaps:
        return None
    run = read_run(run_dir, method)
    trainer, demos = run_trainer(run, method)
    one = trainer.networks.reward.init(jax.random.PRNGKey(0))
    like = jax.tree_util.tree_map(lambda x: jnp.zeros((run["seeds"], *x.shape), x.dtype), one)
    env_steps, path = snaps[-1]
    return trainer, load_actor(path, like), env_steps, demos


def saved_replay(run_dir: pathlib.Path, method: str):
    """``(obs [S, N, O], action [S, N, A], oracle reward [S, N])`` of the replay sample
    ``--replay-sample`` saved at the run's end, or ``None`` where it saved none."""
    path = run_dir / "replay" / f"{method}.npz"
    if not path.exists():
        return None
    with np.load(path) as f:
        return f["obs"], f["action"], f["reward"]


def learned_reward(trainer, params, seed: int, obs, action, batch: int = 65536) -> np.ndarray:
    """The ensemble-mean r-hat of seed ``seed`` at ``(obs [N, O], action [N, A])``: ``[N]``
    (``params``: the ensembles of every seed, leading axis = seed)."""
    params = jax.tree_util.tree_map(lambda x: x[seed], params)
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
        saved = saved_rewards(run_dir, args.method)
        if saved is not None:
            trainer, params, env_steps, demos = saved
            at, state = {"env_steps": env_steps}, None
        else:
            trainer, chunks, state = restore_run(run_dir, args.method)
            params, at = state.pref.params, {"chunks": chunks}
        if args.eval == "replay":
            eval_dir = pathlib.Path(args.eval_run or args.run)
            eval_method = args.eval_method or args.method
            sample = saved_replay(eval_dir, eval_method)
            eval_state = None if sample is not None else restore_run(eval_dir, eval_method)[2]
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    seeds = int(jax.tree_util.tree_leaves(params)[0].shape[0])
    rs = []
    for s in range(seeds):
        if args.eval == "demos":
            held = (
                demos
                if state is None
                else jax.tree_util.tree_map(lambda x, s=s: x[s], state.demos.store.trajs)
            )
            obs, action, oracle = demo_transitions(held, trainer.config.n_demos)
        elif sample is not None:
            i = s % sample[0].shape[0]
            obs, action, oracle = sample[0][i], sample[1][i], sample[2][i]
        else:
            obs, action, oracle = replay_transitions(eval_state, s % eval_state.key.shape[0])
        rs.append(pearson(learned_reward(trainer, params, s, obs, action), oracle))
    on = "demos" if args.eval == "demos" else f"replay of {eval_dir}/{eval_method}"
    if args.eval == "replay" and sample is not None:
        on += f" (its saved sample, {sample[0].shape[1]} a seed)"
    row = {
        "run": str(run_dir),
        "method": args.method,
        **at,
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
