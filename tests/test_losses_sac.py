import jax
import jax.numpy as jnp
import numpy as np

from pail_jax import losses


def test_sac_target_hand_values_and_termination():
    r = jnp.array([1.0, 2.0])
    term = jnp.array([0.0, 1.0])
    q1, q2 = jnp.array([3.0, 5.0]), jnp.array([4.0, 1.0])
    logp = jnp.array([0.5, 0.5])
    y = losses.sac_target(r, term, q1, q2, logp, alpha=0.2, discount=0.9)
    # first: 1 + 0.9 * (min(3, 4) - 0.2 * 0.5) = 1 + 0.9 * 2.9 ; second terminated: 2
    np.testing.assert_allclose(y, [1 + 0.9 * 2.9, 2.0], rtol=1e-6)


def test_sac_target_stops_gradient():
    g = jax.grad(
        lambda q: losses.sac_target(
            jnp.ones(1), jnp.zeros(1), q, q + 1, jnp.zeros(1), alpha=0.1, discount=0.9
        ).sum()
    )(jnp.ones(1))
    np.testing.assert_array_equal(g, 0.0)


def test_critic_actor_alpha_losses_hand_values():
    np.testing.assert_allclose(
        losses.sac_critic_loss(jnp.array([1.0]), jnp.array([3.0]), jnp.array([2.0])), [1.0]
    )
    np.testing.assert_allclose(
        losses.sac_actor_loss(jnp.array([-1.0]), jnp.array([2.0]), jnp.array([5.0]), alpha=0.5),
        [-0.5 - 2.0],
    )
    la = jnp.log(0.5)
    np.testing.assert_allclose(
        losses.sac_alpha_loss(la, jnp.array([1.0]), target_entropy=-2.0), [la * 1.0], rtol=1e-6
    )
    # d/dlog_alpha of -log_alpha (logp + H) with logp + H = -1 is +1: alpha grows when the
    # entropy is below target (logp too high), shrinks here.
    g = jax.grad(lambda x: losses.sac_alpha_loss(x, jnp.array([1.0]), target_entropy=-2.0).sum())
    np.testing.assert_allclose(g(la), 1.0)


def test_sac_losses_jit_equals_no_jit():
    key = jax.random.PRNGKey(0)
    a, b, c, d = jax.random.normal(key, (4, 7))
    args = (a, jnp.zeros(7), b, c, d)
    np.testing.assert_allclose(
        jax.jit(lambda *x: losses.sac_target(*x, alpha=0.2, discount=0.99))(*args),
        losses.sac_target(*args, alpha=0.2, discount=0.99),
        rtol=1e-6,
    )
    np.testing.assert_allclose(
        jax.jit(losses.sac_critic_loss)(a, b, c), losses.sac_critic_loss(a, b, c), rtol=1e-6
    )
