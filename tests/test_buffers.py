import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pail_jax.buffers import (
    SegmentPair,
    TrajectoryBatch,
    Transition,
    make_preference_buffer,
    make_replay_buffer,
    make_trajectory_store,
    sample_index,
)
from pail_jax.buffers.trajectory import searchsorted_method


def _transitions(start, n, O=3, A=2):
    v = jnp.arange(start, start + n, dtype=jnp.float32)
    return Transition(
        obs=jnp.tile(v[:, None], (1, O)),
        action=jnp.tile(v[:, None], (1, A)),
        reward=v,
        next_obs=jnp.tile(v[:, None] + 1, (1, O)),
        terminated=jnp.zeros(n),
    )


def test_replay_fill_wrap_and_dtypes():
    buf = make_replay_buffer(5, 3, 2)
    s = buf.init()
    assert s.data.obs.dtype == jnp.float32 and s.ptr.dtype == jnp.int32
    s = buf.add(s, _transitions(0, 3))
    assert int(s.size) == 3 and int(s.ptr) == 3 and not bool(buf.can_sample(s, 4))
    s = jax.jit(buf.add)(s, _transitions(3, 4))  # wraps: slots 3, 4, 0, 1
    assert int(s.size) == 5 and int(s.ptr) == 2
    np.testing.assert_array_equal(s.data.reward, [5, 6, 2, 3, 4])
    batch = buf.sample(s, jax.random.PRNGKey(0), 64)
    assert set(np.asarray(batch.reward).tolist()) <= {2.0, 3.0, 4.0, 5.0, 6.0}
    np.testing.assert_array_equal(batch.next_obs[:, 0], batch.obs[:, 0] + 1)


def test_replay_samples_only_filled_slots():
    buf = make_replay_buffer(100, 3, 2)
    s = buf.add(buf.init(), _transitions(1, 4))
    r = buf.sample(s, jax.random.PRNGKey(1), 256).reward
    assert float(r.min()) >= 1.0 and float(r.max()) <= 4.0


def test_bad_sizes_raise():
    with pytest.raises(ValueError, match="capacity"):
        make_replay_buffer(0, 3, 2)
    with pytest.raises(ValueError):
        make_trajectory_store(4, 0, 3, 2)
    with pytest.raises(ValueError):
        make_preference_buffer(0, 10, 3, 2)


def _trajs(n, L, lengths, value):
    return TrajectoryBatch(
        obs=jnp.full((n, L, 2), value, jnp.float32),
        action=jnp.full((n, L, 1), value, jnp.float32),
        oracle_reward=jnp.full((n, L), value, jnp.float32),
        length=jnp.asarray(lengths, jnp.int32),
    )


def test_trajectory_store_masked_add_wrap_and_zero_padding():
    store = make_trajectory_store(3, 5, 2, 1)
    s = store.init()
    s = store.add(s, _trajs(3, 5, [5, 2, 4], 1.0), jnp.array([True, False, True]))
    np.testing.assert_array_equal(s.valid, [True, True, False])
    np.testing.assert_array_equal(s.trajs.length[:2], [5, 4])
    np.testing.assert_array_equal(s.trajs.oracle_reward[1], [1, 1, 1, 1, 0])  # padding zeroed
    s = store.add(s, _trajs(2, 5, [3, 3], 2.0), jnp.array([True, True]))  # slot 2 then wraps to 0
    np.testing.assert_array_equal(s.trajs.length, [3, 4, 3])
    assert int(s.count) == 4 and int(s.ptr) == 1 and bool(s.valid.all())
    mask = s.trajs.step_mask()
    assert mask.dtype == jnp.float32 and mask.shape == (3, 5)


def test_trajectory_store_sampling_follows_weights_and_lengths():
    store = make_trajectory_store(3, 6, 2, 1)
    batch = TrajectoryBatch(
        obs=jnp.tile(jnp.arange(3.0)[:, None, None], (1, 6, 2)),
        action=jnp.zeros((3, 6, 1)),
        oracle_reward=jnp.zeros((3, 6)),
        length=jnp.array([6, 2, 6], jnp.int32),
    )
    s = store.add(store.init(), batch, jnp.ones(3, bool))
    obs, _ = store.sample_steps(s, jax.random.PRNGKey(0), jnp.array([0.0, 1.0, 0.0]), 128)
    np.testing.assert_array_equal(obs[:, 0], 1.0)  # only trajectory 1 has weight
    w = jnp.array([0.25, 0.0, 0.75])
    obs, _ = store.sample_steps(s, jax.random.PRNGKey(1), w, 8000)
    assert float(jnp.mean(obs[:, 0] == 2.0)) == pytest.approx(0.75, abs=0.02)


def test_sample_index_looks_small_cdfs_up_in_one_pass_with_the_searchs_indices():
    # zero weights (ties in the CDF, invalid slots) and a 5 000-draw batch, as the
    # discriminator's demonstration sampling; the binary search is the reference
    w = jnp.array([0.0, 2.0, 0.0, 0.0, 1.0, 3.0, 0.0, 0.5] * 3 + [0.0])
    key = jax.random.PRNGKey(3)
    idx = sample_index(key, w, (5000,))
    cdf = jnp.cumsum(w)
    u = jax.random.uniform(key, (5000,)) * cdf[-1]
    ref = jnp.minimum(jnp.searchsorted(cdf, u, side="right", method="scan"), w.shape[0] - 1)
    np.testing.assert_array_equal(idx, ref)
    assert not np.any(np.asarray(w)[np.asarray(idx)] == 0.0)  # never a zero-weight slot
    assert searchsorted_method(25, 5000) == "compare_all"
    assert searchsorted_method(1_000_000, 256) == "scan"  # a replay-sized CDF searches
    assert searchsorted_method(2048, 1 << 14) == "scan"  # too many comparisons in all
    # one fused comparison: no loop beyond the draws' own (the CPU's threefry is a rolled
    # loop), where the search adds one
    loops = lambda f: jax.jit(f).lower(key, w).as_text().count("stablehlo.while")
    draws = loops(lambda k, w: jax.random.uniform(k, (5000,)) * jnp.cumsum(w)[-1])
    assert loops(lambda k, w: sample_index(k, w, (5000,))) == draws
    search = lambda k, w: jnp.searchsorted(jnp.cumsum(w), jax.random.uniform(k, (5000,)))
    assert loops(search) == draws + 1


def test_trajectory_store_never_samples_padding():
    store = make_trajectory_store(1, 6, 2, 1)
    batch = TrajectoryBatch(
        obs=jnp.arange(6.0)[None, :, None] * jnp.ones((1, 6, 2)) + 1.0,
        action=jnp.zeros((1, 6, 1)),
        oracle_reward=jnp.zeros((1, 6)),
        length=jnp.array([3], jnp.int32),
    )
    s = store.add(store.init(), batch, jnp.ones(1, bool))
    obs, _ = store.sample_steps(s, jax.random.PRNGKey(2), jnp.ones(1), 500)
    assert set(np.asarray(obs[:, 0]).tolist()) == {1.0, 2.0, 3.0}


def test_preference_buffer_add_skip_and_sample():
    buf = make_preference_buffer(4, 3, 2, 1)
    s = buf.init()
    pairs = SegmentPair(
        obs0=jnp.zeros((3, 3, 2)),
        action0=jnp.zeros((3, 3, 1)),
        mask0=jnp.ones((3, 3)),
        obs1=jnp.ones((3, 3, 2)),
        action1=jnp.ones((3, 3, 1)),
        mask1=jnp.ones((3, 3)),
        label=jnp.array([1.0, 0.0, 0.5]),
    )
    s = buf.add(s, pairs, jnp.array([True, False, True]))
    assert int(s.ptr) == 3
    np.testing.assert_array_equal(s.valid, [True, False, True, False])
    np.testing.assert_array_equal(s.pairs.label[:3], [1.0, 0.0, 0.5])
    s = buf.add(s, pairs, jnp.ones(3, bool))  # only one slot left: the rest is dropped
    assert int(s.ptr) == 6
    np.testing.assert_array_equal(s.valid, [True, False, True, True])
