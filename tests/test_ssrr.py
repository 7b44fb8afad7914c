"""SSRR (``pail_jax.ssrr``, methods ``airl`` and ``ssrr``): the sigmoid fit, the snippet target
and loss, AIRL's discriminator, the noisy rollouts, and the stages after AIRL on a tiny run."""

import dataclasses
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs.gridworld import GridWorld
from experiments import run
from pail_jax import losses, ssrr
from pail_jax.algorithms import phases
from pail_jax.algorithms.updates import make_networks
from pail_jax.metrics import read_jsonl
from pail_jax.runner import run_seeds
from pail_jax.train import make_parts, make_train
from tests.conftest import TINY_ENV, tiny_config


def test_the_sigmoid_fit_recovers_known_parameters_from_noiseless_data():
    x = jnp.asarray(ssrr.SSRRConfig().noise_levels)
    true = jnp.array([0.45, 0.05, 0.9, -9.0])
    params, residual = ssrr.fit_sigmoid(x, losses.noise_sigmoid(true, x), iterations=100)
    np.testing.assert_allclose(params, true, atol=1e-3)
    assert float(residual) < 1e-8


def test_snippet_target_and_loss_by_hand():
    # SPEC: a 100-step snippet of a 1000-step trajectory at y_hat = 0.8 has target 0.8
    assert float(losses.snippet_target(jnp.float32(0.8), jnp.int32(100), 1000)) == pytest.approx(
        0.8
    )
    r, mask = jnp.array([[1.0, 2.0, 3.0]]), jnp.array([[1.0, 1.0, 0.0]])
    params = {"w": jnp.array([1.0, 2.0])}
    # (1 + 2 - 1)^2 + 0.1 * (1 + 4)
    loss = losses.snippet_regression_loss(r, mask, jnp.array([1.0]), params, l2=0.1)
    assert float(loss) == pytest.approx(4.5)


def test_airl_logit_is_f_minus_log_pi():
    g, h, h2 = jnp.array([1.0, 2.0]), jnp.array([0.5, 0.0]), jnp.array([2.0, 3.0])
    f = losses.airl_shaped_reward(g, h, h2, jnp.array([0.0, 1.0]), discount=0.9)
    np.testing.assert_allclose(f, [1.0 + 1.8 - 0.5, 2.0])  # no h(s') after a termination
    log_pi = jnp.array([-1.0, 0.5])
    want = losses.gail_discriminator_loss(f - log_pi, f[::-1] - log_pi[::-1])
    got = losses.airl_discriminator_loss(f, log_pi, f[::-1], log_pi[::-1])
    np.testing.assert_allclose(got, want)
    # log pi is the policy's: no gradient reaches it through the discriminator's loss
    grad = jax.grad(lambda lp: losses.airl_discriminator_loss(f, lp, f, lp))(log_pi)
    np.testing.assert_array_equal(grad, 0.0)


def test_noise_zero_follows_the_policy_and_noise_one_ignores_it():
    env = GridWorld(TINY_ENV)
    cfg = tiny_config(method="airl", disc_objective="airl")
    nets = make_networks(cfg, env.obs_size, env.action_size)
    actor = nets.actor.init(jax.random.PRNGKey(0))
    noise = jnp.array([0.0, 0.0, 1.0, 1.0])
    trajs = ssrr.noise_rollouts(env, nets, actor, jax.random.PRNGKey(1), noise)
    mean_action = jnp.tanh(nets.actor.apply(actor, trajs.obs)[0])
    mask = np.asarray(trajs.step_mask()) > 0
    err = np.abs(np.asarray(trajs.action - mean_action)).max(-1)
    assert np.all(err[:2][mask[:2]] < 1e-6) and np.mean(err[2:][mask[2:]] > 1e-3) > 0.9
    disc = nets.disc.init(jax.random.PRNGKey(2))
    g = nets.disc.apply(disc, trajs.obs, None)
    np.testing.assert_allclose(
        ssrr.airl_scores(nets, disc, trajs), np.sum(np.where(mask, g, 0.0), -1), rtol=1e-5
    )


def test_bad_stage_settings_are_refused():
    with pytest.raises(ValueError, match="at least 4 noise levels"):
        ssrr.SSRRConfig(noise_levels=(0.0, 0.5)).validate(100)
    with pytest.raises(ValueError, match="snippet lengths"):
        ssrr.SSRRConfig(min_frac=0.5, max_frac=0.5).validate(100)


def test_methods_ssrr_trains_airl_first():
    """``--methods ssrr`` builds AIRL's trainer before SSRR's (nothing compiles here)."""
    args = run.RunArgs(task="gridworld", methods=("ssrr",), steps=5000)
    trainers, record = run.build(args)
    assert list(trainers) == ["airl", "ssrr"] and list(record["methods"]) == ["airl", "ssrr"]
    assert trainers["airl"].config.disc_objective == "airl"
    assert trainers["ssrr"].config.reward_state_only


def test_stage_settings_from_the_command_line(capsys):
    """``--set ssrr.<field>=VALUE`` sets ``SSRRConfig``, typed by the field, and the run's
    record holds them (so that ``--resume`` refuses others); a typo, a bad value or the
    setting without SSRR is refused (nothing compiles here)."""
    given = ("ssrr.n_snippets=100", "ssrr.noise_levels=0,0.25,0.5,0.75", "beta=3")
    args = run.RunArgs(task="gridworld", methods=("ssrr",), steps=5000, set=given)
    scfg, rest = run.ssrr_settings(args)
    assert scfg == ssrr.SSRRConfig(n_snippets=100, noise_levels=(0.0, 0.25, 0.5, 0.75))
    assert rest == ["beta=3"]
    trainers, record = run.build(args)
    assert record["methods"]["ssrr"]["stages"]["n_snippets"] == 100
    assert "stages" not in record["methods"]["airl"]
    assert float(trainers["ssrr"].default_hparams.beta) == 3.0
    for items, message in [
        (("ssrr.n_snipets=1",), "unknown field 'ssrr.n_snipets'; valid ssrr fields: "),
        (("ssrr.n_snippets=1.5",), "'1.5' is not a int"),
        (("ssrr.noise_levels=0,0.5",), "at least 4 noise levels"),
    ]:
        with pytest.raises(ValueError, match=re.escape(message)):
            run.build(dataclasses.replace(args, set=items))
    with pytest.raises(ValueError, match="add --methods ssrr"):
        run.build(run.RunArgs(task="gridworld", methods=("airl",), set=("ssrr.lr=1e-3",)))
    report = {k: np.zeros((2, 3)) for k in ("airl_score", "oracle_return", "fit_loss")}
    report |= {"sigmoid": np.zeros((2, 4)), "sigmoid_residual": np.zeros(2)}
    report |= {"reward_return_pearson": np.zeros(2)}
    assert [r["seed"] for r in ssrr.report_rows(report, scfg, [3, 7])] == [3, 7]
    with pytest.raises(ValueError, match="2 seeds, 1 seeds given"):
        ssrr.report_rows(report, scfg, [3])


def test_noisy_rollouts_of_hopper_run_to_the_episode_limit():
    """Stage 2's env (SSRR's noisy_dataset.py): hopper without the unhealthy termination, at
    the trained task's solver and shapes; GridWorld as it is (nothing compiles here)."""
    import envs

    hopper = envs.make("hopper")
    rollout_env = run.ssrr_rollout_env(hopper)
    assert hopper._env._terminate_when_unhealthy and not rollout_env._env._terminate_when_unhealthy
    same = lambda e: (e.name, e.solver, e.episode_length, e.obs_size, e.action_size)
    assert same(rollout_env) == same(hopper)
    zero = jnp.zeros(hopper.action_size)
    step = jax.eval_shape(
        lambda k: rollout_env.step(rollout_env.reset(k), zero), jax.random.PRNGKey(0)
    )
    assert step.terminated.dtype == jnp.float32 and step.terminated.shape == ()  # brax: 0.0
    assert step.internal.done.dtype == jnp.float32  # the scan's carry keeps its types
    gridworld = GridWorld(TINY_ENV)
    assert run.ssrr_rollout_env(gridworld) is gridworld


def test_the_stages_after_airl_on_a_tiny_run(tmp_path, tiny_demos, tiny_hparams):
    """A tiny AIRL run, stages 2-4 from its final state (``experiments.run.ssrr_start``, both
    seeds in one program), then SAC on the regressed reward: the nets it starts from are the
    regressed ones, and SAC's reward is their mean r(s')."""
    env = GridWorld(TINY_ENV)
    airl = make_train(
        tiny_config(method="airl", disc_objective="airl"), env, tiny_demos, tiny_hparams
    )
    airl_state, _, _ = run_seeds(airl, [0, 1], progress=False)
    cfg = tiny_config(method="ssrr", reward_state_only=True, reward_hidden_activation="relu")
    trainer = make_train(cfg, env, None, tiny_hparams)
    scfg = ssrr.SSRRConfig(episodes_per_level=2, n_snippets=64, fit_steps=40, batch=8, lr=1e-3)
    state = run.ssrr_start(trainer, airl, airl_state, [0, 1], tmp_path, scfg)
    rows = read_jsonl(tmp_path / "ssrr_reward.jsonl")
    assert [r["seed"] for r in rows] == [0, 1]
    for r in rows:
        assert len(r["airl_score"]) == 20 and np.isfinite(r["sigmoid_residual"])
        assert r["fit_loss_first_last"][1] < r["fit_loss_first_last"][0]
    fresh = jax.vmap(trainer.init)(jax.random.split(jax.random.PRNGKey(0), 2))
    leaves = jax.tree_util.tree_leaves
    assert not np.allclose(leaves(state.pref.params)[0], leaves(fresh.pref.params)[0])
    regressed = [np.asarray(x) for x in leaves(state.pref.params)]  # the chunk donates state
    final, history, _ = run_seeds(trainer, [0, 1], state=state, progress=False)
    assert all(np.all(np.isfinite(h["train/critic_loss"])) for h in history)
    for a, b in zip(leaves(final.pref.params), regressed, strict=True):
        np.testing.assert_array_equal(a, b)  # held fixed
    parts = make_parts(cfg, env)
    batch = jax.tree_util.tree_map(lambda x: x[0, :5], final.collect.replay.data)
    params0 = jax.tree_util.tree_map(lambda x: x[0], final.pref.params)
    want = jnp.mean(parts.nets.reward.apply(params0, batch.next_obs, None), axis=0)
    got = phases.policy_reward(parts, None, params0, batch)
    np.testing.assert_allclose(got, want, rtol=1e-6)
