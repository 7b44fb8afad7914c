import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pail_jax import losses


def test_mce_irl_loss_hand_value_and_weight_decay():
    agent, demo = jnp.array([1.0, 3.0]), jnp.array([0.5, 0.5, 2.0])
    assert losses.mce_irl_discriminator_loss(agent, demo) == pytest.approx(2.0 - 1.0)
    params = {"w": jnp.array([1.0, 2.0]), "b": jnp.array([2.0])}  # 0.5 * (1 + 4 + 4) = 4.5
    val = losses.mce_irl_discriminator_loss(agent, demo, params=params, weight_decay=0.1)
    assert val == pytest.approx(1.0 + 0.45)


def test_mce_irl_needs_params_for_decay():
    with pytest.raises(ValueError, match="params"):
        losses.mce_irl_discriminator_loss(jnp.ones(2), jnp.ones(2), weight_decay=0.1)


def test_mce_irl_gradient_signs():
    g_agent, g_demo = jax.grad(losses.mce_irl_discriminator_loss, argnums=(0, 1))(
        jnp.ones(4), jnp.ones(2)
    )
    np.testing.assert_allclose(g_agent, 0.25)  # minimising pushes agent rewards down
    np.testing.assert_allclose(g_demo, -0.5)  # and demonstration rewards up


def test_gail_loss_hand_value():
    val = losses.gail_discriminator_loss(jnp.array([0.0]), jnp.array([0.0]))
    assert val == pytest.approx(2 * np.log(2.0), rel=1e-6)
    val = losses.gail_discriminator_loss(jnp.array([-2.0]), jnp.array([1.0]))
    assert val == pytest.approx(np.log1p(np.exp(-1.0)) + np.log1p(np.exp(-2.0)), rel=1e-6)


def test_gradient_penalty_linear_function():
    w = jnp.array([3.0, 4.0])  # ||grad|| = 5 everywhere
    fn = lambda x: jnp.dot(w, x)
    x = jnp.ones((6, 2))
    val = losses.gradient_penalty(fn, x, -x, jax.random.PRNGKey(0))
    assert val == pytest.approx(16.0, rel=1e-5)
    val = losses.gradient_penalty(fn, x, -x, jax.random.PRNGKey(0), target=5.0)
    assert val == pytest.approx(0.0, abs=1e-6)


def test_adversarial_jit_equals_no_jit():
    a, d = jax.random.normal(jax.random.PRNGKey(1), (2, 9))
    np.testing.assert_allclose(
        jax.jit(losses.mce_irl_discriminator_loss)(a, d), losses.mce_irl_discriminator_loss(a, d)
    )
    np.testing.assert_allclose(
        jax.jit(losses.gail_discriminator_loss)(a, d),
        losses.gail_discriminator_loss(a, d),
        rtol=1e-6,
    )
