import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pail_jax.teacher import TeacherParams, teacher_labels

KEY = jax.random.PRNGKey(0)
ONES = jnp.ones((3, 4))


def _label(r0, r1, params=None, mask0=None, mask1=None, key=KEY):
    params = TeacherParams() if params is None else params
    mask0 = jnp.ones_like(r0) if mask0 is None else mask0
    mask1 = jnp.ones_like(r1) if mask1 is None else mask1
    return teacher_labels(key, r0, r1, mask0, mask1, params)


def test_oracle_prefers_higher_return():
    r0 = jnp.array([[1.0, 1.0], [3.0, 3.0]])
    r1 = jnp.array([[2.0, 2.0], [0.0, 0.0]])
    label, answered = _label(r0, r1)
    np.testing.assert_array_equal(label, [1.0, 0.0])
    assert bool(answered.all())


def test_oracle_uses_masks():
    r0 = jnp.array([[1.0, 100.0]])
    r1 = jnp.array([[2.0, 0.0]])
    label, _ = _label(r0, r1, mask0=jnp.array([[1.0, 0.0]]))
    np.testing.assert_array_equal(label, [1.0])


def test_stochastic_matches_bradley_terry():
    n = 20000
    r0 = jnp.zeros((n, 2))
    r1 = jnp.tile(jnp.array([[0.5, 0.0]]), (n, 1))
    label, _ = _label(r0, r1, TeacherParams(rationality=2.0))
    assert float(label.mean()) == pytest.approx(1 / (1 + np.exp(-1.0)), abs=0.01)


def test_myopic_weighs_recent_steps():
    # Undiscounted: 10 vs 9 (segment 0 better); with gamma = 0.5 the late steps dominate.
    r0 = jnp.array([[10.0, 0.0, 0.0]])
    r1 = jnp.array([[0.0, 0.0, 9.0]])
    assert float(_label(r0, r1)[0][0]) == 0.0
    label, _ = _label(r0, r1, TeacherParams(myopic_gamma=0.5))
    assert float(label[0]) == 1.0  # 10 * 0.25 = 2.5 < 9


def test_myopic_counts_from_last_valid_step():
    r0 = jnp.array([[0.0, 4.0, 0.0]])  # last valid step is index 1
    r1 = jnp.array([[0.0, 0.0, 3.0]])
    mask0 = jnp.array([[1.0, 1.0, 0.0]])
    label, _ = _label(r0, r1, TeacherParams(myopic_gamma=0.5), mask0=mask0)
    assert float(label[0]) == 0.0  # 4 at the segment's end weighs 1, beats 3


def test_skip_and_equal():
    r0 = jnp.array([[0.1], [5.0], [5.0]])
    r1 = jnp.array([[0.2], [5.05], [9.0]])
    params = TeacherParams(skip_threshold=1.0, equal_threshold=0.1)
    label, answered = _label(r0, r1, params)
    np.testing.assert_array_equal(answered, [False, True, True])
    np.testing.assert_allclose(label[1:], [0.5, 1.0])


def test_mistake_flips_with_probability():
    n = 20000
    r0 = jnp.zeros((n, 1))
    r1 = jnp.ones((n, 1))
    label, _ = _label(r0, r1, TeacherParams(mistake_prob=0.2))
    assert float(1.0 - label.mean()) == pytest.approx(0.2, abs=0.01)
    assert bool(jnp.all((label == 0) | (label == 1)))


def test_teacher_jit_equals_no_jit():
    r0, r1 = jax.random.normal(KEY, (2, 16, 5))
    params = TeacherParams(rationality=1.0, mistake_prob=0.1)
    f = lambda: _label(r0, r1, params)
    np.testing.assert_array_equal(jax.jit(f)()[0], f()[0])
