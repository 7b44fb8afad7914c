"""``python -m experiments.weight_check --task walker2d --dataset M --variant bpref:...``.

How the demonstration weights of Eq. 6 come out under different preference-reward definitions,
without training a policy: for every variant (``NAME:FIELD=VALUE,FIELD=VALUE``, the overrides
of ``--set``) and seed, runs a method's first query round (uniform queries from D^d, the
scripted teacher, the Bradley-Terry fit of Eq. 3-4, then Eq. 5-6) and reports what the weights
rho put the imitation target on:

- ``exp_entropy``: exp of the weight entropy, the effective number of trajectories weighted;
- ``pearson``: Pearson correlation of r^p(tau) with the oracle return over D^d;
- ``weighted_return``: the rho-weighted normalised oracle return of D^d (the return of the
  demonstrations PAIL imitates), beside the dataset's mean and best;
- ``top_share``: the weight on the ``--top`` trajectories of highest oracle return.

``--pool N`` puts the first ``N`` trajectories of the dataset in D^d (the shipped pools hold 30;
a run's D^d grows from 10 to 37 by augmentation) and ``--queries Q`` asks ``Q`` queries in the
round (a run asks 60 in all). Rows are appended to ``--out`` (default
``results/weight_check/<task>-<dataset>.jsonl``) and a table is printed.
"""

import argparse
import json
import pathlib
import sys

import jax
import numpy as np

import envs
from experiments.demos import dataset_path, load_env_demos
from pail_jax.config import apply_overrides
from pail_jax.metrics import JsonlWriter, command_line, hardware
from pail_jax.presets import DATASETS, PRESETS
from pail_jax.runner import seed_keys
from pail_jax.train import make_train

# The run's buffers are not used by the query round: keep them small on a laptop.
SMALL = ["replay_capacity=1000", "n_envs=1", "n_eval_envs=1", "mean_action_envs=0"]


def parse_variant(text: str) -> tuple[str, list[str]]:
    """``"name:a=1,b=2"`` -> ``("name", ["a=1", "b=2"])``; ``"name"`` alone has no overrides.
    A value with commas (layer sizes) is written with ``;`` (``reward_hidden=256;256``)."""
    name, _, rest = text.partition(":")
    if not name:
        raise ValueError(f"--variant {text!r} needs a name before ':'")
    items = [i.replace(";", ",") for i in rest.split(",") if i]
    return name, items


def weight_stats(
    rho: np.ndarray, pref_return: np.ndarray, oracle: np.ndarray, top: int
) -> dict[str, float]:
    """The summaries of one seed's weights ``rho [N]`` over trajectories with preference returns
    ``pref_return [N]`` and normalised oracle returns ``oracle [N]``."""
    p = rho[rho > 0]
    order = np.argsort(-oracle)
    return {
        "exp_entropy": float(np.exp(-np.sum(p * np.log(p)))),
        "pearson": float(np.corrcoef(pref_return, oracle)[0, 1]),
        "weighted_return": float(np.sum(rho * oracle)),
        "top_share": float(np.sum(rho[order[:top]])),
        "argmax_return": float(oracle[np.argmax(rho)]),
        "pref_return_spread": float(np.std(pref_return)),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--task", default="walker2d")
    p.add_argument("--dataset", default="M")
    p.add_argument("--method", default="pail")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--pool", type=int, default=None, help="trajectories in D^d (default: preset)")
    p.add_argument("--queries", type=int, default=None, help="queries (default: preset's first)")
    p.add_argument("--top", type=int, default=5)
    p.add_argument("--variant", action="append", default=[], metavar="NAME:FIELD=VALUE,...")
    p.add_argument("--out", type=pathlib.Path, default=None)
    args = p.parse_args(argv)
    try:
        if args.task not in PRESETS or args.task == "gridworld":
            raise ValueError(f"unknown locomotion task {args.task!r}")
        if args.dataset not in DATASETS[args.task]:
            raise ValueError(f"{args.task} has datasets {', '.join(DATASETS[args.task])}")
        variants = [parse_variant(v) for v in (args.variant or ["preset"])]
        env = envs.make(args.task)
        path = dataset_path(args.task, args.dataset)
        norm = json.loads(path.with_suffix(".json").read_text())["normalisation"]
        base = list(SMALL)
        if args.pool:
            base.append(f"n_demos={args.pool}")
        if args.queries:
            base.append(f"queries_initial={args.queries}")
        configs = []
        for name, items in variants:
            cfg, hp = apply_overrides(*PRESETS[args.task](args.method, args.dataset), base + items)
            configs.append((name, items, cfg, hp))
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    out = args.out or pathlib.Path("results/weight_check") / f"{args.task}-{args.dataset}.jsonl"
    out.parent.mkdir(parents=True, exist_ok=True)
    writer = JsonlWriter(out, append=True)
    keys = seed_keys(list(range(args.seeds)))
    header = f"{'variant':<22} {'exp(H)':>12} {'pearson':>12} {'weighted':>12} {'top share':>12}"
    print(f"{args.task} {args.dataset}: D^d of {configs[0][2].n_demos}, ", end="")
    print(f"{configs[0][2].queries_initial} queries, {args.seeds} seeds\n{header}")
    for name, items, cfg, hp in configs:
        demos = load_env_demos(env, path, cfg.n_demos)
        trainer = make_train(cfg, env, demos, hp)
        state = jax.jit(jax.vmap(trainer.init))(keys)
        store = jax.device_get(state.demos.store)
        rho, ret = jax.device_get((state.demos.weights, state.demos.pref_return))
        mask = np.arange(store.trajs.oracle_reward.shape[-1]) < store.trajs.length[..., None]
        oracle = (np.sum(store.trajs.oracle_reward * mask, -1) - norm[0]) / (norm[1] - norm[0])
        rows = []
        for s in range(args.seeds):
            v = np.asarray(store.valid[s])
            stats = weight_stats(rho[s][v], ret[s][v], oracle[s][v], args.top)
            stats |= {
                "variant": name,
                "overrides": items,
                "n_demos": int(v.sum()),
                "queries": int(state.pref.buffer.ptr[s]),
                "bt_accuracy": float(state.pref.stats["pref/bt_accuracy"][s]),
                "demo_avg": float(oracle[s][v].mean()),
                "demo_best": float(oracle[s][v].max()),
                "command": command_line("experiments.weight_check", argv),
                "hardware": hardware(),
            }
            ids = {"seed": s, "method": args.method, "task": args.task, "dataset": args.dataset}
            writer.write(ids | stats)
            rows.append(stats)
        cells = [
            f"{np.mean([r[k] for r in rows]):.2f} ± {np.std([r[k] for r in rows]):.2f}"
            for k in ("exp_entropy", "pearson", "weighted_return", "top_share")
        ]
        print(f"{name:<22} " + " ".join(f"{c:>12}" for c in cells))
    print(f"D^d normalised return: mean {rows[0]['demo_avg']:.2f}, best {rows[0]['demo_best']:.2f}")
    print(f"rows appended to {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
