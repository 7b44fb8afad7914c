"""Observation normalisation (``TrainConfig.obs_norm``): the running statistics, the normalised
networks, and a tiny run whose statistics are exactly those of every observation it collected."""

import jax
import jax.numpy as jnp
import numpy as np

from pail_jax.algorithms import phases
from pail_jax.networks import (
    OBS_CLIP,
    init_obs_stats,
    make_actor,
    make_critic,
    normalise_obs,
    update_obs_stats,
)
from pail_jax.runner import compile_fns
from pail_jax.train import make_parts, make_train
from tests.conftest import tiny_config
from tests.test_pebble import pebble_config


def test_batched_updates_equal_the_statistics_of_all_rows():
    rng = np.random.default_rng(0)
    a, b = rng.normal(3.0, 2.0, (5, 4)), rng.normal(-1.0, 0.5, (2, 3, 4))
    stats = update_obs_stats(update_obs_stats(init_obs_stats(4), a), b)
    rows = np.concatenate([a, b.reshape(-1, 4)])
    assert float(stats["count"]) == 11
    np.testing.assert_allclose(stats["mean"], rows.mean(0), rtol=1e-5)
    np.testing.assert_allclose(stats["var"], rows.var(0), rtol=1e-5)
    # a mask leaves its rows out; an all-false mask changes nothing
    mask = np.array([[True, False, True], [False, False, True]])
    masked = update_obs_stats(init_obs_stats(4), b, jnp.asarray(mask))
    np.testing.assert_allclose(masked["mean"], b[mask].mean(0), rtol=1e-5)
    np.testing.assert_allclose(masked["var"], b[mask].var(0), rtol=1e-5)
    same = update_obs_stats(stats, b, jnp.zeros((2, 3), bool))
    jax.tree_util.tree_map(np.testing.assert_array_equal, same, stats)


def test_normalised_networks_clip_and_do_not_train_their_statistics():
    stats = {"mean": jnp.array([1.0, -2.0]), "var": jnp.array([4.0, 0.25]), "count": jnp.ones(())}
    z = normalise_obs(stats, jnp.array([[3.0, -2.0], [1.0, 100.0]]))
    np.testing.assert_allclose(z, [[1.0, 0.0], [0.0, OBS_CLIP]], rtol=1e-5)
    actor, critic = make_actor(2, 1, (8,), obs_norm=True), make_critic(2, 1, (8,), obs_norm=True)
    for net, extra in ((actor, ()), (critic, (jnp.zeros((3, 1)),))):
        params = net.init(jax.random.PRNGKey(0))
        assert set(params) == {"net", "obs_stats"}
        params = {**params, "obs_stats": stats}
        obs = jnp.ones((3, 2))
        grads = jax.grad(
            lambda p, net=net, obs=obs, extra=extra: jnp.sum(
                jax.tree_util.tree_leaves(net.apply(p, obs, *extra))[0]
            )
        )(params)
        assert all(
            float(jnp.abs(g).max()) == 0 for g in jax.tree_util.tree_leaves(grads["obs_stats"])
        )
        assert any(float(jnp.abs(g).max()) > 0 for g in jax.tree_util.tree_leaves(grads["net"]))
        # the same as the plain network on the normalised observation
        plain = make_actor(2, 1, (8,)) if net is actor else make_critic(2, 1, (8,))
        np.testing.assert_allclose(
            jax.tree_util.tree_leaves(net.apply(params, obs, *extra))[0],
            jax.tree_util.tree_leaves(
                plain.apply(params["net"], normalise_obs(stats, obs), *extra)
            )[0],
            rtol=1e-6,
        )


def test_a_run_normalises_by_every_observation_it_collected(tiny_env):
    """SAC on GridWorld, one chunk of 20 iterations x 4 envs (warm-up 40 steps, then updates):
    the actor's statistics are those of the 80 observations in the replay (so the optimisers
    never moved them), and the critic and target critic carry the same."""
    cfg = tiny_config(method="sac", obs_norm=True, total_env_steps=80)
    trainer = make_train(cfg, tiny_env, None)
    init, chunk = compile_fns(trainer)
    state = init(jax.random.PRNGKey(3)[None], trainer.default_hparams)
    state, _ = chunk(state, jnp.int32(0))
    stats = jax.tree_util.tree_map(lambda x: np.asarray(x[0]), state.sac.actor["obs_stats"])
    replay = jax.tree_util.tree_map(lambda x: np.asarray(x[0]), state.collect.replay)
    assert int(replay.size) == 80 and float(stats["count"]) == 80
    obs = replay.data.obs[:80]
    np.testing.assert_allclose(stats["mean"], obs.mean(0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(stats["var"], obs.var(0), rtol=1e-4, atol=1e-6)
    for other in (state.sac.critic, state.sac.target_critic):
        for k in stats:
            np.testing.assert_allclose(other["obs_stats"][k][0], stats[k], rtol=1e-6)
    # PEBBLE's critic reset keeps the statistics (they describe the replay, which stays)
    parts = make_parts(pebble_config(obs_norm=True), tiny_env)
    sac = jax.tree_util.tree_map(lambda x: x[0], state.sac)
    reset = phases.reset_critic(parts, sac, trainer.default_hparams, jax.random.PRNGKey(1))
    for k in stats:
        np.testing.assert_array_equal(reset.critic["obs_stats"][k], stats[k])
        np.testing.assert_array_equal(reset.target_critic["obs_stats"][k], stats[k])
    assert not np.allclose(
        jax.tree_util.tree_leaves(reset.critic["net"])[0],
        jax.tree_util.tree_leaves(sac.critic["net"])[0],
    )


def test_demonstrations_in_the_replay_start_the_statistics(tiny_env, tiny_demos):
    """BC-PEBBLE: the replay and behaviour cloning start with the demonstrations' steps."""
    cfg = pebble_config(method="bc_pebble", obs_norm=True, bc_steps=2, replay_capacity=400)
    trainer = make_train(cfg, tiny_env, tiny_demos)
    state = jax.jit(trainer.init)(jax.random.PRNGKey(0), trainer.default_hparams)
    lengths = np.asarray(tiny_demos.length)
    steps = np.arange(tiny_demos.obs.shape[1]) < lengths[:, None]
    stats = state.sac.actor["obs_stats"]
    assert float(stats["count"]) == lengths.sum()
    np.testing.assert_allclose(stats["mean"], np.asarray(tiny_demos.obs)[steps].mean(0), rtol=1e-5)
