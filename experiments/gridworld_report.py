"""GridWorld outputs: the Table-1-style table and the Figure-2-style reward heat maps."""

import pathlib

import jax
import jax.numpy as jnp
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from envs.gridworld import GridWorld
from pail_jax.algorithms.methods import method_spec
from pail_jax.metrics import mean_std

# Targets of the figure: near the boundary, mid-way, and outside the boundary.
FIGURE_TARGETS = ((0.0, 0.72), (-0.45, -0.3), (0.62, -0.6))


def table_rows(dataset_card: dict, finals: dict[str, dict[str, np.ndarray]]) -> list[dict]:
    """Rows ``{name, arrival, out}`` in percent; methods carry (mean, std) over seeds."""
    rows = [
        {
            "name": "Demo (imp)",
            "arrival": (100 * dataset_card["arrival_rate"], None),
            "out": (100 * dataset_card["out_rate"], None),
        }
    ]
    for method, m in finals.items():
        a, a_sd = mean_std(100 * m["eval/arrival_rate"])
        o, o_sd = mean_std(100 * m["eval/out_rate"])
        rows.append({"name": method_spec(method).label, "arrival": (a, a_sd), "out": (o, o_sd)})
    return rows


def format_table(rows: list[dict]) -> str:
    """A Markdown table in the layout of the paper's Table 1."""

    def cell(v):
        mean, sd = v
        return f"{mean:.2f}" if sd is None else f"{mean:.2f} ± {sd:.2f}"

    lines = ["| | Arrival Rate (%) | Out Rate (%) |", "| --- | --- | --- |"]
    lines += [f"| {r['name']} | {cell(r['arrival'])} | {cell(r['out'])} |" for r in rows]
    return "\n".join(lines)


def plot_reward_maps(
    path: pathlib.Path,
    env: GridWorld,
    policies: dict[str, tuple],
    *,
    resolution: int = 81,
) -> None:
    """Figure 2: for each method (row) and target (column), the reward the policy learned from
    over positions (the state-only discriminator's, or PEBBLE's ensemble mean at action 0), the
    boundary, the target and the deterministic policy's path from the origin.
    ``policies[name] = (actor_apply, actor_params, reward_fn)`` with ``reward_fn(obs [N, O],
    action [N, A]) -> [N]``."""
    c = env.config
    xs = np.linspace(-c.width / 2, c.width / 2, resolution)
    gx, gy = np.meshgrid(xs, xs)
    fig, axes = plt.subplots(
        len(policies), len(FIGURE_TARGETS), figsize=(12, 4 * len(policies)), squeeze=False
    )
    for row, (name, (actor_apply, actor, reward_fn)) in enumerate(policies.items()):
        for col, target in enumerate(FIGURE_TARGETS):
            tgt = jnp.asarray(target, jnp.float32)
            obs = jnp.concatenate(
                [jnp.stack([gx, gy], -1).reshape(-1, 2), jnp.tile(tgt, (gx.size, 1))], -1
            )
            r = np.asarray(reward_fn(obs, jnp.zeros((gx.size, env.action_size))))
            path_xy = _policy_path(env, actor_apply, actor, tgt)
            ax = axes[row, col]
            im = ax.imshow(
                r.reshape(gx.shape),
                origin="lower",
                cmap="viridis",
                extent=(xs[0], xs[-1], xs[0], xs[-1]),
            )
            ax.add_patch(plt.Circle((0, 0), c.radius, fill=False, color="white", ls="--"))
            ax.plot(path_xy[:, 0], path_xy[:, 1], color="red", lw=2)
            ax.scatter(
                [target[0]], [target[1]], marker="*", s=200, color="orange", edgecolor="k", zorder=3
            )
            ax.set_title(f"{method_spec(name).label}: target {col + 1}")
            ax.set(xlabel="x", ylabel="y")
            bar = fig.colorbar(im, ax=ax, fraction=0.046)
            bar.set_label("learned reward r(s) (seed 0)")
    fig.suptitle(
        "Learned reward over positions for a fixed target (star), the boundary (dashed) "
        "and the deterministic policy's path from the origin (red)"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)


def _policy_path(env: GridWorld, actor_apply, actor, target: jax.Array) -> np.ndarray:
    state = env.reset(jax.random.PRNGKey(0))
    state = state.replace(
        obs=jnp.concatenate([jnp.zeros(2), target]),
        internal=state.internal.replace(pos=jnp.zeros(2), target=target),
    )

    def step(s, _):
        a = jnp.tanh(actor_apply(actor, s.obs[None])[0][0])
        nxt = env.step(s, a)
        return nxt, nxt.internal.pos

    _, pos = jax.lax.scan(step, state, None, length=env.episode_length)
    return np.concatenate([np.zeros((1, 2)), np.asarray(pos)])
