"""PEBBLE (``method="pebble"``): the k-NN reward and B-Pref's running std, the session schedule,
the critic reset and relabelling, and one tiny run through the whole program."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pail_jax import losses
from pail_jax.algorithms import phases
from pail_jax.buffers import TrajectoryBatch, Transition
from pail_jax.presets import PRESETS
from pail_jax.train import first_session, init, make_parts, make_train, session_index
from tests.conftest import tiny_config


def pebble_config(**overrides):
    """Chunks of 80 env steps: warm-up 40 + unsupervised 40, so the first session ends chunk 0;
    one later session at 160; a budget of 10 = 6 + 4."""
    cfg = tiny_config(
        method="pebble",
        unsup_env_steps=40,
        query_every_env_steps=80,
        query_budget=10,
        reset_updates=3,
        knn_k=2,
    )
    return dataclasses.replace(cfg, **overrides)


def test_knn_state_entropy_is_the_distance_to_the_kth_neighbour():
    pts = jnp.array([[0.0], [1.0], [3.0]])
    np.testing.assert_allclose(losses.knn_state_entropy(pts, pts, jnp.ones(3, bool), 1), [1, 1, 2])
    # unfilled reference rows never count as neighbours
    ref = jnp.array([[0.0], [1.0], [3.0], [0.5]])
    valid = jnp.array([True, True, True, False])
    np.testing.assert_allclose(losses.knn_state_entropy(pts, ref, valid, 1), [1, 1, 2])


def test_running_moments_copy_bprefs_update():
    stats = losses.RunningMoments.init()
    x = jnp.array([1.0, 2.0, 3.0])
    stats = losses.running_moments(stats, x)
    assert float(stats.std) == pytest.approx(1.0000667, rel=1e-6)
    stats = losses.running_moments(stats, x)
    assert float(stats.std) == pytest.approx(1.1180563, rel=1e-6)


def test_schedule_asks_exactly_the_budget_with_the_uniform_session_first():
    cfg = pebble_config()
    cfg.validate()
    assert cfg.first_session_env_steps == 80 and cfg.n_query_rounds == 1
    assert cfg.total_queries == 10
    ends = [(c + 1) * cfg.iterations_per_chunk for c in range(cfg.n_chunks)]
    assert [int(session_index(cfg, jnp.int32(e))) for e in ends] == [1, 2, 0]
    # a budget of 6 leaves the first session alone
    capped = pebble_config(query_budget=6)
    assert capped.n_query_rounds == 0 and capped.total_queries == 6
    assert [int(session_index(capped, jnp.int32(e))) for e in ends] == [1, 0, 0]


def test_schedule_errors_name_the_field():
    with pytest.raises(ValueError, match="first query session"):
        pebble_config(unsup_env_steps=30).validate()
    with pytest.raises(ValueError, match="query_every_env_steps"):
        pebble_config(query_every_env_steps=50).validate()
    with pytest.raises(ValueError, match="unsup_env_steps is PEBBLE's"):
        tiny_config(unsup_env_steps=40).validate()


def test_gridworld_preset_is_bprefs_schedule():
    cfg, hp = PRESETS["gridworld"]("pebble", "M")
    cfg.validate()
    assert cfg.total_queries == 500 and cfg.queries_initial == 50
    assert cfg.first_session_env_steps == 6_000 and cfg.query_every_env_steps == 5_000
    assert cfg.reward_hidden_activation == "leaky_relu" and cfg.reward_hidden == (64, 64)
    assert cfg.reward_output_activation == "tanh"
    assert float(hp.lr_reward) == pytest.approx(3e-4)


@pytest.fixture(scope="module")
def pebble_parts_state(tiny_env, tiny_hparams):
    parts = make_parts(pebble_config(), tiny_env)
    hp = parts.method.hyperparams(tiny_hparams).as_arrays()
    return parts, init(parts, None, jax.random.PRNGKey(0), hp)


def test_relabelling_is_the_ensemble_mean_at_the_current_params(pebble_parts_state):
    parts, st = pebble_parts_state
    obs = jax.random.normal(jax.random.PRNGKey(2), (5, parts.env.obs_size))
    act = jax.random.uniform(jax.random.PRNGKey(3), (5, parts.env.action_size))
    batch = Transition(obs, act, jnp.full((5,), 7.0), obs, jnp.zeros(5))
    expected = jnp.mean(parts.nets.reward.apply(st.pref.params, obs, act), axis=0)
    got = phases.policy_reward(parts, st.disc.params, st.pref.params, batch)
    np.testing.assert_allclose(got, expected, rtol=1e-6)
    assert not np.allclose(got, 7.0)  # never the oracle reward


def test_first_session_resets_the_critic_only(pebble_parts_state, tiny_demos):
    parts, st = pebble_parts_state
    parts = parts._replace(cfg=dataclasses.replace(parts.cfg, reset_updates=0))
    ring = parts.ring_store.add(st.collect.ring, tiny_demos, jnp.arange(8) < 6)
    st = st.replace(collect=st.collect.replace(ring=ring))
    key = jax.random.PRNGKey(9)
    out = first_session(parts, st, key)
    fresh = parts.nets.critic.init(jax.random.split(key, 3)[1])
    leaves = jax.tree_util.tree_leaves
    for got, want in [
        (out.sac.critic, fresh),
        (out.sac.target_critic, fresh),
        (out.sac.actor, st.sac.actor),
    ]:
        for a, b in zip(leaves(got), leaves(want), strict=True):
            np.testing.assert_array_equal(a, b)
    assert int(out.pref.buffer.ptr) == parts.cfg.queries_initial


def test_tiny_run_explores_then_learns_from_queries(tiny_env, tiny_hparams):
    trainer = make_train(pebble_config(), tiny_env, None, tiny_hparams)
    state, metrics = jax.jit(jax.vmap(trainer.train))(jax.random.split(jax.random.PRNGKey(0), 2))
    np.testing.assert_array_equal(metrics["pref/queries"], [[6, 10, 10]] * 2)
    # the exploration phase fed B-Pref's running moments: one batch per update
    cfg = trainer.config
    explore_iters = (cfg.first_session_env_steps - cfg.warmup_env_steps) // cfg.n_envs
    count = explore_iters * cfg.n_policy_updates * cfg.sac_batch
    np.testing.assert_allclose(state.explore.count, count + 1e-4, rtol=1e-6)
    assert bool(np.all(metrics["health/critic_finite"])) and bool(np.all(state.collect.ring.valid))
    # without demonstrations there is no rho to report (it was 0/0, logged as NaN)
    assert "pref/weight_entropy" not in metrics and "pref/augmented_weight" not in metrics
    assert all(bool(np.all(np.isfinite(v))) for v in metrics.values()), metrics.keys()


def test_demo_transitions_keep_terminations_and_drop_truncated_ends(tiny_env):
    """Lengths 3 and 5 of a 5-step limit: the first ends in a termination at step 2, the second
    is full-length and loses its last step (no next observation). The kept rows come first,
    in (trajectory, step) order, then zeros."""
    kept, term = phases.demo_transition_mask(np.array([3, 5]), 5)
    np.testing.assert_array_equal(kept, [[1, 1, 1, 0, 0], [1, 1, 1, 1, 0]])
    np.testing.assert_array_equal(term, [[0, 0, 1, 0, 0], [0, 0, 0, 0, 0]])
    assert int(phases.n_demo_transitions(np.array([3, 5]), 5)) == 7
    L = tiny_env.episode_length
    obs = jnp.arange(2 * L, dtype=jnp.float32).reshape(2, L, 1) + 1
    obs = obs * (jnp.arange(L)[None, :, None] < jnp.array([3, L])[:, None, None])
    demos = TrajectoryBatch(obs, obs, obs[..., 0], jnp.array([3, L]))
    parts = make_parts(pebble_config(method="bc_pebble", replay_capacity=400), tiny_env)
    rows, count = phases.demo_transitions(parts, demos)
    n = 3 + L - 1
    assert int(count) == n and rows.obs.shape == (2 * L, 1)
    want = np.concatenate([np.arange(1, 4), np.arange(L + 1, 2 * L)])
    np.testing.assert_array_equal(rows.obs[:n, 0], want)
    np.testing.assert_array_equal(rows.next_obs[:n, 0], [2, 3, 0, *np.arange(L + 2, 2 * L + 1)])
    np.testing.assert_array_equal(np.flatnonzero(rows.terminated), [2])
    assert not np.any(rows.obs[n:]) and not np.any(rows.next_obs[n:])


def test_bc_pebble_clones_fills_the_replay_and_queries_the_demos(
    tiny_env, tiny_demos, tiny_hparams
):
    cfg = pebble_config(method="bc_pebble", replay_capacity=400, bc_steps=200, bc_batch=32)
    with pytest.raises(ValueError, match="would overwrite 152 demonstration transitions"):
        make_train(dataclasses.replace(cfg, replay_capacity=300), tiny_env, tiny_demos)
    long = dataclasses.replace(cfg, replay_capacity=150)  # the padded rows come first
    with pytest.raises(ValueError, match="below the 160 rows"):
        make_train(long, tiny_env, tiny_demos)
    trainer = make_train(cfg, tiny_env, tiny_demos, tiny_hparams)
    st = jax.jit(trainer.init)(jax.random.PRNGKey(0))
    n_rows = 8 * 19  # 8 full-length (20-step) episodes, each without its last step
    assert int(st.collect.replay.size) == n_rows
    np.testing.assert_array_equal(st.collect.replay.data.obs[:19], tiny_demos.obs[0, :19])
    np.testing.assert_array_equal(st.collect.replay.data.next_obs[:19], tiny_demos.obs[0, 1:])
    # the cloned actor's mean is closer to the demonstrated actions than a fresh actor's
    fresh = trainer.networks.actor.init(jax.random.PRNGKey(5))
    obs, act = tiny_demos.obs.reshape(-1, 2 + 2), tiny_demos.action.reshape(-1, 2)
    nll = lambda p: float(losses.bc_loss(*trainer.networks.actor.apply(p, obs), act))
    assert nll(st.sac.actor) < nll(fresh) - 0.1
    # with an empty ring, the first session's segments all come from the demonstrations
    parts = make_parts(cfg, tiny_env)
    key = jax.random.PRNGKey(3)
    pool = phases.query_pool(parts, st.demos, st.collect.ring)
    assert int(np.sum(pool.valid)) == 8 and bool(np.all(pool.valid[:8]))
    # ... and the session asks them there (an empty ring holds only zeros)
    out = first_session(parts._replace(cfg=dataclasses.replace(cfg, reset_updates=0)), st, key)
    assert int(out.pref.buffer.ptr) == cfg.queries_initial
    assert bool(np.all(np.any(out.pref.buffer.pairs.obs0[: cfg.queries_initial] != 0, axis=(1, 2))))


def test_bc_pebbles_lanes_write_their_own_demonstrations(tiny_env, tiny_demos, tiny_hparams):
    """Two dataset lanes of one program (``run_seeds(demos=...)``): each replay holds its own
    demonstrations from row 0, as many as their lengths give, and the unsupervised phase's k-NN
    reference starts after them (``phases.replay_demo_rows``). The lane given make_train's
    demonstrations repeats the run without lanes through the unsupervised phase, the
    sessions and the critic reset; the other learns its own. A lane's demonstrations that might
    not fit beside the run's env steps are refused before anything compiles."""
    from pail_jax.runner import run_seeds

    cfg = pebble_config(method="bc_pebble", replay_capacity=400, bc_steps=20, bc_batch=16)
    trainer = make_train(cfg, tiny_env, tiny_demos, tiny_hparams)
    steps = jnp.arange(tiny_demos.obs.shape[1])[None, :, None] < 12
    short = tiny_demos.replace(  # each episode cut at 12 steps: ends there, a termination
        obs=tiny_demos.obs * steps, action=tiny_demos.action * steps,
        oracle_reward=tiny_demos.oracle_reward * steps[..., 0],
        length=jnp.full_like(tiny_demos.length, 12),
    )  # fmt: skip
    both = jax.tree_util.tree_map(lambda *x: jnp.stack(x), tiny_demos, short)
    _, plain, _ = run_seeds(trainer, [0, 0], progress=False)
    st, hist, _ = run_seeds(trainer, [0, 0], demos=both, progress=False)
    for k, v in plain[-1].items():  # demonstrations as inputs, not constants: float precision
        np.testing.assert_allclose(hist[-1][k][0], v[0], rtol=2e-3, atol=1e-5, err_msg=k)
    assert not np.isclose(hist[-1]["train/critic_loss"][1], plain[-1]["train/critic_loss"][1])
    replay, steps = st.collect.replay, cfg.total_env_steps
    np.testing.assert_array_equal(replay.size, [8 * 19 + steps, 8 * 12 + steps])
    np.testing.assert_array_equal(replay.data.obs[0, :19], tiny_demos.obs[0, :19])
    np.testing.assert_array_equal(replay.data.obs[1, :12], tiny_demos.obs[0, :12])
    np.testing.assert_array_equal(replay.data.obs[1, 12:24], tiny_demos.obs[1, :12])
    assert float(replay.data.terminated[1, 11]) == 1.0 and float(replay.data.terminated[1, 10]) == 0
    parts = make_parts(cfg, tiny_env)
    rows = jax.vmap(lambda d: phases.replay_demo_rows(parts, d))(st.demos)
    np.testing.assert_array_equal(rows, [8 * 19, 8 * 12])
    tight = dataclasses.replace(cfg, replay_capacity=8 * 19 + cfg.total_env_steps)
    lane_trainer = make_train(tight, tiny_env, tiny_demos, tiny_hparams)
    with pytest.raises(ValueError, match="overwrite a lane's 160 demonstration transitions"):
        lane_trainer.init(jax.random.PRNGKey(0), None, tiny_demos)


def test_knn_state_entropy_matches_the_brute_force_over_blocks():
    """The blocked two-pass k-NN against numpy's brute force: duplicate states (a grid),
    unfilled rows, a reference that is not a whole number of blocks, and one of no more than
    ``k + 1`` blocks (every row a candidate)."""
    rng = np.random.default_rng(0)
    ref = np.round(rng.normal(size=(203, 3)) * 2) / 2  # many exact duplicates
    valid = rng.random(203) < 0.8
    obs = ref[rng.choice(np.flatnonzero(valid), 40)]
    for k, block in ((3, 8), (5, 32), (2, 64), (5, 64)):
        d = np.linalg.norm(obs[:, None] - ref[None], axis=-1)
        d[:, ~valid] = np.inf
        want = np.sort(d, axis=1)[:, k]
        got = losses.knn_state_entropy(
            jnp.asarray(obs), jnp.asarray(ref), jnp.asarray(valid), k, block
        )
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)
