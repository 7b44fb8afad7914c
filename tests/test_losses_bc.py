import jax
import jax.numpy as jnp
import numpy as np
from scipy import stats

from pail_jax import losses
from pail_jax.networks import sample_tanh_gaussian


def test_tanh_gaussian_log_prob_hand_value():
    mean, log_std = jnp.array([0.3]), jnp.array([np.log(0.5)])
    a = jnp.array([0.2])
    u = np.arctanh(0.2)
    expected = stats.norm(0.3, 0.5).logpdf(u) - np.log(1 - 0.2**2)
    np.testing.assert_allclose(losses.tanh_gaussian_log_prob(mean, log_std, a), expected, rtol=1e-4)


def test_log_prob_matches_sampler():
    key = jax.random.PRNGKey(0)
    mean, log_std = jnp.array([[0.1, -0.4]]), jnp.array([[-1.0, -0.5]])
    a, logp = sample_tanh_gaussian(key, mean, log_std)
    np.testing.assert_allclose(losses.tanh_gaussian_log_prob(mean, log_std, a), logp, rtol=1e-3)


def test_bc_loss_mask_and_jit():
    mean, log_std = jnp.zeros((3, 2)), jnp.zeros((3, 2))
    a = jnp.array([[0.1, 0.1], [0.5, -0.5], [0.9, 0.9]])
    mask = jnp.array([1.0, 1.0, 0.0])
    full = -losses.tanh_gaussian_log_prob(mean, log_std, a)
    np.testing.assert_allclose(losses.bc_loss(mean, log_std, a, mask), full[:2].mean(), rtol=1e-6)
    np.testing.assert_allclose(
        jax.jit(losses.bc_loss)(mean, log_std, a, mask),
        losses.bc_loss(mean, log_std, a, mask),
        rtol=1e-6,
    )
    # Maximising the likelihood moves the mean towards the demonstrated action.
    g = jax.grad(lambda m: losses.bc_loss(m, log_std[:1], a[1:2]))(mean[:1])
    assert g[0, 0] < 0 and g[0, 1] > 0
