"""``python -m experiments.solver_check --task hopper``: does a reduced solver change returns?

A fixed policy is needed whose returns mean something: an expert snapshot (``--snapshot
experts/<task>/snapshots/<env_steps>``, an actor saved by ``experiments.experts``) or, without
one, a policy fitted by behaviour cloning (tanh-Gaussian log-likelihood, ``bc_loss``) on the
task's shipped H dataset. Its deterministic policy then runs ``--episodes``
episodes with the same reset keys under each solver setting; the relative change of the mean
return against the model's default solver is the number to check (< 2 %). Writes
``bench/solver_check.jsonl``.
"""

import argparse
import json
import pathlib
import time

import jax
import jax.numpy as jnp
import numpy as np
import optax

import envs
from experiments.demos import dataset_path, load_env_demos
from pail_jax.losses import bc_loss
from pail_jax.metrics import command_line, hardware
from pail_jax.networks import make_actor, policy_action
from pail_jax.rollout import rollout


def fit_bc(demos, obs_size, action_size, *, steps: int, seed: int):
    actor = make_actor(obs_size, action_size, (256, 256))
    mask = np.arange(demos.obs.shape[1])[None] < demos.length[:, None]
    obs, act = jnp.asarray(demos.obs[mask]), jnp.asarray(demos.action[mask])
    act = jnp.clip(act, -0.999, 0.999)
    params = actor.init(jax.random.PRNGKey(seed))
    opt = optax.adam(1e-3)
    opt_state = opt.init(params)

    @jax.jit
    def step(carry, key):
        params, opt_state = carry
        idx = jax.random.randint(key, (512,), 0, obs.shape[0])
        loss, g = jax.value_and_grad(lambda p: bc_loss(*actor.apply(p, obs[idx]), act[idx]))(params)
        upd, opt_state = opt.update(g, opt_state)
        return (optax.apply_updates(params, upd), opt_state), loss

    (params, _), losses = jax.lax.scan(
        step, (params, opt_state), jax.random.split(jax.random.PRNGKey(seed + 1), steps)
    )
    return actor, params, float(losses[-100:].mean())


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--task", default="hopper")
    p.add_argument("--dataset", default="H")
    p.add_argument("--episodes", type=int, default=32)
    p.add_argument("--bc-steps", type=int, default=20_000)
    p.add_argument("--solvers", default="default,1:4", help="default or ITER:LS, comma-separated")
    p.add_argument(
        "--snapshot", default=None, help="an expert's actor snapshot (or folder: its best one)"
    )
    p.add_argument("--out", default="bench/solver_check.jsonl")
    args = p.parse_args(argv)
    t0 = time.time()
    ref_env = envs.make(args.task, "model")
    if args.snapshot:
        from experiments.experts import load_snapshot_actor

        try:
            actor, params, snapshot = load_snapshot_actor(args.task, args.snapshot)
        except ValueError as e:
            p.error(str(e))
        source = f"expert snapshot {snapshot}"
    else:
        demos = load_env_demos(ref_env, dataset_path(args.task, args.dataset))
        actor, params, loss = fit_bc(
            demos, ref_env.obs_size, ref_env.action_size, steps=args.bc_steps, seed=0
        )
        source = (
            f"BC on {args.task}_{args.dataset} ({args.bc_steps} Adam steps, final NLL {loss:.3f})"
        )
    policy = lambda obs, k: policy_action(actor, params, obs, k, stochastic=False)
    rows = []
    for spec in args.solvers.split(","):
        env = envs.make(args.task, "model" if spec == "default" else spec)
        trajs, _ = jax.jit(lambda k, env=env: rollout(env, policy, k, args.episodes))(
            jax.random.PRNGKey(7)
        )
        ret = np.asarray(trajs.oracle_reward.sum(axis=1))
        rows.append(
            {
                "solver": [env.solver.iterations, env.solver.ls_iterations],
                "mean_return": float(ret.mean()),
                "std_return": float(ret.std()),
                "mean_length": float(np.asarray(trajs.length).mean()),
            }
        )
    base = rows[0]["mean_return"]
    for r in rows:
        r["relative_change_vs_first"] = (r["mean_return"] - base) / abs(base)
    record = {
        "task": args.task,
        "policy": source,
        "episodes": args.episodes,
        "results": rows,
        "hardware": hardware(),
        "date": time.strftime("%Y-%m-%d"),
        "wall_s": time.time() - t0,
        "command": command_line("experiments.solver_check", argv),
    }
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("a") as f:
        f.write(json.dumps(record) + "\n")
    print(json.dumps(record, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
