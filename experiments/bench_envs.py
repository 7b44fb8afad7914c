"""``python -m experiments.bench_envs``: raw batched env throughput of the MJX tasks.

For each task and batch size n, one jitted ``lax.scan`` of ``--steps`` auto-resetting steps with
random actions. Compile time (first call) and steady-state env steps/s (the third call) are
reported apart. Appends one JSON line per (task, n) to ``bench/envs.jsonl``.

``--one-core`` pins the process to one CPU before JAX starts its CPU client, so XLA's intra-op
pool has one thread. On the 2-core CPU, large batches (hopper at n = 4096) otherwise deadlock:
MJX's Newton solver calls jaxlib's batched LAPACK Cholesky (``lapack_spotrf_ffi``), whose
``ParallelBatchMap`` runs on the same pool that is executing it, and both pool threads end up
waiting for sub-tasks that no free thread can run (gdb: both ``tf_XLAEigen`` workers in
``BlockingCounter::Wait`` under ``ParallelBatchMap``). A pool of one runs them inline.
"""

import argparse
import json
import os
import pathlib
import time

import jax

import envs
from envs.base import VecEnv
from pail_jax.metrics import hardware


def bench(name: str, n: int, steps: int, solver: str | None = None) -> dict:
    env = envs.make(name, solver)
    vec = VecEnv(env, n)

    @jax.jit
    def run(state, key):
        def body(s, k):
            a = jax.random.uniform(k, (n, env.action_size), minval=-1.0, maxval=1.0)
            return vec.step(s, a)[0], None

        return jax.lax.scan(body, state, jax.random.split(key, steps))[0]

    state = jax.jit(vec.reset)(jax.random.PRNGKey(0))
    t0 = time.perf_counter()
    state = jax.block_until_ready(run(state, jax.random.PRNGKey(1)))
    compile_s = time.perf_counter() - t0
    state = jax.block_until_ready(run(state, jax.random.PRNGKey(2)))
    t0 = time.perf_counter()
    state = jax.block_until_ready(run(state, jax.random.PRNGKey(3)))
    dt = time.perf_counter() - t0
    return {
        "task": name,
        "n_envs": n,
        "steps_per_call": steps,
        "compile_plus_first_call_s": compile_s,
        "steady_env_steps_per_s": n * steps / dt,
        "ms_per_batched_step": 1e3 * dt / steps,
        "solver": [env.solver.iterations, env.solver.ls_iterations]
        if hasattr(env, "solver")
        else None,
        "hardware": hardware(),
        "date": time.strftime("%Y-%m-%d"),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--tasks", default=",".join([*envs.MUJOCO_TASKS, *envs.DMC_TASKS]))
    p.add_argument("--n", default="1,16,256,4096")
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--out", default="bench/envs.jsonl")
    p.add_argument("--solver", default=None, help="MJX solver caps ITER:LS, or 'model'")
    p.add_argument("--one-core", action="store_true", help="pin to one CPU (see the docstring)")
    args = p.parse_args(argv)
    if args.one_core:
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for name in args.tasks.split(","):
        for n in (int(x) for x in args.n.split(",")):
            row = bench(name, n, args.steps, args.solver)
            row["one_core"] = args.one_core
            with out.open("a") as f:
                f.write(json.dumps(row) + "\n")
            print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
