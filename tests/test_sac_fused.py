"""The fused SAC update (``TrainConfig.sac_fused``, ``updates.sac_update(fused=True)``): one
backward pass, the actor's loss on the critic before the step (brax's order), against
separately computed gradients; the critic's half of the step equals the default update's. And
the vmapped twin critic (``TrainConfig.critic_vmap``): the same update of the same critics."""

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from pail_jax import losses
from pail_jax.algorithms.updates import Networks, SACParams, adam, sac_update
from pail_jax.buffers.replay import Transition
from pail_jax.networks import make_actor, make_critic, sample_tanh_gaussian, twin_params

O, A, B = 5, 2, 64


def _setup(obs_norm: bool = False):
    nets = Networks(
        make_actor(O, A, (32, 32), obs_norm), make_critic(O, A, (32, 32), obs_norm), None, None
    )
    ka, kc, kb = jax.random.split(jax.random.PRNGKey(3), 3)
    actor, critic = nets.actor.init(ka), nets.critic.init(kc)
    # a target critic unlike the critic, so a mix-up of the two shows
    target = jax.tree_util.tree_map(lambda x: x * 0.9 + 0.01, critic)
    log_alpha = jnp.log(jnp.float32(0.2))
    sac = SACParams(
        actor,
        adam(jnp.float32(1e-3)).init(actor),
        critic,
        adam(jnp.float32(1e-3)).init(critic),
        target,
        log_alpha,
        adam(jnp.float32(3e-4)).init(log_alpha),
    )
    k = jax.random.split(kb, 5)
    batch = Transition(
        obs=jax.random.normal(k[0], (B, O)),
        action=jnp.tanh(jax.random.normal(k[1], (B, A))),
        reward=jnp.zeros((B,)),
        next_obs=jax.random.normal(k[2], (B, O)),
        terminated=(jax.random.uniform(k[3], (B,)) < 0.1).astype(jnp.float32),
    )
    reward = jax.random.normal(k[4], (B,))
    return nets, sac, batch, reward


def _update(nets, sac, batch, reward, fused):
    kw = dict(discount=jnp.float32(0.99), tau=jnp.float32(0.005), target_entropy=-float(A))
    return sac_update(
        nets, sac, batch, reward, jax.random.PRNGKey(7), auto_alpha=True, fused=fused, **kw
    )


def _close(a, b):
    jax.tree_util.tree_map(
        lambda x, y: np.testing.assert_allclose(x, y, rtol=2e-5, atol=1e-6), a, b
    )


def test_fused_step_is_brax_order_from_one_backward_pass():
    nets, sac, batch, reward = _setup()
    fused, fm = _update(nets, sac, batch, reward, fused=True)
    seq, sm = _update(nets, sac, batch, reward, fused=False)

    # the reference: each loss differentiated apart, the actor's on the critic before the step
    k_next, k_pi = jax.random.split(jax.random.PRNGKey(7))
    alpha = jnp.exp(sac.log_alpha)
    na, nlogp = sample_tanh_gaussian(k_next, *nets.actor.apply(sac.actor, batch.next_obs))
    nq1, nq2 = nets.critic.apply(sac.target_critic, batch.next_obs, na)
    y = losses.sac_target(reward, batch.terminated, nq1, nq2, nlogp, alpha=alpha, discount=0.99)

    def critic_loss(p):
        return jnp.mean(losses.sac_critic_loss(*nets.critic.apply(p, batch.obs, batch.action), y))

    def actor_loss(p):
        a, logp = sample_tanh_gaussian(k_pi, *nets.actor.apply(p, batch.obs))
        q1, q2 = nets.critic.apply(sac.critic, batch.obs, a)
        return jnp.mean(losses.sac_actor_loss(logp, q1, q2, alpha=alpha))

    def step(params, opt_state, grads):
        updates, _ = optax.adam(1e-3).update(grads, opt_state, params)
        return optax.apply_updates(params, updates)

    ref_critic = step(
        sac.critic, optax.adam(1e-3).init(sac.critic), jax.grad(critic_loss)(sac.critic)
    )
    ref_actor = step(sac.actor, optax.adam(1e-3).init(sac.actor), jax.grad(actor_loss)(sac.actor))
    _close(fused.critic, ref_critic)
    _close(fused.actor, ref_actor)
    np.testing.assert_allclose(fm["train/actor_loss"], actor_loss(sac.actor), rtol=1e-5)
    np.testing.assert_allclose(fm["train/critic_loss"], critic_loss(sac.critic), rtol=1e-5)

    # the critic's half (and so the target critic) is the default update's; the actor's is not,
    # as the default's actor sees the critic just updated
    _close(fused.critic, seq.critic)
    _close(fused.target_critic, seq.target_critic)
    np.testing.assert_allclose(fm["train/critic_loss"], sm["train/critic_loss"], rtol=1e-6)
    np.testing.assert_allclose(fm["train/entropy"], sm["train/entropy"], rtol=1e-6)
    gap = jax.tree_util.tree_map(
        lambda x, y: float(jnp.max(jnp.abs(x - y))), fused.actor, seq.actor
    )
    assert max(jax.tree_util.tree_leaves(gap)) > 1e-7
    assert not np.isclose(float(fm["train/actor_loss"]), float(sm["train/actor_loss"]), rtol=1e-6)


def test_fused_step_keeps_the_observation_statistics_out_of_the_gradients():
    """With ``obs_norm`` the params hold statistics under ``stop_gradient``: the fused step's
    one backward pass moves neither the actor's nor the critic's."""
    nets, sac, batch, reward = _setup(obs_norm=True)
    shift = lambda p: {**p, "obs_stats": {**p["obs_stats"], "mean": p["obs_stats"]["mean"] + 0.5}}
    sac = sac._replace(actor=shift(sac.actor), critic=shift(sac.critic))
    new, m = _update(nets, sac, batch, reward, fused=True)
    jax.tree_util.tree_map(
        np.testing.assert_array_equal, new.actor["obs_stats"], sac.actor["obs_stats"]
    )
    jax.tree_util.tree_map(
        np.testing.assert_array_equal, new.critic["obs_stats"], sac.critic["obs_stats"]
    )
    assert all(np.isfinite(float(v)) for v in m.values())


@pytest.mark.parametrize("obs_norm", [False, True])
def test_the_vmapped_twin_critic_takes_the_same_update(obs_norm):
    """``make_critic(vmapped=True)`` with the two MLPs' params stacked (``twin_params``): the
    same Q-values, and one SAC update gives the same actor, critics (stacked) and metrics."""
    nets, sac, batch, reward = _setup(obs_norm)
    pair = nets._replace(critic=make_critic(O, A, (32, 32), obs_norm, vmapped=True))
    critic, target = twin_params(sac.critic), twin_params(sac.target_critic)
    for a, b in zip(nets.critic.apply(sac.critic, batch.obs, batch.action),
                    pair.critic.apply(critic, batch.obs, batch.action), strict=True):  # fmt: skip
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)
    stacked = sac._replace(
        critic=critic, critic_opt=adam(jnp.float32(1e-3)).init(critic), target_critic=target
    )
    two, m2 = _update(nets, sac, batch, reward, fused=False)
    one, m1 = _update(pair, stacked, batch, reward, fused=False)
    _close(one.actor, two.actor)
    _close(one.critic, twin_params(two.critic))
    _close(one.target_critic, twin_params(two.target_critic))
    for k in m2:
        np.testing.assert_allclose(m1[k], m2[k], rtol=1e-5, atol=1e-6, err_msg=k)
