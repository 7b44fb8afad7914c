"""``python tools/eval_actors_check.py --task hopper``: ``phases.evaluate_actors`` (K actors as
one rollout of K x n envs) against a ``vmap`` of ``phases.evaluate`` (what evaluation points
were before 2026-12-17): trace and compile seconds, the metrics side by side, and the run time
of each over ``--calls`` calls, alternated. K random actors of the task's PAIL preset.
"""

import argparse
import sys
import time

import jax
import numpy as np

import envs
from pail_jax.algorithms import phases
from pail_jax.presets import PRESETS
from pail_jax.train import make_parts


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--task", default="hopper")
    p.add_argument("--actors", type=int, default=3)
    p.add_argument("--calls", type=int, default=8)
    args = p.parse_args(argv)
    cfg, _ = PRESETS[args.task]("pail", "M")
    parts = make_parts(cfg, envs.make(args.task))
    keys = jax.random.split(jax.random.PRNGKey(0), args.actors)
    actors = jax.vmap(parts.nets.actor.init)(keys)
    fns = {
        "vmap of evaluate": jax.jit(
            lambda a, k: jax.vmap(lambda x: phases.evaluate(parts, x, k))(a)
        ),
        "evaluate_actors": jax.jit(lambda a, k: phases.evaluate_actors(parts, a, k)),
    }
    out = {}
    for name, f in fns.items():
        t = time.perf_counter()
        lowered = f.trace(actors, jax.random.PRNGKey(7)).lower()
        t1 = time.perf_counter()
        lowered.compile()
        print(f"{name}: traced and lowered in {t1 - t:.2f} s, compiled in "
              f"{time.perf_counter() - t1:.2f} s")  # fmt: skip
        out[name] = jax.device_get(f(actors, jax.random.PRNGKey(7)))
    a, b = out.values()
    for k in a:
        rel = np.max(np.abs(a[k] - b[k]) / np.maximum(np.abs(a[k]), 1e-12))
        print(f"{k}: {np.asarray(a[k])} / {np.asarray(b[k])}, max relative difference {rel:.1e}")
    times = {name: [] for name in fns}
    for i in range(args.calls):
        for name, f in fns.items():
            t = time.perf_counter()
            jax.block_until_ready(f(actors, jax.random.PRNGKey(i + 1)))
            times[name].append(time.perf_counter() - t)
    for name, ts in times.items():
        print(f"{name}: {np.mean(ts):.2f} s a call (mean of {args.calls})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
