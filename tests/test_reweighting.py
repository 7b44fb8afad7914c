import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pail_jax.reweighting import augmentation_draw, discounted_return, softmax_weights


def test_discounted_return_masks_padding():
    r = jnp.array([[1.0, 1.0, 1.0, 9.0]])
    m = jnp.array([[1.0, 1.0, 1.0, 0.0]])
    np.testing.assert_allclose(discounted_return(r, m, discount=0.5), [1.75])


def _objective(rho, returns, beta):
    return jnp.sum(rho * returns) - beta * jnp.sum(rho * jnp.log(rho))


def _project_simplex(v):
    """Euclidean projection onto the probability simplex (Duchi et al., 2008)."""
    u = jnp.sort(v)[::-1]
    css = jnp.cumsum(u)
    k = jnp.arange(1, v.shape[0] + 1)
    cond = u - (css - 1) / k > 0
    r = jnp.max(jnp.where(cond, k, 0))
    theta = (css[r - 1] - 1) / r
    return jnp.maximum(v - theta, 1e-12)


@pytest.mark.parametrize("beta", [0.5, 2.0, 10.0])
def test_softmax_weights_solve_eq5(beta):
    returns = jnp.array([3.0, 1.0, 2.5, -1.0, 0.0])
    grad = jax.grad(_objective)

    # Small steps: the entropy's curvature beta / rho is large where rho is small.
    def step(rho, _):
        return _project_simplex(rho + 2e-4 * grad(rho, returns, beta)), None

    rho, _ = jax.jit(lambda r: jax.lax.scan(step, r, None, length=200_000))(jnp.full(5, 0.2))
    closed = softmax_weights(returns, jnp.ones(5, bool), beta)
    np.testing.assert_allclose(closed, rho, atol=2e-3)
    assert _objective(closed, returns, beta) >= _objective(rho, returns, beta) - 1e-5


def test_softmax_weights_uniform_for_inf_and_masks_invalid():
    valid = jnp.array([True, True, False, True])
    w = softmax_weights(jnp.array([5.0, -3.0, 100.0, 1.0]), valid, jnp.inf)
    np.testing.assert_allclose(w, [1 / 3, 1 / 3, 0.0, 1 / 3], rtol=1e-6)


def test_softmax_weights_stable_for_huge_returns():
    w = softmax_weights(jnp.array([1e4, 1e4 - 1.0]), jnp.ones(2, bool), 1e-3)
    assert np.all(np.isfinite(w)) and w[0] == pytest.approx(1.0)


def test_augmentation_topm_when_beta_zero():
    ret = jnp.array([0.1, 5.0, 3.0, 9.0, 4.0])
    valid = jnp.array([True, True, True, False, True])
    idx = augmentation_draw(jax.random.PRNGKey(0), ret, valid, 0.0, m=3)
    assert sorted(np.asarray(idx).tolist()) == [1, 2, 4]


def test_augmentation_sampling_follows_eq10():
    ret = jnp.array([0.0, np.log(3.0)])
    draw = jax.vmap(lambda k: augmentation_draw(k, ret, jnp.ones(2, bool), 1.0, m=1)[0])
    picks = draw(jax.random.split(jax.random.PRNGKey(0), 20000))
    assert np.mean(np.asarray(picks) == 1) == pytest.approx(0.75, abs=0.015)


def test_locomotion_preference_return_tells_long_runs_from_falls():
    """At gamma 0.99 a run that falls at step 450 and a 1000-step run get nearly the same
    r^p(tau) and so the same weight; the locomotion preset's gamma = 1 separates them."""
    from pail_jax.presets import locomotion_preset

    _, hp = locomotion_preset("hopper", "pail", "M")
    assert float(hp.pref_discount) == 1.0
    t = jnp.arange(1000)
    mask = jnp.stack([t < 450, t < 1000]).astype(jnp.float32)
    r = jnp.full((2, 1000), 0.5)
    valid = jnp.ones(2, bool)
    for gamma, min_ratio in ((0.99, None), (float(hp.pref_discount), 100.0)):
        ret = discounted_return(r, mask, discount=gamma)
        w = softmax_weights(ret, valid, beta=float(hp.beta))
        if min_ratio is None:
            assert float(w[1] / w[0]) < 1.05  # indistinguishable
        else:
            assert float(w[1] / w[0]) > min_ratio
