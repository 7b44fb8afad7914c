import jax
import jax.numpy as jnp
import numpy as np

from pail_jax.buffers import TrajectoryBatch, make_trajectory_store
from pail_jax.losses.preference import ensemble_disagreement, segment_return
from pail_jax.queries import disagreement_scores, sample_segments, select_queries


def _store(lengths, L=12, O=2, A=1):
    n = len(lengths)
    store = make_trajectory_store(n, L, O, A)
    rng = np.random.default_rng(0)
    batch = TrajectoryBatch(
        obs=jnp.asarray(rng.normal(size=(n, L, O)), jnp.float32),
        action=jnp.asarray(rng.normal(size=(n, L, A)), jnp.float32),
        oracle_reward=jnp.ones((n, L)),
        length=jnp.asarray(lengths, jnp.int32),
    )
    return store.add(store.init(), batch, jnp.ones(n, bool))


def ensemble_fn(params, obs, action):
    """Three linear 'members' with different weights: rewards [3, ...]."""
    return jnp.einsum("m,...->m...", params, obs[..., 0] + action[..., 0])


def test_short_trajectories_are_masked_not_padded():
    state = _store([4, 4, 4])
    obs, _, oracle, mask, _ = sample_segments(state, jax.random.PRNGKey(0), 16, 6)
    assert obs.shape == (16, 6, 2) and mask.shape == (16, 6)
    np.testing.assert_array_equal(mask.sum(1), 4.0)
    np.testing.assert_array_equal(oracle * (1 - mask), 0.0)  # no invented reward


def test_segments_stay_inside_long_trajectories():
    state = _store([12, 9])
    _, _, _, mask, _ = sample_segments(state, jax.random.PRNGKey(1), 64, 5)
    np.testing.assert_array_equal(mask, 1.0)


def test_disagreement_picks_highest_std():
    state = _store([12] * 5)
    params = jnp.array([1.0, -1.0, 0.5])
    key = jax.random.PRNGKey(3)
    pairs, r0, r1 = select_queries(
        state,
        key,
        n=4,
        segment_length=5,
        sampler="disagreement",
        ensemble_fn=ensemble_fn,
        params=params,
        n_candidates=20,
    )
    # Recompute the candidates the sampler drew and their scores by hand.
    cand, _, _ = select_queries(state, key, n=20, segment_length=5, sampler="uniform")
    ret0 = segment_return(ensemble_fn(params, cand.obs0, cand.action0), cand.mask0)
    ret1 = segment_return(ensemble_fn(params, cand.obs1, cand.action1), cand.mask1)
    std = np.asarray(ensemble_disagreement(ret0, ret1))
    picked = np.asarray(disagreement_scores(ensemble_fn, params, pairs))
    np.testing.assert_allclose(np.sort(picked), np.sort(std)[-4:], rtol=1e-6)
    assert r0.shape == (4, 5) and r1.shape == (4, 5)


def test_entropy_sampler_runs_and_unknown_sampler_raises():
    state = _store([12] * 3)
    pairs, _, _ = select_queries(
        state,
        jax.random.PRNGKey(0),
        n=2,
        segment_length=5,
        sampler="entropy",
        ensemble_fn=ensemble_fn,
        params=jnp.ones(3),
        n_candidates=6,
    )
    assert pairs.obs0.shape == (2, 5, 2)
    try:
        select_queries(state, jax.random.PRNGKey(0), n=2, segment_length=5, sampler="bogus")
    except ValueError as e:
        assert "uniform" in str(e)
    else:
        raise AssertionError("unknown sampler accepted")


def test_first_pool_draws_first_segments_from_the_pool_only():
    n, L = 6, 8
    store = make_trajectory_store(n, L, 2, 1)
    batch = TrajectoryBatch(
        obs=jnp.zeros((n, L, 2)),
        action=jnp.zeros((n, L, 1)),
        oracle_reward=jnp.broadcast_to(jnp.arange(n, dtype=jnp.float32)[:, None], (n, L)),
        length=jnp.full((n,), L, jnp.int32),
    )
    state = store.add(store.init(), batch, jnp.ones(n, bool))
    pool = jnp.arange(n) >= 4  # trajectories 4 and 5, e.g. the augmented slots
    for sampler in ("uniform", "disagreement"):
        _, r0, r1 = select_queries(
            state,
            jax.random.PRNGKey(2),
            n=32,
            segment_length=4,
            sampler=sampler,
            ensemble_fn=ensemble_fn,
            params=jnp.array([1.0, -1.0, 0.5]),
            n_candidates=64,
            first_pool=pool,
        )
        first, second = set(np.asarray(r0[:, 0]).tolist()), set(np.asarray(r1[:, 0]).tolist())
        assert first <= {4.0, 5.0}, (sampler, first)
        assert len(second - {4.0, 5.0}) > 0, (sampler, second)
    # A pool that marks no valid trajectory falls back to all of them.
    _, r0, _ = select_queries(
        state, jax.random.PRNGKey(2), n=64, segment_length=4, sampler="uniform",
        first_pool=jnp.zeros(n, bool),
    )  # fmt: skip
    assert len(set(np.asarray(r0[:, 0]).tolist())) > 2
