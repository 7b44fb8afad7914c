"""``python -m experiments.dmc_settle``: do our MJX dynamics follow dm_control's own?

The equivalence test (``tests/test_dmc_equivalence.py``) checks rewards and observations on
the same physics states; this checks the steps between them. ``--n`` reset states of our task
(its own reset distribution: for quadruped_walk a random orientation at the lowest height
without contact) are set into dm_control's ``Physics`` of the same suite task, and both run
``--steps`` control steps with the actuators' zero control (dm_control's zero action). Reported:
the largest ``|qpos|`` difference between the two after 1, 10, 50 steps and at the end, and, for
quadruped_walk, how many of the ``n`` end upright (torso z-axis up, ``zz > 0``) in each: a
quadruped left alone settles on its back from most orientations, which is what its experts
have to learn to get out of. Appends one row to ``bench/dmc_settle.jsonl``.

With ``--snapshot`` (an expert actor saved by ``experiments.experts``) both run that policy's
deterministic action (tanh of the mean) instead, closed loop, each on its own observations, for
``--steps`` steps (1000: a whole episode). Chaos parts the two trajectories within tens of
steps, so the numbers to read are the distributions: each side's returns, how many of the
``n`` episodes walk (return over 500; quadruped's experts are bimodal, each episode near 0 or
near 1000) and end upright. The same policy getting up in dm_control's physics from starts
where it never does in ours would point at the port, not the learning.

On a 2-core CPU, n = 64 hung in MJX's batched Cholesky (the deadlock in the README's env
throughput section); pinned to one core (``taskset -c 0``) it runs.
"""

import argparse
import json
import pathlib
import time
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

import envs
from envs.dmc import SPECS, suite_task
from pail_jax.metrics import command_line, hardware

Policy = Callable[[jax.Array], jax.Array]  # observations [n, O] -> actions [n, A] in [-1, 1]


def zero_control(env) -> Policy:
    """The action whose control is 0 for every actuator (dm_control's zero action)."""
    lo, hi = env._ctrl_lo, env._ctrl_hi
    zero = 2.0 * (0.0 - lo) / (hi - lo) - 1.0
    return lambda obs: jnp.broadcast_to(zero, (obs.shape[0], zero.shape[0]))


def ours(
    name: str, n: int, steps: int, seed: int, policy: Policy | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Reset ``n`` envs of our task and run them under ``policy`` (zero control without one).

    Returns ``(qpos0 [n, nq], qvel0 [n, nv], qpos [steps, n, nq], reward [steps, n])``.
    """
    env = envs.make(name)
    policy = policy or zero_control(env)

    @jax.jit
    def run(key):
        s = jax.vmap(env.reset)(jax.random.split(key, n))

        def body(s, _):
            s = jax.vmap(env.step)(s, policy(s.obs))
            return s, (s.internal.qpos, s.reward)

        _, (qpos, reward) = jax.lax.scan(body, s, None, length=steps)
        return s.internal.qpos, s.internal.qvel, qpos, reward

    return jax.device_get(run(jax.random.PRNGKey(seed)))


def _flat_observation(time_step) -> np.ndarray:
    """dm_control's observation dict in its own order, flat: our observation's layout."""
    return np.concatenate([np.asarray(v, np.float32).ravel() for v in time_step.values()])


def dm_control_rollout(
    name: str, qpos0: np.ndarray, qvel0: np.ndarray, steps: int, policy: Policy | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The same starts in dm_control's own task, the ``n`` envs in lockstep under ``policy``
    (zero control without one); ``(qpos [steps, n, nq], reward [steps, n])``."""
    from dm_control import suite

    n = len(qpos0)
    dmc = [suite.load(*suite_task(name), task_kwargs={"random": 0}) for _ in range(n)]
    spec = dmc[0].action_spec()
    lo, hi = spec.minimum, spec.maximum
    obs = []
    for env, q, v in zip(dmc, qpos0, qvel0, strict=True):
        env.reset()
        with env.physics.reset_context():
            env.physics.data.qpos[:], env.physics.data.qvel[:] = q, v
            env.physics.data.act[:] = 0.0
        obs.append(_flat_observation(env.task.get_observation(env.physics)))
    act = jax.jit(policy) if policy is not None else None
    out, rewards = np.zeros((steps, *qpos0.shape)), np.zeros((steps, n))
    for t in range(steps):
        a = np.asarray(act(jnp.asarray(np.stack(obs)))) if act else None
        for i, env in enumerate(dmc):
            ctrl = np.zeros(spec.shape) if a is None else lo + (a[i] + 1.0) * 0.5 * (hi - lo)
            ts = env.step(ctrl)
            out[t, i], rewards[t, i] = env.physics.data.qpos, ts.reward
            obs[i] = _flat_observation(ts.observation)
    return out, rewards


def snapshot_policy(name: str, path: pathlib.Path) -> tuple[Policy, pathlib.Path]:
    """The deterministic policy of an ``experiments.experts`` actor snapshot (or of an expert
    folder's best one, ``experts.best_snapshot``), and the snapshot."""
    from experiments.experts import load_snapshot_actor
    from pail_jax.networks import policy_action

    actor, params, snapshot = load_snapshot_actor(name, path)
    key = jax.random.PRNGKey(0)  # unused: the deterministic action
    return lambda obs: policy_action(actor, params, obs, key, stochastic=False), snapshot


def upright(qpos: np.ndarray) -> np.ndarray:
    """Torso z-axis z-component ``zz`` of free-root states ``[..., nq]`` (quaternion at 3:7)."""
    _, x, y, _ = np.moveaxis(qpos[..., 3:7], -1, 0)
    return 1.0 - 2.0 * (x**2 + y**2)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--task", default="quadruped_walk", choices=list(SPECS))
    p.add_argument("--n", type=int, default=32, help="reset states")
    p.add_argument("--steps", type=int, default=150, help="control steps")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument(
        "--snapshot", default=None, help="an expert's actor snapshot (or folder: its best one)"
    )
    p.add_argument("--out", default="bench/dmc_settle.jsonl")
    args = p.parse_args(argv)
    if args.n < 1 or args.steps < 1:
        p.error("--n and --steps must be at least 1")
    if args.steps > (limit := envs.make(args.task).episode_length):
        # dm_control's episode ends there and its next step resets the task
        p.error(f"--steps {args.steps} is longer than an episode of {args.task} ({limit})")
    policy, snapshot = None, None
    if args.snapshot:
        try:
            policy, snapshot = snapshot_policy(args.task, args.snapshot)
        except ValueError as e:
            p.error(str(e))
    t0 = time.perf_counter()
    qpos0, qvel0, mjx_q, mjx_r = ours(args.task, args.n, args.steps, args.seed, policy)
    t_ours = time.perf_counter() - t0
    ref_q, ref_r = dm_control_rollout(args.task, qpos0, qvel0, args.steps, policy)
    diff = np.abs(mjx_q - ref_q).max(axis=(1, 2))
    marks = sorted({t for t in (1, 10, 50, args.steps) if t <= args.steps})
    row = {
        "task": args.task,
        "n": args.n,
        "steps": args.steps,
        "seed": args.seed,
        "control": str(snapshot) if snapshot else "zero",
        "max_abs_qpos_diff": {str(t): float(diff[t - 1]) for t in marks},
        "ours_s": t_ours,
        "hardware": hardware(),
        "date": time.strftime("%Y-%m-%d"),
        "command": command_line("experiments.dmc_settle", argv),
    }
    if policy is not None:
        ret_ours, ret_ref = mjx_r.sum(0), ref_r.sum(0)
        row["return_ours"] = [round(float(r), 1) for r in ret_ours]
        row["return_dm_control"] = [round(float(r), 1) for r in ret_ref]
        row["mean_return_ours"] = float(ret_ours.mean())
        row["mean_return_dm_control"] = float(ret_ref.mean())
        row["walked_ours"] = int((ret_ours > 500).sum())
        row["walked_dm_control"] = int((ret_ref > 500).sum())
    if args.task == "quadruped_walk":
        zz_ours, zz_ref = upright(mjx_q[-1]), upright(ref_q[-1])
        row["start_upright"] = int((upright(qpos0) > 0).sum())
        row["start_zz"] = [round(float(z), 3) for z in upright(qpos0)]  # per start, as returns
        row["end_upright_ours"] = int((zz_ours > 0).sum())
        row["end_upright_dm_control"] = int((zz_ref > 0).sum())
        row["same_end"] = int(((zz_ours > 0) == (zz_ref > 0)).sum())
    print(json.dumps(row))
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("a") as f:
        f.write(json.dumps(row) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
