"""A short PAIL run on GridWorld learns: 1e4 env steps of the preset (one augmentation round,
at 5 000), one seed."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

import envs
from experiments.demos import dataset_path, load_demos
from pail_jax.presets import gridworld_preset
from pail_jax.rollout import rollout
from pail_jax.runner import run_seeds
from pail_jax.train import make_train


def test_short_pail_run_beats_random_policy():
    env = envs.make("gridworld")
    cfg, hp = gridworld_preset("pail")
    # the preset's 2 + 5 updates per iteration under ``lax.scan`` rather than unrolled (the same
    # updates, test_phases.py; one traced update of each compiles in about half the time)
    cfg = dataclasses.replace(
        cfg, total_env_steps=10_000, aug_every_env_steps=5_000, scan_updates=True
    )
    demos = load_demos(dataset_path("gridworld", "M"), obs_size=4, action_size=2, max_len=100)
    trainer = make_train(cfg, env, demos, hp)
    _, history, _ = run_seeds(trainer, [0, 1, 2], progress=False)  # vmapped: one program
    final = history[-1]

    random_policy = lambda obs, k: jax.random.uniform(k, (obs.shape[0], 2), minval=-1, maxval=1)
    trajs, metrics = rollout(env, random_policy, jax.random.PRNGKey(0), 200)
    rnd = env.episode_metrics(metrics, trajs.oracle_reward, trajs.step_mask())

    # Seen on the 2-core CPU: random 20.5 % / return 219.5; PAIL seed 0 alone 54.6 % / 262.4
    # (2026-12-17, one machine) and 31.9 % / 258 (2026-12-24, an AMD EPYC one: XLA's CPU code
    # follows the host, and the arrival rate after 1e4 steps swings with it). Seeds 0-2 vmapped
    # on the latter: 36.2, 53.8, 42.9 % arrival, returns 260-264. So the arrival rate is taken
    # over the three seeds, and the return, which every seed lifts, seed by seed.
    assert np.mean(final["eval/arrival_rate"]) >= float(rnd["arrival_rate"]) + 0.15
    assert np.all(final["eval/return"] > float(rnd["return"]) + 20.0)
    assert final["pref/queries"][0] == cfg.queries_initial + cfg.queries_per_round
    assert np.isfinite(final["train/critic_loss"][0])
    assert float(jnp.asarray(final["pref/bt_accuracy"][0])) > 0.6
