"""``python -m experiments.eval_actor --run results/halfcheetah-M``: re-evaluate saved actors.

Reads ``<run>/run_config.json`` (task, solver, actor sizes) and the actors that
``experiments.run --save-actors`` wrote under ``<run>/actors/<method>/<env_steps>/`` (one
checkpoint per chunk, leading axis = seed). Each seed's actor runs ``--episodes`` fresh episodes
(the same start states for every seed and mode; with ``--training-episodes`` each seed's own
evaluation episodes of the run instead) in up to three modes: ``deterministic`` (tanh of the
mean: the training run's own evaluation), ``stochastic`` (a sampled tanh-Gaussian action, as
when acting in training) and ``kick`` (sampled actions for the first ``--kick-steps`` steps,
then tanh of the mean). A policy whose sampled actions run well while its mean action stalls
shows up as a gap between the first two; ``kick`` then says whether the mean action only stalls
at the start states (it runs once kicked) or everywhere. Each row also describes the policy on
the states the episodes visited (``policy/*``: the deterministic action's size, the Gaussian's
std and the policy's entropy, ``policy_stats``), so a stall shows whether the mean sits near 0
with a wide, high-entropy Gaussian around it. Prints one line per seed and mode and appends the
rows to ``<run>/eval_actor.jsonl``.
"""

import argparse
import pathlib
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from experiments.experts import list_snapshots, load_actor
from experiments.locomotion_report import normalisation
from experiments.run import read_run, run_env
from pail_jax.metrics import JsonlWriter, hardware
from pail_jax.networks import Network, Params, make_actor, policy_action, sample_tanh_gaussian
from pail_jax.rollout import rollout
from pail_jax.runner import seed_keys, take_seed
from pail_jax.train import eval_key_for

MODES = ("deterministic", "stochastic", "kick")


def policy_stats(
    actor: Network, params: Params, obs: jax.Array, mask: jax.Array, key: jax.Array
) -> dict[str, jax.Array]:
    """The policy along visited states ``obs [N, T, O]`` (``mask [N, T]``: 1 where the episode
    was running), averaged over those steps: ``abs_mean_action`` (mean over the A dimensions of
    ``|tanh(mean)|``, the deterministic action's size), ``std`` (of the Gaussian before the
    tanh, mean over dimensions) and ``entropy`` (of the tanh-Gaussian, one-sample estimate
    ``-log pi(a|s)``, summed over dimensions: the quantity SAC's ``train/entropy`` averages over
    replayed states)."""
    mean, log_std = actor.apply(params, obs)
    _, log_prob = sample_tanh_gaussian(key, mean, log_std)
    avg = lambda x: jnp.sum(x * mask) / jnp.maximum(jnp.sum(mask), 1.0)
    return {
        "abs_mean_action": avg(jnp.mean(jnp.abs(jnp.tanh(mean)), axis=-1)),
        "std": avg(jnp.mean(jnp.exp(log_std), axis=-1)),
        "entropy": avg(-log_prob),
    }


def make_evaluator(env, actor, episodes: int):
    """``evaluate(params, key, stochastic_steps) -> (returns [episodes], lengths [episodes],
    policy_stats over the visited states)``, jitted: sampled actions while ``t <
    stochastic_steps`` (an int: 0 = deterministic, ``env.episode_length`` = stochastic), tanh
    of the mean after."""

    def evaluate(params, key, stochastic_steps):
        def action_fn(obs, k, t):
            return policy_action(actor, params, obs, k, stochastic=t < stochastic_steps)

        trajs, _ = rollout(env, action_fn, key, episodes, timed=True)
        steps = jnp.arange(trajs.obs.shape[1])
        mask = (steps[None, :] < trajs.length[:, None]).astype(jnp.float32)
        stats = policy_stats(actor, params, trajs.obs, mask, jax.random.fold_in(key, 1))
        return jnp.sum(trajs.oracle_reward, axis=1), trajs.length, stats

    return jax.jit(evaluate)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--run", required=True, help="a results/<run> directory")
    p.add_argument("--method", default="pail")
    p.add_argument("--env-steps", type=int, default=None, help="which snapshot (default: last)")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--seed", type=int, default=0, help="key of the evaluation episodes")
    p.add_argument(
        "--training-episodes",
        action="store_true",
        help="each seed's own evaluation episodes of the run (its key, n_eval_envs episodes): "
        "the deterministic row then repeats the run's eval/return",
    )
    p.add_argument("--modes", default="deterministic,stochastic", help=f"of {', '.join(MODES)}")
    p.add_argument(
        "--kick-steps", type=int, default=20, help="kick mode: sampled actions for these steps"
    )
    args = p.parse_args(argv)
    try:
        run_dir = pathlib.Path(args.run)
        run = read_run(run_dir, args.method)
        snaps = list_snapshots(run_dir / "actors" / args.method)
        if not snaps:
            raise ValueError(
                f"no actors under {run_dir / 'actors' / args.method}: run experiments.run "
                "with --save-actors"
            )
        steps = [s for s, _ in snaps]
        if args.env_steps is not None and args.env_steps not in steps:
            raise ValueError(f"no actor at {args.env_steps} env steps; saved: {steps}")
        modes = [m for m in args.modes.split(",") if m]
        if not modes or set(modes) - set(MODES):
            raise ValueError(f"--modes takes {', '.join(MODES)}, got {args.modes!r}")
        if args.kick_steps < 0:
            raise ValueError(f"--kick-steps must be >= 0, got {args.kick_steps}")
        if args.episodes < 1:
            raise ValueError(f"--episodes must be at least 1, got {args.episodes}")
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    env_steps, path = snaps[-1] if args.env_steps is None else snaps[steps.index(args.env_steps)]
    env = run_env(run)
    cfg = run["methods"][args.method]["config"]
    actor = make_actor(
        env.obs_size, env.action_size, tuple(cfg["actor_hidden"]), cfg.get("obs_norm", False)
    )
    one = actor.init(jax.random.PRNGKey(0))
    like = jax.tree_util.tree_map(lambda x: jnp.zeros((run["seeds"], *x.shape), x.dtype), one)
    params = load_actor(path, like)
    try:
        lo, hi = normalisation(run["task"])
        norm = lambda r: (r - lo) / (hi - lo)
    except ValueError:  # GridWorld: no normalisation table entry
        norm = None
    episodes = cfg["n_eval_envs"] if args.training_episodes else args.episodes
    evaluate = make_evaluator(env, actor, episodes)
    writer = JsonlWriter(run_dir / "eval_actor.jsonl", append=True)
    base_key = jax.random.PRNGKey(args.seed)
    t0 = time.perf_counter()
    for seed in range(run["seeds"]):
        actor_params = take_seed(params, seed)
        key = eval_key_for(seed_keys([seed])[0]) if args.training_episodes else base_key
        for mode in modes:
            n_sampled = {"deterministic": 0, "stochastic": env.episode_length}.get(
                mode, args.kick_steps
            )
            ret, length, stats = evaluate(actor_params, key, n_sampled)
            ret, length = np.asarray(ret), np.asarray(length)
            row = {
                "run": str(run_dir),
                "method": args.method,
                "env_steps": env_steps,
                "seed": seed,
                "mode": mode,
                "sampled_steps": min(n_sampled, env.episode_length),
                "episodes": episodes,
                "eval_key": "training" if args.training_episodes else args.seed,
                "return_mean": float(ret.mean()),
                "return_min": float(ret.min()),
                "return_max": float(ret.max()),
                "length_mean": float(length.mean()),
                "normalised_mean": float(norm(ret.mean())) if norm else None,
                **{f"policy/{k}": float(v) for k, v in stats.items()},
                "hardware": hardware(),
            }
            writer.write(row)
            shown = f", normalised {row['normalised_mean']:.2f}" if norm else ""
            print(
                f"seed {seed} {mode:13s}: return {ret.mean():9.1f} "
                f"(min {ret.min():.1f}, max {ret.max():.1f}){shown}; along it |tanh(mean)| "
                f"{row['policy/abs_mean_action']:.2f}, std {row['policy/std']:.2f}, entropy "
                f"{row['policy/entropy']:.1f}",
                flush=True,
            )
    print(f"{env_steps} env steps, {time.perf_counter() - t0:.1f} s on {hardware()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
