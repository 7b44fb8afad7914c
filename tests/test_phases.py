"""Each phase of the train step alone (``pail_jax.algorithms.phases``), on the tiny GridWorld."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pail_jax.algorithms import phases
from pail_jax.algorithms.methods import METHOD_SPECS, MethodSpec, method_spec
from pail_jax.buffers import Transition
from pail_jax.config import Hyperparams
from pail_jax.train import _as_batch, init, make_parts
from tests.conftest import tiny_config


@pytest.fixture(scope="module")
def mce_parts_state(tiny_env, tiny_demos, tiny_hparams):
    parts = make_parts(tiny_config(method="mce_irl"), tiny_env)
    hp = parts.method.hyperparams(tiny_hparams).as_arrays()
    return parts, init(parts, _as_batch(tiny_demos), jax.random.PRNGKey(0), hp)


@pytest.mark.parametrize("carried", [True, False])
def test_repeat_updates_scanned_equals_unrolled(carried, monkeypatch):
    monkeypatch.setattr(phases, "CARRY_LAST_METRICS", carried)
    step = lambda c, x: (c + x, {"x": c * 2, "w": jnp.float32(0.5) * x})
    xs = jnp.arange(1, 4, dtype=jnp.int32)
    assert phases.repeat_updates(step, jnp.int32(5), 0, scan=True) == (5, {})
    for scan in (True, False):
        carry, m = phases.repeat_updates(step, jnp.int32(0), 3, scan=scan, xs=xs)
        assert int(carry) == 6 and int(m["x"]) == 6 and float(m["w"]) == 1.5  # the last step's
    scanned = jax.jit(lambda c: phases.repeat_updates(step, c, 3, scan=True, xs=xs))
    hlo = scanned.lower(jnp.int32(0)).as_text()
    # the carried form keeps only the last metrics: no per-step row written into a stack
    assert ("dynamic_update_slice" in hlo) is not carried


@pytest.mark.parametrize("method", ["pail", "mce_irl"])
def test_collect_steps_every_env_and_fills_the_ring_only_where_kept(
    method, tiny_env, mce_parts_state
):
    parts = make_parts(tiny_config(method=method), tiny_env)
    cs = mce_parts_state[1].collect
    actor = mce_parts_state[1].sac.actor
    step = jax.jit(functools.partial(phases.collect, parts))
    n, L = parts.cfg.n_envs, tiny_env.episode_length
    finished = 0
    for t in range(L):
        cs, (_, done) = step(cs, actor, jax.random.PRNGKey(t), jnp.bool_(True))
        finished += int(np.sum(done))
    assert finished == n  # every env ends its 20-step episode once
    assert int(cs.env_steps) == n * L and int(cs.replay.size) == n * L
    ring_count = int(np.sum(cs.ring.valid))
    assert ring_count == (min(n, parts.cfg.aug_recent) if parts.method.keeps_ring else 0)
    np.testing.assert_array_equal(cs.episode_return, 0.0)  # reset at the episode's end


def test_augment_moves_the_top_m_ring_trajectories_into_the_demos(
    tiny_env, tiny_demos, tiny_hparams
):
    parts = make_parts(tiny_config(), tiny_env)
    hp = tiny_hparams.as_arrays()
    st = init(parts, _as_batch(tiny_demos), jax.random.PRNGKey(1), hp)
    ring = parts.ring_store.add(
        st.collect.ring, _as_batch(tiny_demos), jnp.arange(8) < parts.cfg.aug_recent
    )
    ret = phases.preference_returns(parts, st.pref.params, ring.trajs, hp)
    top = set(np.argsort(-np.where(ring.valid, ret, -np.inf))[: parts.cfg.aug_m].tolist())
    demos, ring_after = phases.augment(parts, st.pref.params, st.demos, ring, hp, jax.random.key(0))
    n0, m = parts.cfg.n_demos, parts.cfg.aug_m
    assert int(demos.store.count) == n0 + m
    assert set(np.flatnonzero(ring.valid & ~ring_after.valid).tolist()) == top
    added = np.asarray(demos.store.trajs.obs[n0 : n0 + m])
    expect = np.asarray(ring.trajs.obs)[sorted(top)]
    assert sorted(map(bytes, added)) == sorted(map(bytes, expect))


def test_policy_reward_follows_the_method(mce_parts_state, tiny_env):
    parts, st = mce_parts_state
    batch = Transition(
        jnp.ones((4, 4)), jnp.zeros((4, 2)), jnp.arange(4.0), jnp.ones((4, 4)), jnp.zeros(4)
    )
    r_d = parts.nets.disc.apply(st.disc.params, batch.obs, batch.action)
    np.testing.assert_allclose(phases.policy_reward(parts, st.disc.params, None, batch), r_d)
    sac_parts = make_parts(tiny_config(method="sac"), tiny_env)
    np.testing.assert_array_equal(phases.policy_reward(sac_parts, None, None, batch), batch.reward)


def test_discriminator_phase_moves_only_the_discriminator(mce_parts_state):
    parts, st = mce_parts_state
    replay = st.collect.replay.replace(size=jnp.int32(40))
    disc, key, m = phases.discriminator_updates(
        parts, st.disc, replay, st.demos, st.hparams, jax.random.PRNGKey(3), jnp.int32(0)
    )
    assert key.shape == (2,) and np.isfinite(float(m["train/disc_loss"]))
    before, after = (
        jax.tree_util.tree_leaves(st.disc.params),
        jax.tree_util.tree_leaves(disc.params),
    )
    assert any(not np.array_equal(a, b) for a, b in zip(before, after, strict=True))


def test_method_specs_are_checked():
    assert set(METHOD_SPECS) == {
        "pail",
        "mce_irl",
        "sac",
        "sail_sac",
        "ailp",
        "airl",
        "ssrr",
        "pebble",
        "bc_pebble",
    }
    assert method_spec("mce_irl").hyperparams(Hyperparams()).beta == float("inf")
    valid = "valid methods: pail, mce_irl, sail_sac, ailp, airl, ssrr, pebble, bc_pebble, sac"
    with pytest.raises(ValueError, match=valid):
        method_spec("gail")
    with pytest.raises(ValueError, match="needs the discriminator phase"):
        MethodSpec("x", "", False, False, False, "discriminator")
    with pytest.raises(ValueError, match="augmentation ranks"):
        MethodSpec("x", "", True, False, True, "discriminator")
    with pytest.raises(ValueError, match="a preference reward needs"):
        MethodSpec("x", "", False, False, False, "preference", demo_weighting="uniform")
    with pytest.raises(ValueError, match="the unsupervised phase ends at the first session"):
        MethodSpec("x", "", True, True, True, "discriminator", unsupervised=True)
    assert not method_spec("pebble").needs_demos and method_spec("bc_pebble").needs_demos


def test_sail_with_every_weight_at_one_is_mce_irl_with_the_gradient_penalty(
    tiny_env, tiny_demos, tiny_hparams
):
    """SAIL's selection before its warm-up ends (all weights 1) leaves MCE-IRL's discriminator
    phase with the same gradient penalty, output and weighting: from the same state, replay and
    key, the two methods' discriminator updates end at the same parameters."""
    common = dict(disc_grad_penalty=10.0, disc_output="sigmoid", reward_bound=5.0)
    hp = tiny_hparams.replace(sail_t0=1e9, disc_weight_decay=0.0)
    rng = np.random.default_rng(0)
    agent = Transition(
        jnp.asarray(rng.uniform(-1, 1, (64, 4)), jnp.float32),
        jnp.asarray(rng.uniform(-1, 1, (64, 2)), jnp.float32),
        jnp.zeros(64),
        jnp.asarray(rng.uniform(-1, 1, (64, 4)), jnp.float32),
        jnp.zeros(64),
    )
    out = {}
    for method in ("sail_sac", "mce_irl"):
        parts = make_parts(tiny_config(method=method, **common), tiny_env)
        hp_m = parts.method.hyperparams(hp).as_arrays()
        st = init(parts, _as_batch(tiny_demos), jax.random.PRNGKey(0), hp_m)
        # tiny_demos all last 20 steps, so weights by length are mce_irl's uniform weights
        np.testing.assert_allclose(st.demos.weights[:8], 1 / 8, rtol=1e-6)
        replay = parts.replay.add(st.collect.replay, agent)
        update = jax.jit(functools.partial(phases.discriminator_updates, parts))
        out[method] = update(st.disc, replay, st.demos, hp_m, jax.random.PRNGKey(3), jnp.int32(99))
    np.testing.assert_allclose(out["sail_sac"][2]["train/sail_weight_mean"], 1.0)
    sail, mce = (jax.tree_util.tree_leaves(out[k][0].params) for k in ("sail_sac", "mce_irl"))
    start = jax.tree_util.tree_leaves(st.disc.params)
    assert any(not np.allclose(a, b) for a, b in zip(mce, start, strict=True))  # it trained
    for a, b in zip(sail, mce, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)


def test_sail_weights_from_a_sample_of_the_pairs(tiny_env, tiny_demos, tiny_hparams):
    """With more demonstration steps than ``sail_sample`` the threshold comes from a uniform
    sample of pairs; past the warm-up the weights are in (0, 1) and vary with the reward."""
    parts = make_parts(tiny_config(method="sail_sac", sail_sample=32), tiny_env)
    hp = tiny_hparams.replace(sail_t0=0.0, sail_horizon=100.0).as_arrays()
    st = init(parts, _as_batch(tiny_demos), jax.random.PRNGKey(2), hp)
    obs, act = tiny_demos.obs[:, 0], tiny_demos.action[:, 0]
    w = phases.sail_demo_weights(
        parts, st.disc.params, st.demos, obs, act, jnp.float32(50), hp, jax.random.PRNGKey(0)
    )
    assert w.shape == (8,) and np.all((w > 0) & (w < 1)) and np.ptp(np.asarray(w)) > 0
