import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pail_jax import losses


def test_segment_return_respects_mask():
    r = jnp.array([[1.0, 2.0, 100.0]])
    m = jnp.array([[1.0, 1.0, 0.0]])
    np.testing.assert_allclose(losses.segment_return(r, m), [3.0])


def test_bt_probability_is_eq3():
    r0, r1 = jnp.array(1.0), jnp.array(3.0)
    expected = np.exp(3.0) / (np.exp(1.0) + np.exp(3.0))
    assert losses.bt_probability(r0, r1) == pytest.approx(expected, rel=1e-6)


def test_bt_loss_hard_and_soft_labels():
    r0 = jnp.array([[1.0, 0.0], [1.0, 0.0], [1.0, 0.0]])
    r1 = jnp.array([[2.0, 1.0], [2.0, 1.0], [2.0, 1.0]])
    mask = jnp.ones((3, 2))
    label = jnp.array([1.0, 0.0, 0.5])
    p1 = np.exp(3.0) / (np.exp(1.0) + np.exp(3.0))
    expected = [-np.log(p1), -np.log(1 - p1), -0.5 * np.log(p1) - 0.5 * np.log(1 - p1)]
    np.testing.assert_allclose(losses.bt_loss(r0, r1, mask, mask, label), expected, rtol=1e-5)
    jitted = jax.jit(losses.bt_loss)(r0, r1, mask, mask, label)
    np.testing.assert_allclose(jitted, expected, rtol=1e-5)


def test_bt_loss_ignores_masked_steps():
    mask = jnp.array([[1.0, 0.0]])
    a = losses.bt_loss(
        jnp.array([[1.0, 50.0]]), jnp.array([[2.0, -50.0]]), mask, mask, jnp.array([1.0])
    )
    b = losses.bt_loss(
        jnp.array([[1.0, 0.0]]), jnp.array([[2.0, 0.0]]), mask, mask, jnp.array([1.0])
    )
    np.testing.assert_allclose(a, b)


def test_ensemble_disagreement_is_std_of_probabilities():
    ret0 = jnp.array([[0.0, 0.0], [0.0, 0.0]])
    ret1 = jnp.array([[0.0, 2.0], [0.0, -2.0]])
    p = 1 / (1 + np.exp(-2.0))
    np.testing.assert_allclose(
        losses.ensemble_disagreement(ret0, ret1), [0.0, np.std([p, 1 - p])], rtol=1e-6
    )
