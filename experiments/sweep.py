"""``python -m experiments.sweep --task gridworld --field beta --values 3,10,30,100``.

Trains one run per value of a traced hyperparameter, all vmapped in one compiled program (the
same seed for every value unless ``--seeds`` gives one per value), and appends the evaluation
and the training metrics (``eval/*``, ``train/*``) after every chunk to ``results/sweeps/<task>-<method>-<field>.jsonl``.
"""

import dataclasses
import datetime
import json
import pathlib
import sys

import jax
import jax.numpy as jnp
import numpy as np

import envs
from experiments.demos import dataset_path, load_env_demos
from pail_jax.cli import SweepArgs, module_main
from pail_jax.config import apply_overrides
from pail_jax.metrics import command_line, hardware
from pail_jax.presets import PRESETS
from pail_jax.runner import seed_keys
from pail_jax.train import make_train


def main(argv: list[str] | None = None) -> int:
    """``python -m experiments.sweep``: the flags of ``pail-jax sweep`` (``cli.SweepArgs``)."""
    return module_main("sweep", argv, execute)


def execute(args: SweepArgs, argv: list[str]) -> int:
    """Run the sweep ``args`` asks for; returns the exit status."""
    try:
        values = list(args.values)
        seeds = list(args.seeds) or [0] * len(values)
        if len(seeds) != len(values):
            raise ValueError(f"--seeds needs one seed per value ({len(values)})")
        env = envs.make(args.task)
        cfg, hp = apply_overrides(*PRESETS[args.task](args.method, args.dataset), args.set)
        if args.field not in {f.name for f in dataclasses.fields(hp)} - {"teacher"}:
            raise ValueError(f"--field {args.field!r} is not a traced hyperparameter")
        demos = load_env_demos(env, dataset_path(args.task, args.dataset), cfg.n_demos)
        trainer = make_train(cfg, env, demos, hp)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    base = trainer.default_hparams
    stacked = jax.tree_util.tree_map(lambda x: jnp.stack([x] * len(values)), base)
    stacked = stacked.replace(**{args.field: jnp.asarray(values, jnp.float32)})
    init = jax.jit(jax.vmap(trainer.init))
    chunk = jax.jit(jax.vmap(trainer.chunk, in_axes=(0, None)), donate_argnums=0)
    state = init(seed_keys(seeds), stacked)
    out = pathlib.Path("results/sweeps") / f"{args.task}-{args.method}-{args.field}.jsonl"
    out.parent.mkdir(parents=True, exist_ok=True)
    meta = {
        "command": command_line("experiments.sweep", argv),
        "hardware": hardware(),
        "date": datetime.date.today().isoformat(),
    }
    with out.open("a") as f:
        for c in range(cfg.n_chunks):
            state, m = chunk(state, jnp.int32(c))
            m = {k: np.asarray(v) for k, v in jax.device_get(m).items()}
            for i, (v, s) in enumerate(zip(values, seeds, strict=True)):
                row = {**meta, "chunk": c, args.field: v, "seed": s}
                row.update({k: m[k][i].item() for k in m if k.startswith(("eval/", "train/"))})
                f.write(json.dumps(row) + "\n")
            if "eval/arrival_rate" in m:
                what = "arrival/out %"
                arr, out_ = 100 * m["eval/arrival_rate"], 100 * m["eval/out_rate"]
                evals = ", ".join(
                    f"{v:g}: {arr[i]:.1f}/{out_[i]:.1f}" for i, v in enumerate(values)
                )
            else:
                what = "eval return"
                evals = ", ".join(f"{v:g}: {m['eval/return'][i]:.1f}" for i, v in enumerate(values))
            print(f"chunk {c + 1}/{cfg.n_chunks} {args.field} -> {what}: {evals}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
