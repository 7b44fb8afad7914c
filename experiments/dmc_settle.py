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

On a 2-core CPU, n = 64 hung in MJX's batched Cholesky (the deadlock in the README's env
throughput section); pinned to one core (``taskset -c 0``) it runs.
"""

import argparse
import json
import pathlib
import time

import jax
import numpy as np

import envs
from envs.dmc import SPECS, suite_task
from pail_jax.metrics import command_line, hardware


def ours(name: str, n: int, steps: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Reset ``n`` envs of our task and run them at zero control.

    Returns ``(qpos0 [n, nq], qvel0 [n, nv], qpos [steps, n, nq])``.
    """
    env = envs.make(name)
    lo, hi = env._ctrl_lo, env._ctrl_hi
    zero = 2.0 * (0.0 - lo) / (hi - lo) - 1.0  # the action whose control is 0

    @jax.jit
    def run(key):
        s = jax.vmap(env.reset)(jax.random.split(key, n))

        def body(s, _):
            s = jax.vmap(env.step, (0, None))(s, zero)
            return s, s.internal.qpos

        _, qpos = jax.lax.scan(body, s, None, length=steps)
        return s.internal.qpos, s.internal.qvel, qpos

    return jax.device_get(run(jax.random.PRNGKey(seed)))


def dm_control_rollout(name: str, qpos0: np.ndarray, qvel0: np.ndarray, steps: int) -> np.ndarray:
    """The same starts in dm_control's own task; ``qpos [steps, n, nq]``."""
    from dm_control import suite

    env = suite.load(*suite_task(name), task_kwargs={"random": 0})
    physics = env.physics
    out = np.zeros((steps, *qpos0.shape))
    for i in range(len(qpos0)):
        env.reset()
        with physics.reset_context():
            physics.data.qpos[:], physics.data.qvel[:] = qpos0[i], qvel0[i]
            physics.data.act[:] = 0.0
        for t in range(steps):
            env.step(np.zeros(env.action_spec().shape))
            out[t, i] = physics.data.qpos
    return out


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
    p.add_argument("--out", default="bench/dmc_settle.jsonl")
    args = p.parse_args(argv)
    if args.n < 1 or args.steps < 1:
        p.error("--n and --steps must be at least 1")
    t0 = time.perf_counter()
    qpos0, qvel0, mjx_q = ours(args.task, args.n, args.steps, args.seed)
    t_ours = time.perf_counter() - t0
    ref_q = dm_control_rollout(args.task, qpos0, qvel0, args.steps)
    diff = np.abs(mjx_q - ref_q).max(axis=(1, 2))
    marks = sorted({t for t in (1, 10, 50, args.steps) if t <= args.steps})
    row = {
        "task": args.task,
        "n": args.n,
        "steps": args.steps,
        "seed": args.seed,
        "max_abs_qpos_diff": {str(t): float(diff[t - 1]) for t in marks},
        "ours_s": t_ours,
        "hardware": hardware(),
        "date": time.strftime("%Y-%m-%d"),
        "command": command_line("experiments.dmc_settle", argv),
    }
    if args.task == "quadruped_walk":
        zz_ours, zz_ref = upright(mjx_q[-1]), upright(ref_q[-1])
        row["start_upright"] = int((upright(qpos0) > 0).sum())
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
