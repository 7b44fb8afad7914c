"""The discriminator applied once to ``[agent; demo]`` (``TrainConfig.disc_one_pass``,
``updates.disc_update(one_pass=True)``), a speed lever: the same step as two applications (the
gradient penalty and SAIL's weights included, the logistic objective too), from a program with
fewer matrix products."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pail_jax.algorithms.updates import adam, disc_update
from pail_jax.networks import make_discriminator

O, A, B = 4, 2, 40  # the penalty interpolates agent and demonstration rows: one batch size


def _step(one_pass: bool, objective: str, sail: bool):
    net = make_discriminator(O, A, (16, 16), output="tanh" if objective == "mce_irl" else "linear")
    k = jax.random.split(jax.random.PRNGKey(5), 6)
    params = net.init(k[0])
    agent = jax.random.normal(k[1], (B, O)), jnp.tanh(jax.random.normal(k[2], (B, A)))
    demo = jax.random.normal(k[3], (B, O)) + 0.5, jnp.tanh(jax.random.normal(k[4], (B, A)))

    def step(params):
        return disc_update(
            net.apply, params, adam(jnp.float32(1e-2)).init(params), *agent, *demo, k[5],
            weight_decay=jnp.float32(1e-3), grad_penalty=10.0,
            demo_weight=jax.nn.sigmoid(demo[0][:, 0]) if sail else None,
            objective=objective, one_pass=one_pass,
        )  # fmt: skip

    dots = sum(e.primitive.name == "dot_general" for e in jax.make_jaxpr(step)(params).eqns)
    return jax.jit(step)(params), dots


@pytest.mark.parametrize(("objective", "sail"), [("mce_irl", True), ("logistic", False)])
def test_one_pass_takes_the_same_step_from_fewer_matrix_products(objective, sail):
    (p1, _, m1), dots1 = _step(True, objective, sail)
    (p2, _, m2), dots2 = _step(False, objective, sail)
    jax.tree_util.tree_map(
        lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-7), p1, p2
    )
    for name in m2:
        np.testing.assert_allclose(m1[name], m2[name], rtol=1e-5, atol=1e-7, err_msg=name)
    assert float(m2["train/disc_grad_penalty"]) > 0  # the penalty is in both steps
    assert dots1 < dots2  # one application's forward and backward products, not two
