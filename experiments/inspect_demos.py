"""``python -m experiments.inspect_demos --run results/gridworld``: what D^d holds at the end.

Restores the latest whole-state checkpoint of ``experiments.run`` (``<run>/checkpoints/<method>``;
the run's ``run_config.json`` gives the shapes, the dataset file the demonstrations' sizes) and
prints, per seed, the initial and the augmented demonstrations (Section 4.3) apart: how many,
their mean oracle return, the share of the weight rho (Eq. 6) they carry and their mean
preference return r^p. On GridWorld it also counts those that leave the boundary (any step out)
and the weight on them. Rows are appended to ``<run>/inspect_demos.jsonl``.
"""

import argparse
import pathlib
import sys

import numpy as np

from experiments.demos import dataset_path, load_env_demos
from experiments.run import read_run, run_env
from pail_jax.checkpoint import Checkpointer
from pail_jax.config import TrainConfig
from pail_jax.metrics import JsonlWriter
from pail_jax.runner import restore_latest
from pail_jax.train import make_train


def run_trainer(run: dict, method: str):
    """The trainer of ``method`` that a run's record (``run_config.json``) describes, and the
    demonstrations it loads (its dataset's first ``n_demos``)."""
    fields = {
        k: tuple(v) if isinstance(v, list) else v
        for k, v in run["methods"][method]["config"].items()
    }
    cfg = TrainConfig(**fields)
    env = run_env(run)
    demos = load_env_demos(env, dataset_path(run["task"], run["dataset"]), cfg.n_demos)
    return make_train(cfg, env, demos), demos


def restore_run(run_dir: pathlib.Path, method: str):
    """``(trainer, chunks done, state [seeds, ...])`` of a run's latest checkpoint."""
    run = read_run(run_dir, method)
    trainer, _ = run_trainer(run, method)
    ckpt = Checkpointer(run_dir / "checkpoints" / method)
    restored = restore_latest(trainer, list(range(run["seeds"])), ckpt)
    if restored is None:
        raise ValueError(f"no checkpoint under {run_dir / 'checkpoints' / method}")
    chunks, state = restored
    return trainer, chunks, state


def demo_rows(trainer, state) -> list[dict]:
    """Per seed, the initial and augmented parts of D^d (see the module docstring)."""
    env, n0 = trainer.env, trainer.config.n_demos
    trajs = state.demos.store.trajs
    valid = np.asarray(state.demos.store.valid)
    weights, pref = np.asarray(state.demos.weights), np.asarray(state.demos.pref_return)
    ret = np.asarray(trajs.oracle_reward).sum(-1)
    out = None
    if hasattr(env, "outside"):  # GridWorld. obs[t] is the position before step t, so the
        # position after an episode's last step is not stored: an out there alone is missed.
        steps = np.arange(trajs.obs.shape[2])
        stored = steps < np.asarray(trajs.length)[..., None]
        out = (np.asarray(env.outside(trajs.obs[..., :2])) & stored).any(-1)
    index = np.arange(valid.shape[1])
    rows = []
    for s in range(valid.shape[0]):
        for part, sel in (("initial", index < n0), ("augmented", index >= n0)):
            sel = sel & valid[s]
            row = {
                "seed": s,
                "part": part,
                "count": int(sel.sum()),
                "oracle_return_mean": float(ret[s][sel].mean()) if sel.any() else None,
                "weight": float(weights[s][sel].sum()),
                "pref_return_mean": float(pref[s][sel].mean()) if sel.any() else None,
            }
            if out is not None:
                row["out_count"] = int((out[s] & sel).sum())
                row["out_weight"] = float(weights[s][out[s] & sel].sum())
            rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--run", required=True, help="a results/<run> directory")
    p.add_argument("--method", default="pail")
    args = p.parse_args(argv)
    run_dir = pathlib.Path(args.run)
    try:
        trainer, chunks, state = restore_run(run_dir, args.method)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    writer = JsonlWriter(run_dir / "inspect_demos.jsonl", append=True)
    for row in demo_rows(trainer, state):
        row = {"run": str(run_dir), "method": args.method, "chunks": chunks, **row}
        writer.write(row)
        shown = {k: round(v, 3) if isinstance(v, float) else v for k, v in row.items()}
        print(" ".join(f"{k}={v}" for k, v in shown.items() if k not in ("run", "method")))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
