"""Results of a MuJoCo/DMC run: normalised returns, Table 2 row, Table 4 correlation, plots.

``python -m experiments.locomotion_report --run results/<task>-<dataset>`` draws the learning
curve of a run from its ``metrics.jsonl`` alone, also while it is running or after it was cut
off, and writes ``progress.json`` (the chunks every seed has and the mean of their last 3
evals); ``experiments.run`` calls ``report`` itself at the end of a run.

``report`` reads the run's metric rows and final states and writes ``learning_curve.png``
(eval normalised return per chunk, mean and std over seeds, with the dataset's Demo(avg) and
Demo(best) as in Figure 9) and ``preference_weights.png`` (oracle return against preference
return and against weight, initial and augmented demonstrations, as in Figure 4).
"""

import argparse
import json
import pathlib
import sys

import numpy as np

from experiments.demos import DATA_DIR, dataset_path
from experiments.sweep_report import GROUP_KEYS, is_run_record
from pail_jax.algorithms.methods import method_spec
from pail_jax.metrics import mean_std

LAST_EVALS = 3  # the final number is the mean of the last 3 evaluations (per seed)


def normalisation(task: str) -> tuple[float, float]:
    table = json.loads((DATA_DIR / "normalisation.json").read_text())
    if task not in table:
        raise ValueError(f"no normalisation for {task!r} in {DATA_DIR / 'normalisation.json'}")
    return float(table[task]["min"]), float(table[task]["max"])


def curves(
    rows: list[dict], method: str, lo: float, hi: float, points: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """``(env_steps [C], normalised eval return [S, C])`` of one method, over the C chunks that
    every seed has: the chunk-end evaluations, or with ``points`` every evaluation of a run
    with ``eval_points > 1`` (``evalpoints/*``: K a chunk, the last the chunk's end; the
    chunk ends alone unless every row has them)."""
    mine = [r for r in rows if r["method"] == method]
    seeds = sorted({r["seed"] for r in mine})
    by = {(r["seed"], r["chunk"]): r for r in mine}
    chunks = sorted(c for c in {r["chunk"] for r in mine} if all((s, c) in by for s in seeds))
    if points and chunks and all("evalpoints/return" in by[(s, c)] for s in seeds for c in chunks):
        ret = np.array([[by[(s, c)]["evalpoints/return"] for c in chunks] for s in seeds])
        at = np.array([by[(seeds[0], c)]["evalpoints/env_steps"] for c in chunks])
        return at.reshape(-1), (ret.reshape(len(seeds), -1) - lo) / (hi - lo)
    ret = np.array([[by[(s, c)]["eval/return"] for c in chunks] for s in seeds])
    steps = np.array([by[(seeds[0], c)]["env_steps"] for c in chunks])
    return steps, (ret - lo) / (hi - lo)


def demo_returns(trainer, state) -> dict[str, np.ndarray]:
    """Oracle and preference return and weight of every valid demonstration (one seed's
    ``state``), by ``demo_returns_of``."""
    return demo_returns_of(trainer, state.pref.params, state.demos.store, state.hparams)


def demo_returns_of(trainer, reward_params, store, hparams) -> dict[str, np.ndarray]:
    """``demo_returns`` from the parts of a state it reads (one seed's): the reward ensemble's
    params, the demonstration store and the hyperparameters."""
    import jax

    weights, pref = trainer.demo_weights(reward_params, store, hparams)
    t = store.trajs
    oracle = np.asarray(jax.device_get((t.oracle_reward * t.step_mask()).sum(axis=1)))
    valid = np.asarray(store.valid)
    initial = np.arange(valid.size) < trainer.config.n_demos
    return {
        "oracle": oracle[valid],
        "pref": np.asarray(pref)[valid],
        "weight": np.asarray(weights)[valid],
        "initial": initial[valid],
    }


WEIGHTS_FILE = "demo_weights.jsonl"  # a run's and a sweep's demonstrations at the end


def demo_weight_rows(
    trainer, state, lanes: list[dict], seeds: list[int], index: list[int] | None = None
) -> list[dict]:
    """A row per lane of the vmapped ``state`` (``lanes[i]``'s keys, its seed, then
    ``demo_returns_of``' arrays as lists: every valid demonstration's oracle and preference
    return, weight rho of Eq. 6 and whether it is one of the initial ones). ``index[i]``: lane
    ``i``'s position in ``state`` (default ``i``). Only the reward params, the demonstrations
    and the hyperparameters are sliced per lane, not its replay."""
    from pail_jax.runner import take_seed

    parts = (state.pref.params, state.demos.store, state.hparams)
    rows = []
    for i, (lane, seed) in enumerate(zip(lanes, seeds, strict=True)):
        d = demo_returns_of(trainer, *take_seed(parts, i if index is None else index[i]))
        rows.append(lane | {"seed": seed} | {k: np.asarray(v).tolist() for k, v in d.items()})
    return rows


def spread(weights) -> float:
    """exp of the entropy of ``weights`` (summing to 1): as many equally weighted
    demonstrations as their entropy (``pref/weight_entropy``'s exp)."""
    w = np.asarray(weights)
    w = w[w > 0]  # 0 log 0 = 0, without log(0)'s warning
    return float(np.exp(-np.sum(w * np.log(w))))


def scatter_demos(
    ax, d: dict[str, np.ndarray], key: str, label: str, prefix: str = "", **style
) -> None:
    """``demo_returns``' ``d[key]`` against the oracle return on ``ax`` (``label``: the y axis),
    the initial demonstrations as circles and the augmented ones as triangles, their legend
    entries after ``prefix`` (``style``: matplotlib's)."""
    for flag, name, mk in [(True, "initial", "o"), (False, "augmented", "^")]:
        sel = np.asarray(d["initial"]) == flag
        ax.scatter(np.asarray(d["oracle"])[sel], np.asarray(d[key])[sel], marker=mk,
                   label=prefix + name, s=18, **style)  # fmt: skip
    ax.set(xlabel="oracle return of the demonstration", ylabel=label)
    ax.grid(alpha=0.3)


def final_return(rows: list[dict], method: str, lo: float, hi: float) -> dict:
    """One method's final normalised return over the chunks every seed has: per seed the mean
    of its last ``LAST_EVALS`` chunk-end evals, then mean ± std over seeds, and the first and
    last chunk's env steps."""
    steps, norm = curves(rows, method, lo, hi)
    final = norm[:, -LAST_EVALS:].mean(axis=1)
    return {
        "final_normalised_return": list(mean_std(final)),
        "per_seed": final.tolist(),
        "env_steps": [int(steps[0]), int(steps[-1])],
    }


def falls(rows: list[dict], method: str, below: float, start: int = 0) -> list[tuple[int, int]]:
    """Per seed ``(n_under, n)``: of one method's evaluations (every evaluation point where the
    rows have ``evalpoints/*``, else the chunk ends) at or after ``start`` env steps, how many
    returned under ``below`` (raw return, not normalised), e.g. how often hopper falls."""
    out = []
    for seed in sorted({r["seed"] for r in rows if r["method"] == method}):
        mine = [r for r in rows if r["method"] == method and r["seed"] == seed]
        pts = [
            (at, ret)
            for r in mine
            for at, ret in (
                zip(r["evalpoints/env_steps"], r["evalpoints/return"], strict=True)
                if "evalpoints/return" in r
                else [(r["env_steps"], r["eval/return"])]
            )
            if at >= start
        ]
        out.append((sum(ret < below for _, ret in pts), len(pts)))
    return out


def sweep_lanes(run: dict, rows: list[dict]) -> tuple[list[dict], dict[str, str]]:
    """An ``experiments.sweep`` record (not ``sweep_report.is_run_record``): its rows,
    each one's ``method`` replaced by its lanes' label (``teacher=myopic``, ``dataset=H``,
    ``teacher.mistake_prob=0.1``: the keys that tell its lanes apart, the seed aside), and each
    label's dataset, in lane order; a sweep of one lane group gets the method's name."""
    keys = [k for k in (*GROUP_KEYS, run.get("field")) if k and len({r.get(k) for r in rows}) > 1]
    out, datasets = [], {}
    for r in sorted(rows, key=lambda r: r["lane"]):
        label = ", ".join(f"{k}={r[k]}" for k in keys) or run["method"]
        datasets.setdefault(label, r.get("dataset", run["dataset"]))
        out.append({**r, "method": label})
    return out, datasets


def plot_curves(out: pathlib.Path, task: str, dataset: str, card: dict, rows, methods) -> dict:
    """Write ``learning_curve.png``; return, per method, the final normalised return (mean of
    the last ``LAST_EVALS`` evals per seed, then mean ± std over seeds), the per-seed values and
    the chunks it covers. Takes the chunks that every seed has, so it also draws a run that is
    still going or was cut off."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lo, hi = normalisation(task)
    demo_avg, demo_best = card["demo_avg_first10"], card["demo_best_first10"]
    result: dict = {"normalisation": [lo, hi], "demo_avg": demo_avg, "demo_best": demo_best}
    fig, ax = plt.subplots(figsize=(5, 3.5))
    for method in methods:
        result[method] = final_return(rows, method, lo, hi)
        steps, norm = curves(rows, method, lo, hi, points=True)  # drawn: every evaluation
        mu, sd = norm.mean(axis=0), norm.std(axis=0)
        ax.plot(steps, mu, label=f"{method_spec(method).label} (mean of {norm.shape[0]} seeds)")
        ax.fill_between(steps, mu - sd, mu + sd, alpha=0.2)
    ax.axhline(demo_avg, ls="--", c="grey", label="Demo (avg)")
    ax.axhline(demo_best, ls=":", c="k", label="Demo (best)")
    ax.set(
        xlabel="env steps",
        ylabel="normalised return (deterministic policy)",
        title=f"{task}, {dataset}: band = ± 1 std over seeds",
    )
    ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 0))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "learning_curve.png", dpi=200)
    plt.close(fig)
    return result


def _row(task: str, dataset: str, card: dict, method: str, final: list[float], note="") -> str:
    return (
        f"| {task}, {dataset} | {card['demo_avg_first10']:.2f} | {card['demo_best_first10']:.2f} "
        f"| {method} | {final[0]:.2f} ± {final[1]:.2f}{note} |"
    )


TABLE_HEADER = "| Task & Dataset | Demo (avg) | Demo (best) | Method | Normalised return |"


def report(out: pathlib.Path, task, dataset, card, rows, trainers, final_states) -> dict:
    """The finished run's report: ``plot_curves``, the Pearson correlation of preference and
    oracle return on seed 0's demonstrations with ``preference_weights.png``, ``table.md``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    result = plot_curves(out, task, dataset, card, rows, list(trainers))
    lines = [_row(task, dataset, card, m, result[m]["final_normalised_return"]) for m in trainers]
    if "pail" in final_states:
        trainer, state = final_states["pail"]
        d = demo_returns(trainer, state)
        r = float(np.corrcoef(d["pref"], d["oracle"])[0, 1]) if d["oracle"].size > 1 else None
        result["pail"]["pearson_pref_oracle_demos"] = r
        fig, axes = plt.subplots(1, 2, figsize=(8, 3.5))
        for ax, key, label in [
            (axes[0], "pref", "preference return"),
            (axes[1], "weight", "weight rho"),
        ]:
            scatter_demos(ax, d, key, label)
        axes[0].legend(fontsize=7)
        axes[0].set_title(f"seed 0: Pearson r = {r:.2f}" if r is not None else "seed 0")
        axes[1].set_title(f"seed 0, end: exp(weight entropy) = {spread(d['weight']):.1f}")
        fig.tight_layout()
        fig.savefig(out / "preference_weights.png", dpi=200)
        plt.close(fig)
    table = "\n".join([TABLE_HEADER, "|---|---|---|---|---|", *lines])
    (out / "table.md").write_text(table + "\n")
    print(table)
    return {"table": table, "results": result}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="learning curve and progress of a locomotion run")
    p.add_argument(
        "--run",
        required=True,
        help="an experiments.run output directory, or an experiments.sweep one with --up-to or "
        "--falls (a lane group a row, e.g. teacher=myopic)",
    )
    p.add_argument(
        "--up-to",
        type=int,
        metavar="STEPS",
        help="only the evaluations at or before STEPS env steps, e.g. to compare a run with one "
        "that was cut off there: prints the rows (with each seed's number) and writes nothing",
    )
    p.add_argument(
        "--falls",
        type=float,
        metavar="RETURN",
        help="also print, per seed, how many evaluations (every evaluation point) returned under "
        "RETURN (raw return), from --falls-from on; writes nothing",
    )
    p.add_argument("--falls-from", type=int, default=0, metavar="STEPS")
    args = p.parse_args(argv)
    out = pathlib.Path(args.run)
    try:
        run = json.loads((out / "run_config.json").read_text())
        lines = (out / "metrics.jsonl").read_text().splitlines()
    except FileNotFoundError as e:
        print(
            f"error: {e.filename} not found: --run must be an experiments.run output",
            file=sys.stderr,
        )
        return 2
    rows = [json.loads(x) for x in lines if x.strip()]
    if args.up_to is not None:
        rows = [r for r in rows if r["env_steps"] <= args.up_to]
    write = args.up_to is None and args.falls is None
    sweep = not is_run_record(run)
    if sweep and write:
        print(
            f"error: {out} is an experiments.sweep output: its table and curves are "
            "experiments.sweep_report's; --up-to and --falls read it here",
            file=sys.stderr,
        )
        return 2
    if sweep:
        rows, datasets = sweep_lanes(run, rows)
        methods = list(datasets)
        totals = dict.fromkeys(methods, run["config"]["total_env_steps"])
    else:
        methods = [m for m in run["methods"] if any(r["method"] == m for r in rows)]
        datasets = dict.fromkeys(methods, run["dataset"])
        totals = {m: run["methods"][m]["config"]["total_env_steps"] for m in methods}
    if run["task"] == "gridworld" or not methods:
        why = "is a GridWorld run" if run["task"] == "gridworld" else "has no metric rows yet"
        print(f"error: {out} {why}", file=sys.stderr)
        return 2

    def card(m: str) -> dict:
        return json.loads(dataset_path(run["task"], datasets[m]).with_suffix(".json").read_text())

    if write:
        result = plot_curves(out, run["task"], run["dataset"], card(methods[0]), rows, methods)
    else:  # a window of the run, or its falls: its files stay as they are
        lo, hi = normalisation(run["task"])
        result = {m: final_return(rows, m, lo, hi) for m in methods}
    table = [TABLE_HEADER, "|---|---|---|---|---|"]
    for m in methods:
        total = totals[m]
        result[m]["total_env_steps"] = total
        result[m]["complete"] = result[m]["env_steps"][1] >= total
        end = result[m]["env_steps"][1]
        note = "" if result[m]["complete"] else f" (up to {end} of {total} steps)"
        final = result[m]["final_normalised_return"]
        table.append(_row(run["task"], datasets[m], card(m), m, final, note))
    if write:
        (out / "progress.json").write_text(json.dumps(result, indent=2) + "\n")
    else:
        table += [f"{m} per seed: " + ", ".join(f"{x:.3f}" for x in result[m]["per_seed"])
                  for m in methods]  # fmt: skip
    for m in methods if args.falls is not None else []:
        counts = falls(rows, m, args.falls, args.falls_from)
        table.append(
            f"{m} evaluations under {args.falls:g} from {args.falls_from} steps, per seed: "
            + ", ".join(f"{k}/{n}" for k, n in counts)
            + f"; {sum(k for k, _ in counts)} of {sum(n for _, n in counts)}"
        )
    print("\n".join(table))
    return 0


if __name__ == "__main__":
    sys.exit(main())
