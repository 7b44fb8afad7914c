"""``python tools/trace_chunk.py --task hopper --eval-points 5,1,0``: how long jax takes to
trace a run's programs, per ``eval_points`` (one process, one after another; nothing compiled).

Prints the seconds of ``jax.eval_shape`` of the 5-seed ``init`` and of ``chunk.trace`` for the
task's PAIL preset at each K. Run it at two commits (``PYTHONPATH=<checkout>``) to compare
their tracing in one machine session, as docs/benchmarks.md ("Compile time") did.
"""

import argparse
import dataclasses
import sys
import time

import jax
import jax.numpy as jnp

import envs
from experiments.demos import dataset_path, load_env_demos
from pail_jax.presets import PRESETS
from pail_jax.runner import compile_fns, seed_keys
from pail_jax.train import make_train


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--task", default="hopper")
    p.add_argument("--eval-points", default="5,1,0")
    p.add_argument("--seeds", type=int, default=5)
    args = p.parse_args(argv)
    cfg, hp = PRESETS[args.task]("pail", "M")
    env = envs.make(args.task)
    demos = load_env_demos(env, dataset_path(args.task, "M"), cfg.n_demos)
    for k in [int(x) for x in args.eval_points.split(",")]:
        trainer = make_train(dataclasses.replace(cfg, eval_points=k), env, demos, hp)
        init, chunk = compile_fns(trainer)
        keys = seed_keys(list(range(args.seeds)))
        t = time.perf_counter()
        shapes = jax.eval_shape(init, keys, trainer.default_hparams)
        t_init = time.perf_counter() - t
        t = time.perf_counter()
        chunk.trace(shapes, jnp.int32(0))
        t_chunk = time.perf_counter() - t
        print(
            f"eval_points={k}: init traced in {t_init:.2f} s, chunk in {t_chunk:.2f} s", flush=True
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
