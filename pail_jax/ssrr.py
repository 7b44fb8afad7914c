"""SSRR's middle stages (Chen, Paleja and Gombolay, CoRL 2020; ``CORE-Robotics-Lab/SSRR``).

The pipeline: (1) state-only AIRL on the demonstrations (method ``airl`` of the one train
step); (2) rollouts of its policy with noise injected, scored by AIRL's reward ``g``; (3) a
sigmoid fitted to the normalised score per noise level; (4) reward nets regressed on snippets
of those rollouts to the sigmoid's prediction; (5) SAC on the regressed reward (method
``ssrr``). This module holds stages 2-4, each pure and vmappable over seeds;
``experiments.run --methods ssrr`` runs all five.
"""

import dataclasses
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from envs.base import Env
from pail_jax import losses
from pail_jax.algorithms.updates import Networks, adam, apply_grads
from pail_jax.buffers import TrajectoryBatch, sample_index
from pail_jax.networks import policy_action
from pail_jax.rollout import rollout


@dataclasses.dataclass(frozen=True)
class SSRRConfig:
    """Stages 2-4 (SSRR's ``noisy_dataset.py`` and ``ssrr.py`` defaults).

    ``noise_levels``: the epsilons of the epsilon-greedy rollouts (0, 0.05, ..., 0.95), each
    run for ``episodes_per_level`` episodes. ``n_snippets`` snippets of lengths in
    ``[min_frac, max_frac)`` of the episode limit (SSRR's [50, 500) of 1 000), a target scale
    of 10, ``fit_steps`` Adam steps at ``lr`` on batches of ``batch`` snippets per member,
    weight penalty ``l2``. ``sigmoid_iterations`` Levenberg-Marquardt steps.
    """

    noise_levels: tuple[float, ...] = tuple(round(0.05 * i, 2) for i in range(20))
    episodes_per_level: int = 5
    n_snippets: int = 5000
    min_frac: float = 0.05
    max_frac: float = 0.5
    target_scale: float = 10.0
    fit_steps: int = 3000
    batch: int = 64
    lr: float = 1e-4
    l2: float = 0.1
    sigmoid_iterations: int = 100

    def validate(self, episode_length: int) -> None:
        """Raise ``ValueError`` (one sentence) for values no run can use."""
        if len(self.noise_levels) < 4:
            raise ValueError("SSRR's sigmoid has 4 parameters: give at least 4 noise levels")
        if not all(0.0 <= e <= 1.0 for e in self.noise_levels):
            raise ValueError(f"noise levels must lie in [0, 1], got {self.noise_levels}")
        lo, hi = self.snippet_lengths(episode_length)
        if not 1 <= lo < hi:
            raise ValueError(
                f"snippet lengths [{lo}, {hi}) from min_frac={self.min_frac}, "
                f"max_frac={self.max_frac} of {episode_length} steps are empty"
            )
        if min(self.episodes_per_level, self.n_snippets, self.fit_steps, self.batch) < 1:
            raise ValueError("episodes_per_level, n_snippets, fit_steps and batch must be >= 1")

    def snippet_lengths(self, episode_length: int) -> tuple[int, int]:
        return round(self.min_frac * episode_length), round(self.max_frac * episode_length)


def noise_rollouts(
    env: Env, nets: Networks, actor_params, key: jax.Array, noise: jax.Array
) -> TrajectoryBatch:
    """One episode per entry of ``noise [n]``: each step the action is uniform in [-1, 1] with
    probability epsilon, else the policy's deterministic tanh(mean) (SSRR's epsilon-greedy
    rollouts). Returns ``[n, L, ...]`` padded trajectories."""
    n = noise.shape[0]

    def act(obs, k):
        k_mix, k_rand = jax.random.split(k)
        a = policy_action(nets.actor, actor_params, obs, k, stochastic=False)
        rand = jax.random.uniform(k_rand, a.shape, minval=-1.0, maxval=1.0)
        return jnp.where((jax.random.uniform(k_mix, (n,)) < noise)[:, None], rand, a)

    trajs, _ = rollout(env, act, key, n)
    return trajs


def airl_scores(nets: Networks, disc_params, trajs: TrajectoryBatch) -> jax.Array:
    """``sum_t g(s_t)`` over each trajectory's valid steps, AIRL's reward ``g`` ``[n]``."""
    g = nets.disc.apply(disc_params, trajs.obs, None)
    return jnp.sum(g * trajs.step_mask(), axis=-1)


def fit_sigmoid(x: jax.Array, y: jax.Array, iterations: int = 100) -> tuple[jax.Array, jax.Array]:
    """Least-squares fit of ``losses.noise_sigmoid`` to ``(x [n], y [n])`` by Levenberg-Marquardt
    from SSRR's start ``[x0, y0, c, k] = [median x, median y, 1, -1]``. Returns ``(params [4],
    mean squared residual)``."""

    def residual(p):
        return losses.noise_sigmoid(p, x) - y

    def cost(p):
        return jnp.mean(jnp.square(residual(p)))

    def step(_, carry):
        p, lam = carry
        r, jac = residual(p), jax.jacfwd(residual)(p)
        a = jac.T @ jac
        delta = jnp.linalg.solve(a + lam * jnp.diag(jnp.diag(a)) + 1e-9 * jnp.eye(4), -jac.T @ r)
        better = cost(p + delta) < cost(p)
        return jnp.where(better, p + delta, p), jnp.where(better, lam * 0.3, lam * 10.0)

    p0 = jnp.array([jnp.median(x), jnp.median(y), 1.0, -1.0])
    p, _ = jax.lax.fori_loop(0, iterations, step, (p0, jnp.float32(1e-2)))
    return p, cost(p)


class Snippets(NamedTuple):
    """``[n]`` snippets of a rollout set: rollout index, start step, length, target."""

    traj: jax.Array
    start: jax.Array
    length: jax.Array
    target: jax.Array


def draw_snippets(
    key: jax.Array,
    trajs: TrajectoryBatch,
    performance: jax.Array,
    n: int,
    lengths: tuple[int, int],
    horizon: int,
    scale: float,
) -> Snippets:
    """``n`` snippets: a rollout uniformly, a length uniform in ``lengths`` (at most the
    rollout's), a uniform start; target ``losses.snippet_target`` of the rollout's fitted
    ``performance [N]`` (SSRR's ``NoiseDataset``)."""
    k_i, k_l, k_s = jax.random.split(key, 3)
    traj = jax.random.randint(k_i, (n,), 0, trajs.length.shape[0])
    full = jnp.maximum(trajs.length[traj], 1)
    length = jnp.minimum(jax.random.randint(k_l, (n,), lengths[0], lengths[1]), full)
    start = jnp.floor(jax.random.uniform(k_s, (n,)) * (full - length + 1)).astype(jnp.int32)
    target = losses.snippet_target(performance[traj], length, horizon, scale=scale)
    return Snippets(traj, start, length, target)


def snippet_obs(trajs: TrajectoryBatch, snips: Snippets, idx: jax.Array, max_len: int):
    """Observations ``[..., max_len, O]`` and masks ``[..., max_len]`` of snippets ``idx``."""
    steps = jnp.arange(max_len)
    t = jnp.minimum(snips.start[idx][..., None] + steps, trajs.obs.shape[1] - 1)
    obs = trajs.obs[snips.traj[idx][..., None], t]
    mask = (steps < snips.length[idx][..., None]).astype(jnp.float32)
    return obs, mask


def fit_reward(
    nets: Networks,
    params,
    trajs: TrajectoryBatch,
    snips: Snippets,
    key: jax.Array,
    scfg: SSRRConfig,
    max_len: int,
):
    """SSRR's reward regression: ``fit_steps`` Adam steps of every member (its own batches of
    ``scfg.batch`` snippets) on ``losses.snippet_regression_loss``, the reward ``r(s)`` of the
    state-only ensemble ``nets.reward``. Returns ``(params, loss per step [fit_steps])``."""
    opt = adam(scfg.lr).init(params)
    n_members = jax.tree_util.tree_leaves(params)[0].shape[0]
    uniform = jnp.ones(snips.traj.shape[0])

    def member_loss(p, obs, mask, target):
        r = nets.reward.apply_each(p, obs, None)  # [N, B, T]
        per = jax.vmap(
            lambda r_i, m_i, t_i, p_i: losses.snippet_regression_loss(
                r_i, m_i, t_i, p_i, l2=scfg.l2
            )
        )(r, mask, target, p)
        return jnp.sum(per)

    def step(carry, k):
        p, o = carry
        idx = sample_index(k, uniform, (n_members, scfg.batch))
        obs, mask = snippet_obs(trajs, snips, idx, max_len)
        loss, grads = jax.value_and_grad(member_loss)(p, obs, mask, snips.target[idx])
        p, o = apply_grads(p, o, grads)
        return (p, o), loss / n_members

    (params, _), loss = jax.lax.scan(step, (params, opt), jax.random.split(key, scfg.fit_steps))
    return params, loss


def regress_reward(
    env: Env,
    nets: Networks,
    scfg: SSRRConfig,
    actor_params,
    disc_params,
    reward_params,
    key: jax.Array,
) -> tuple[Any, dict[str, jax.Array]]:
    """Stages 2-4 for one seed: rollouts at every noise level, their AIRL scores, the sigmoid
    fitted to the min-max normalised mean score per level, and the reward nets (initial
    ``reward_params``) regressed on snippets. Returns ``(reward params, report)``; the report
    holds the mean score and oracle return per level ``[E]``, the sigmoid ``[4]`` and its
    residual, the regression loss per step and the Pearson correlation of the regressed
    reward's and the oracle's returns over the rollouts."""
    k_roll, k_snip, k_fit = jax.random.split(key, 3)
    levels = jnp.asarray(scfg.noise_levels, jnp.float32)
    noise = jnp.repeat(levels, scfg.episodes_per_level)
    trajs = noise_rollouts(env, nets, actor_params, k_roll, noise)
    per_level = lambda v: v.reshape(len(scfg.noise_levels), scfg.episodes_per_level).mean(-1)
    score = per_level(airl_scores(nets, disc_params, trajs))
    norm = (score - score.min()) / jnp.maximum(score.max() - score.min(), 1e-8)
    sig, residual = fit_sigmoid(levels, norm, scfg.sigmoid_iterations)
    performance = losses.noise_sigmoid(sig, noise)
    lengths = scfg.snippet_lengths(env.episode_length)
    snips = draw_snippets(
        k_snip, trajs, performance, scfg.n_snippets, lengths, env.episode_length, scfg.target_scale
    )
    params, loss = fit_reward(nets, reward_params, trajs, snips, k_fit, scfg, lengths[1])
    mask = trajs.step_mask()
    learned = jnp.mean(nets.reward.apply(params, trajs.obs, None), axis=0)
    learned_return = jnp.sum(learned * mask, -1)
    oracle_return = jnp.sum(trajs.oracle_reward * mask, -1)
    report = {
        "airl_score": score,
        "oracle_return": per_level(oracle_return),
        "sigmoid": sig,
        "sigmoid_residual": residual,
        "fit_loss": loss,
        "reward_return_pearson": jnp.corrcoef(learned_return, oracle_return)[0, 1],
    }
    return params, report


def report_rows(report: dict[str, np.ndarray], scfg: SSRRConfig, seeds: list[int]) -> list[dict]:
    """Host side: one JSON row per seed of a ``regress_reward`` report vmapped over ``seeds``
    (in that order: row ``i`` is ``seeds[i]``'s)."""
    n = np.asarray(report["sigmoid"]).shape[0]
    if n != len(seeds):
        raise ValueError(f"the report has {n} seeds, {len(seeds)} seeds given")
    rows = []
    for s, seed in enumerate(seeds):
        loss = np.asarray(report["fit_loss"][s])
        rows.append(
            {
                "seed": seed,
                "noise_levels": list(scfg.noise_levels),
                "airl_score": np.asarray(report["airl_score"][s]).round(4).tolist(),
                "oracle_return": np.asarray(report["oracle_return"][s]).round(4).tolist(),
                "sigmoid_x0_y0_c_k": np.asarray(report["sigmoid"][s]).round(5).tolist(),
                "sigmoid_residual": float(report["sigmoid_residual"][s]),
                "fit_loss_first_last": [float(loss[0]), float(loss[-1])],
                "reward_return_pearson": float(report["reward_return_pearson"][s]),
            }
        )
    return rows
