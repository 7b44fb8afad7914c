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


def test_sail_threshold_and_weights_hand_values():
    """SPEC: r = [0.5, 1, 1.5, 2], t = 5.5e5, t0 = 1e5, T = 1e6: k = 0.9544375; soft weights
    [0.3883, 0.5114, 0.6331, 0.7399], hard [0, 1, 1, 1]; all 1 before t0."""
    r = jnp.array([0.5, 1.0, 1.5, 2.0, 99.0])
    valid = jnp.array([True, True, True, True, False])  # a padded step never counts
    k = losses.sail_threshold(r, valid, 5.5e5, t0=1e5, horizon=1e6, power=3.0)
    np.testing.assert_allclose(k, 0.9544375, rtol=1e-6)
    soft = losses.sail_weights(r[:4], k, 5.5e5, t0=1e5, mode="soft")
    np.testing.assert_allclose(soft, [0.3883, 0.5114, 0.6331, 0.7399], atol=1e-4)
    hard = losses.sail_weights(r[:4], k, 5.5e5, t0=1e5, mode="hard")
    np.testing.assert_array_equal(hard, [0, 1, 1, 1])
    np.testing.assert_array_equal(losses.sail_weights(r[:4], k, 5e4, t0=1e5), 1.0)
    k0 = losses.sail_threshold(r, valid, 0.0, t0=1e5, horizon=1e6)
    np.testing.assert_allclose(k0, 1.0)  # the lower median before the schedule starts
    jitted = jax.jit(lambda r: losses.sail_threshold(r, valid, 5.5e5, t0=1e5, horizon=1e6))
    np.testing.assert_allclose(jitted(r), k, rtol=1e-6)


def test_weights_of_one_reduce_sail_to_the_mce_irl_loss():
    a, d = jnp.array([0.2, -0.1, 0.4]), jnp.array([0.5, 0.9])
    plain = losses.mce_irl_discriminator_loss(a, d)
    ones = losses.mce_irl_discriminator_loss(a, d, demo_weight=jnp.ones(2))
    np.testing.assert_allclose(ones, plain, rtol=1e-7)
    half = losses.mce_irl_discriminator_loss(a, d, demo_weight=jnp.array([1.0, 0.0]))
    np.testing.assert_allclose(half, jnp.mean(a) - 0.25, rtol=1e-6)
    g = jax.grad(
        lambda d: losses.mce_irl_discriminator_loss(a, d, demo_weight=jnp.array([1.0, 0.5]))
    )(d)
    np.testing.assert_allclose(g, [-0.5, -0.25], rtol=1e-6)


def test_discriminator_outputs_and_their_bounds():
    """The logit f through each output: tanh and sigmoid scaled by the bound, the logit itself,
    and f-IRL's clip to +-bound (linear inside, zero gradient beyond); a bound must be > 0."""
    from pail_jax.config import TrainConfig
    from pail_jax.networks import make_discriminator

    obs, act = jnp.array([[0.0], [1.0], [2.0]]), jnp.zeros((3, 1))
    logit = make_discriminator(1, 1, (), output="linear")  # one dense layer: f = w . x + b
    params = jax.tree_util.tree_map(jnp.zeros_like, logit.init(jax.random.PRNGKey(0)))
    (layer,) = params["params"].values()
    layer["kernel"] = jnp.array([[10.0], [0.0]])  # f = 10 obs - 3: -3, 7, 17
    layer["bias"] = jnp.array([-3.0])
    f = np.array([-3.0, 7.0, 17.0])
    np.testing.assert_allclose(logit.apply(params, obs, act), f)
    expect = {"tanh": 10 * np.tanh(f), "sigmoid": 10 / (1 + np.exp(-f)), "clip": [-3, 7, 10]}
    for output, want in expect.items():
        net = make_discriminator(1, 1, (), output=output, reward_bound=10.0)
        np.testing.assert_allclose(net.apply(params, obs, act), want, rtol=1e-6)
    clip = make_discriminator(1, 1, (), output="clip", reward_bound=10.0)
    grad = jax.grad(lambda p: clip.apply(p, obs, act).sum())(params)
    (g,) = grad["params"].values()
    assert g["bias"][0] == pytest.approx(2.0)  # the two samples inside the bound
    with pytest.raises(ValueError, match="reward_bound must be > 0"):
        TrainConfig(task="gridworld", disc_output="clip", reward_bound=0.0).validate()
