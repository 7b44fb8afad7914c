"""Results of a MuJoCo/DMC run: normalised returns, Table 2 row, Table 4 correlation, plots.

``report`` reads the run's metric rows and final states and writes ``learning_curve.png``
(eval normalised return per chunk, mean and std over seeds, with the dataset's Demo(avg) and
Demo(best) as in Figure 9) and ``preference_weights.png`` (oracle return against preference
return and against weight, initial and augmented demonstrations, as in Figure 4).
"""

import json
import pathlib

import numpy as np

from experiments.demos import DATA_DIR
from pail_jax.metrics import mean_std

LAST_EVALS = 3  # the final number is the mean of the last 3 evaluations (per seed)


def normalisation(task: str) -> tuple[float, float]:
    table = json.loads((DATA_DIR / "normalisation.json").read_text())
    if task not in table:
        raise ValueError(f"no normalisation for {task!r} in {DATA_DIR / 'normalisation.json'}")
    return float(table[task]["min"]), float(table[task]["max"])


def curves(rows: list[dict], method: str, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
    """``(env_steps [C], normalised eval return [S, C])`` of one method."""
    mine = [r for r in rows if r["method"] == method]
    seeds = sorted({r["seed"] for r in mine})
    chunks = sorted({r["chunk"] for r in mine})
    by = {(r["seed"], r["chunk"]): r for r in mine}
    ret = np.array([[by[(s, c)]["eval/return"] for c in chunks] for s in seeds])
    steps = np.array([by[(seeds[0], c)]["env_steps"] for c in chunks])
    return steps, (ret - lo) / (hi - lo)


def demo_returns(trainer, state) -> dict[str, np.ndarray]:
    """Oracle and preference return and weight of every valid demonstration (one seed)."""
    import jax

    weights, pref = trainer.demo_weights(state.reward_params, state.demos, state.hparams)
    t = state.demos.trajs
    oracle = np.asarray(jax.device_get((t.oracle_reward * t.step_mask()).sum(axis=1)))
    valid = np.asarray(state.demos.valid)
    initial = np.arange(valid.size) < trainer.config.n_demos
    return {
        "oracle": oracle[valid],
        "pref": np.asarray(pref)[valid],
        "weight": np.asarray(weights)[valid],
        "initial": initial[valid],
    }


def report(out: pathlib.Path, task, dataset, card, rows, trainers, final_states) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lo, hi = normalisation(task)
    demo_avg, demo_best = card["demo_avg_first10"], card["demo_best_first10"]
    result: dict = {"normalisation": [lo, hi], "demo_avg": demo_avg, "demo_best": demo_best}
    fig, ax = plt.subplots(figsize=(5, 3.5))
    lines = []
    for method in trainers:
        steps, norm = curves(rows, method, lo, hi)
        final = norm[:, -LAST_EVALS:].mean(axis=1)
        m, s = mean_std(final)
        result[method] = {"final_normalised_return": [m, s], "per_seed": final.tolist()}
        lines.append(
            f"| {task}, {dataset} | {demo_avg:.2f} | {demo_best:.2f} | {method} | "
            f"{m:.2f} ± {s:.2f} |"
        )
        mu, sd = norm.mean(axis=0), norm.std(axis=0)
        ax.plot(steps, mu, label=method)
        ax.fill_between(steps, mu - sd, mu + sd, alpha=0.2)
    ax.axhline(demo_avg, ls="--", c="grey", label="Demo (avg)")
    ax.axhline(demo_best, ls=":", c="k", label="Demo (best)")
    ax.set(xlabel="env steps", ylabel="normalised return", title=f"{task}, {dataset}")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "learning_curve.png", dpi=120)
    plt.close(fig)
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
            for flag, name, mk in [(True, "initial", "o"), (False, "augmented", "^")]:
                sel = d["initial"] == flag
                ax.scatter(d["oracle"][sel], d[key][sel], marker=mk, label=name, s=18)
            ax.set(xlabel="oracle return", ylabel=label)
        axes[0].legend(fontsize=7)
        axes[0].set_title(f"Pearson r = {r:.2f} (seed 0)" if r is not None else "")
        fig.tight_layout()
        fig.savefig(out / "preference_weights.png", dpi=120)
        plt.close(fig)
    header = "| Task & Dataset | Demo (avg) | Demo (best) | Method | Normalised return |"
    table = "\n".join([header, "|---|---|---|---|---|", *lines])
    (out / "table.md").write_text(table + "\n")
    print(table)
    return {"table": table, "results": result}
