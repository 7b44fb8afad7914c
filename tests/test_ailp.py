"""AILP (``method="ailp"``): the preference term inside the discriminator's loss, its preset and
checks, and one tiny run through the whole program."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pail_jax import losses
from pail_jax.algorithms import phases
from pail_jax.algorithms.methods import MethodSpec, method_spec
from pail_jax.algorithms.updates import adam, disc_update
from pail_jax.buffers import SegmentPair
from pail_jax.presets import PRESETS
from pail_jax.train import _as_batch, init, make_parts, make_train
from tests.conftest import tiny_config

O, A, H, B = 3, 2, 5, 6


def linear_disc(params, obs, action):
    """phi(s, a) = [s, a] . w + b: a linear discriminator, ``[...]``."""
    return jnp.concatenate([obs, action], -1) @ params["w"] + params["b"]


@pytest.fixture(scope="module")
def batches():
    ks = jax.random.split(jax.random.PRNGKey(0), 10)
    n = lambda k, *s: jax.random.normal(k, s)
    pairs = SegmentPair(
        obs0=n(ks[0], B, H, O),
        action0=n(ks[1], B, H, A),
        mask0=(jnp.arange(H) < 4).astype(jnp.float32) * jnp.ones((B, 1)),
        obs1=n(ks[2], B, H, O),
        action1=n(ks[3], B, H, A),
        mask1=jnp.ones((B, H)),
        label=jnp.array([1.0, 0.0, 0.5, 1.0, 0.0, 1.0]),
    )
    valid = jnp.array([True, True, True, True, False, False])
    params = {"w": n(ks[4], O + A), "b": jnp.float32(0.3)}
    agent = (n(ks[5], 8, O), n(ks[6], 8, A))
    demo = (n(ks[7], 8, O), n(ks[8], 8, A))
    return params, pairs, valid, agent, demo


def run_update(batches, **kw):
    params, _, _, agent, demo = batches
    opt = adam(1e-2).init(params)
    return disc_update(
        linear_disc,
        params,
        opt,
        *agent,
        *demo,
        jax.random.PRNGKey(1),
        weight_decay=1e-3,
        grad_penalty=0.0,
        objective="logistic",
        **kw,
    )


def test_the_preference_term_is_bt_loss_on_a_linear_discriminators_logits(batches):
    params, pairs, valid, *_ = batches
    _, _, m = run_update(batches, pref_pairs=pairs, pref_valid=valid, pref_weight=1.0)
    logit0 = pairs.obs0 @ params["w"][:O] + pairs.action0 @ params["w"][O:] + params["b"]
    logit1 = pairs.obs1 @ params["w"][:O] + pairs.action1 @ params["w"][O:] + params["b"]
    per = losses.bt_loss(logit0, logit1, pairs.mask0, pairs.mask1, pairs.label)
    np.testing.assert_allclose(m["train/disc_preference_loss"], np.mean(per[:4]), rtol=1e-6)
    # the logistic loss of adversarial imitation beside it, with the weight decay
    agent, demo = batches[3], batches[4]
    ail = losses.gail_discriminator_loss(linear_disc(params, *agent), linear_disc(params, *demo))
    np.testing.assert_allclose(
        m["train/disc_loss"], ail + 1e-3 * losses.l2_penalty(params), rtol=1e-6
    )


def test_lambda_p_zero_is_the_ail_update_exactly(batches):
    _, pairs, valid, *_ = batches
    plain, _, _ = run_update(batches)
    zero, _, _ = run_update(batches, pref_pairs=pairs, pref_valid=valid, pref_weight=0.0)
    one, _, _ = run_update(batches, pref_pairs=pairs, pref_valid=valid, pref_weight=1.0)
    for a, b, c in zip(*(jax.tree_util.tree_leaves(p) for p in (plain, zero, one)), strict=True):
        np.testing.assert_array_equal(a, b)
        assert not np.allclose(a, c)
    # no valid pair: no term, whatever its weight
    none, _, _ = run_update(batches, pref_pairs=pairs, pref_valid=valid & False, pref_weight=5.0)
    for a, b in zip(*(jax.tree_util.tree_leaves(p) for p in (plain, none)), strict=True):
        np.testing.assert_array_equal(a, b)


def test_preset_and_errors():
    cfg, hp = PRESETS["gridworld"]("ailp", "M")
    assert (cfg.disc_objective, cfg.disc_output, cfg.query_sampler) == (
        "logistic",
        "linear",
        "uniform",
    )
    assert cfg.total_queries == 500 and cfg.queries_initial == 50 and cfg.n_query_rounds == 9
    assert cfg.first_session_env_steps == cfg.warmup_env_steps == 2_000
    assert float(hp.beta) == np.inf and float(hp.pref_weight) == 1.0
    hopper, _ = PRESETS["hopper"]("ailp", "M")
    assert hopper.total_queries == 60 and hopper.first_session_env_steps == 20_000
    assert method_spec("ailp").discriminator_preferences
    assert not method_spec("ailp").fits_ensemble
    with pytest.raises(ValueError, match="no reward ensemble to rank candidates by"):
        dataclasses.replace(cfg, query_sampler="disagreement").validate()
    with pytest.raises(ValueError, match="disc_output='linear' needs disc_objective='logistic'"):
        dataclasses.replace(cfg, disc_objective="mce_irl").validate()
    with pytest.raises(ValueError, match="preferences in the discriminator need both phases"):
        MethodSpec(
            "x",
            "",
            discriminator=False,
            preferences=True,
            augmentation=False,
            policy_reward="preference",
            demo_weighting="uniform",
            query_source="ring",
            preference_model="discriminator",
        )


def ailp_config(**overrides):
    """Chunks of 80 env steps; the warm-up ends chunk 0 with the first session (6 queries), one
    later session at 160 (4 more)."""
    cfg = tiny_config(
        method="ailp",
        warmup_env_steps=80,
        query_every_env_steps=80,
        query_budget=10,
        query_sampler="uniform",
        disc_objective="logistic",
        disc_output="linear",
        disc_pref_batch=4,
    )
    return dataclasses.replace(cfg, **overrides)


def test_answers_go_to_the_buffer_and_no_ensemble_is_fitted(tiny_env, tiny_demos, tiny_hparams):
    parts = make_parts(ailp_config(), tiny_env)
    hp = parts.method.hyperparams(tiny_hparams).as_arrays()
    st = init(parts, _as_batch(tiny_demos), jax.random.PRNGKey(0), hp)
    assert int(st.pref.buffer.ptr) == 0  # nothing asked before the ring has episodes
    ring = parts.ring_store.add(st.collect.ring, tiny_demos, jnp.arange(8) < 6)
    pref = phases.query_round(
        parts, st.pref, ring, hp, jax.random.PRNGKey(2), n_queries=6, sampler="uniform"
    )
    assert int(pref.buffer.ptr) == 6 and int(np.sum(pref.buffer.valid)) == 6
    # no reward nets are held, and none are fitted: the answers stay in the buffer
    assert jax.tree_util.tree_leaves(st.pref.params) == jax.tree_util.tree_leaves(pref.params) == []
    assert set(pref.stats) == {"pref/queries"}


def test_tiny_run_queries_the_ring_and_trains_the_discriminator_on_them(
    tiny_env, tiny_demos, tiny_hparams
):
    trainer = make_train(ailp_config(), tiny_env, tiny_demos, tiny_hparams)
    state, m = jax.jit(trainer.train)(jax.random.PRNGKey(0))
    np.testing.assert_array_equal(m["pref/queries"], [6, 10, 10])
    # no preference term before the first session; one after it
    assert float(m["train/disc_preference_loss"][0]) == 0.0
    assert np.all(np.asarray(m["train/disc_preference_loss"][1:]) > 0)
    assert bool(np.all(m["health/discriminator_finite"]))
    # the policy's reward is the discriminator's logit (plus the config's offset, 0 here)
    parts = make_parts(trainer.config, tiny_env)
    batch = jax.tree_util.tree_map(lambda x: x[:5], state.collect.replay.data)
    logit = parts.nets.disc.apply(state.disc.params, batch.obs, batch.action)
    got = phases.policy_reward(parts, state.disc.params, None, batch)
    np.testing.assert_allclose(got, logit, rtol=1e-6)


def test_the_penalty_scale_multiplies_the_static_weight(batches):
    """``grad_penalty_scale`` (traced, a lane's own) times the static ``grad_penalty``: scale 0
    with weight 10 is the update without the penalty, bit for bit; scale 0.5 with 10 is weight
    5; the default 1 is the weight alone."""

    def update(weight, **kw):
        params, _, _, agent, demo = batches
        return disc_update(linear_disc, params, adam(1e-2).init(params), *agent, *demo,
                           jax.random.PRNGKey(1), weight_decay=1e-3, grad_penalty=weight,
                           **kw)[0]  # fmt: skip

    leaves = lambda p: jax.tree_util.tree_leaves(p)
    for a, b in zip(leaves(update(0.0)), leaves(update(10.0, grad_penalty_scale=0.0)), strict=True):
        np.testing.assert_array_equal(a, b)
    for a, b in zip(leaves(update(5.0)), leaves(update(10.0, grad_penalty_scale=0.5)), strict=True):
        np.testing.assert_array_equal(a, b)
    with_it, without = update(10.0), update(0.0)
    for a, b in zip(leaves(with_it), leaves(update(10.0, grad_penalty_scale=1.0)), strict=True):
        np.testing.assert_array_equal(a, b)
    assert not np.allclose(with_it["w"], without["w"])  # the penalty moves w (b: not through x)
