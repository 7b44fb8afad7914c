"""The combined train step on a tiny GridWorld: phases, determinism, vmap, tracing, the seed
axis sharded over devices, and the query rounds answered on the host (``host_queries``)."""

import json
import os
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pail_jax.config import Hyperparams
from pail_jax.runner import commit, run_seeds, take_seed
from pail_jax.train import make_train
from tests.conftest import tensorboard_scalars, tiny_config


def _leaves_equal(a, b) -> bool:
    return all(
        np.array_equal(np.asarray(x), np.asarray(y))
        for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b), strict=True)
    )


def test_every_phase_runs(tiny_trainer, tiny_two_seed_run):
    state, metrics = tiny_two_seed_run
    cfg = tiny_trainer.config
    assert cfg.n_aug_rounds == 2 and cfg.total_queries == 6 + 2 * 4
    np.testing.assert_array_equal(state.pref.buffer.ptr, cfg.total_queries)  # all queries asked
    np.testing.assert_array_equal(state.demos.store.count, cfg.n_demos + 2 * cfg.aug_m)  # augmented
    np.testing.assert_allclose(np.asarray(state.demos.weights).sum(-1), 1.0, rtol=1e-5)
    assert np.all(np.asarray(metrics["pref/bt_epochs"]) >= 1)
    assert np.all(np.asarray(metrics["pref/augmented_weight"][-1]) > 0)
    np.testing.assert_array_equal(state.collect.env_steps, cfg.total_env_steps)
    for k, v in metrics.items():
        assert np.all(np.isfinite(np.asarray(v))), k
    assert np.all(np.asarray(metrics["train/critic_loss"][-1]) > 0)


def test_oracle_reward_never_reaches_the_learner(tiny_trainer, tiny_two_seed_run):
    """Replay rewards are the env's oracle rewards (kept for analysis); PAIL's SAC reward is the
    discriminator's, so its mean matches the discriminator's agent reward scale, bounded by 1."""
    _, metrics = tiny_two_seed_run
    assert np.all(np.abs(np.asarray(metrics["train/reward_mean"])) <= 1.0)


def test_same_seed_same_metrics_different_seeds_differ(
    tiny_trainer, tiny_vmapped, tiny_two_seed_run
):
    init, chunk = tiny_vmapped
    state, metrics = tiny_two_seed_run
    again = init(
        jnp.stack([jax.random.PRNGKey(0), jax.random.PRNGKey(1)]), tiny_trainer.default_hparams
    )
    again = commit(again)  # as the fixture's: one program
    for c in range(tiny_trainer.config.n_chunks):
        again, m = chunk(again, jnp.int32(c))
    assert _leaves_equal(m, jax.tree_util.tree_map(lambda x: x[-1], metrics))
    assert _leaves_equal(again.sac.actor, state.sac.actor)
    a0, a1 = take_seed(state.sac.actor, 0), take_seed(state.sac.actor, 1)
    assert not _leaves_equal(a0, a1)
    assert not np.allclose(metrics["train/critic_loss"][-1][0], metrics["train/critic_loss"][-1][1])


def test_vmapped_seeds_equal_sequential_train(tiny_trainer, tiny_two_seed_run):
    """``jax.jit(train)`` per seed (the pure, whole-run function) equals the vmapped host loop."""
    state, metrics = tiny_two_seed_run
    train = jax.jit(tiny_trainer.train)
    for i in range(2):
        s_i, m_i = train(jax.random.PRNGKey(i), tiny_trainer.default_hparams)
        for k in ("eval/return", "train/critic_loss", "train/disc_loss", "pref/bt_loss"):
            np.testing.assert_allclose(m_i[k], metrics[k][:, i], rtol=2e-3, atol=1e-4, err_msg=k)
        np.testing.assert_array_equal(s_i.pref.buffer.ptr, state.pref.buffer.ptr[i])
        np.testing.assert_allclose(s_i.demos.weights, state.demos.weights[i], rtol=5e-3, atol=1e-5)


def test_step_is_traced_once(tiny_trainer, tiny_vmapped, tiny_two_seed_run):
    """The host loop ran every chunk of the shared run through one compiled function."""
    _, chunk = tiny_vmapped
    assert chunk._cache_size() == 1
    before = dict(tiny_trainer.trace_counts)
    init, chunk = tiny_vmapped
    s = init(
        jnp.stack([jax.random.PRNGKey(5), jax.random.PRNGKey(6)]), tiny_trainer.default_hparams
    )
    s, _ = chunk(commit(s), jnp.int32(0))  # committed as the fixture's
    s, _ = chunk(s, jnp.int32(1))
    assert tiny_trainer.trace_counts == before
    assert chunk._cache_size() == 1


def test_hyperparameters_vmap_like_seeds(tiny_trainer):
    """A sweep over beta is one vmap: the traced leaf changes rho, not the program."""
    hp = tiny_trainer.default_hparams
    sweep = jax.jit(jax.vmap(tiny_trainer.init))(
        jnp.stack([jax.random.PRNGKey(0)] * 2),
        jax.tree_util.tree_map(lambda x: jnp.stack([x, x]), hp).replace(
            beta=jnp.array([0.1, jnp.inf])
        ),
    )
    w_sharp, w_uniform = np.asarray(sweep.demos.weights)
    n = tiny_trainer.config.n_demos
    np.testing.assert_allclose(w_uniform[:n], 1.0 / n, rtol=1e-5)
    assert w_sharp.max() > 2.0 / n


def test_datasets_vmap_like_seeds(tiny_trainer, tiny_demos, tiny_two_seed_run):
    """Each lane its own D^d (``run_seeds(demos=...)``): lanes given make_train's
    demonstrations repeat the two-seed run; a lane given others holds them and learns another
    run from the same seed. Demonstrations of another shape are refused before anything
    compiles (the sweep's refusals: test_sweep.py)."""
    from pail_jax.rollout import rollout

    act = lambda obs, k: jax.random.uniform(k, (obs.shape[0], 2), minval=-1, maxval=1)
    other, _ = rollout(tiny_trainer.env, act, jax.random.PRNGKey(7), 8)
    stack = lambda *ds: jax.tree_util.tree_map(lambda *x: jnp.stack(x), *ds)
    _, plain = tiny_two_seed_run
    # two lanes, as the fixture's run, so that the chunk's program is that run's
    state, hist, _ = run_seeds(tiny_trainer, [0, 0], demos=stack(tiny_demos, other),
                               progress=False)  # fmt: skip
    for k, v in plain.items():  # demonstrations as inputs, not constants: float precision
        got = np.stack([h[k][0] for h in hist])
        np.testing.assert_allclose(got, np.asarray(v)[:, 0], rtol=2e-3, atol=1e-5, err_msg=k)
    n = tiny_trainer.config.n_demos
    np.testing.assert_array_equal(state.demos.store.trajs.obs[1, :n], np.asarray(other.obs))
    np.testing.assert_array_equal(state.demos.store.trajs.obs[0, :n], np.asarray(tiny_demos.obs))
    loss = hist[-1]["train/disc_loss"]  # seed 0 on the other demonstrations: another run
    assert not np.isclose(loss[0], loss[1], rtol=1e-3)
    short = jax.tree_util.tree_map(lambda x: x[:4], tiny_demos)
    with pytest.raises(ValueError, match="shaped as make_train's"):
        tiny_trainer.init(jax.random.PRNGKey(0), None, short)


def test_mce_irl_and_sac_methods_build(tiny_env, tiny_demos, tiny_hparams):
    from pail_jax.train import make_train

    mce = make_train(tiny_config(method="mce_irl"), tiny_env, tiny_demos, tiny_hparams)
    assert mce.config.total_queries == 0 and mce.config.n_aug_rounds == 0
    assert float(mce.default_hparams.beta) == np.inf
    s = jax.jit(mce.init)(jax.random.PRNGKey(0))
    np.testing.assert_allclose(s.demos.weights, 1.0 / 8, rtol=1e-6)


def test_mce_irl_is_a_lane_of_pails_program(
    tiny_env, tiny_demos, tiny_hparams, tiny_trainer, tiny_vmapped
):
    """``methods.AS_LANE_OF``: PAIL's compiled program at beta = inf and augment = 0 is MCE-IRL's
    run, bit for bit on the CPU (same seeds, as many lanes): every chunk's metrics that MCE-IRL
    reports and the final networks. D^d never grows and its weights stay uniform, though the
    lane asks and fits PAIL's queries."""
    from pail_jax.algorithms.methods import AS_LANE_OF
    from pail_jax.runner import compile_fns

    host, lane = AS_LANE_OF["mce_irl"]
    assert host == tiny_trainer.config.method == "pail"
    mce = make_train(tiny_config(method="mce_irl"), tiny_env, tiny_demos, tiny_hparams)
    keys = jnp.stack([jax.random.PRNGKey(0), jax.random.PRNGKey(1)])

    def run(fns, hp, n_chunks):
        init, chunk = fns
        state, hist = init(keys, hp), []
        for c in range(n_chunks):
            state, m = chunk(state, jnp.int32(c))
            hist.append(m)
        return state, jax.tree_util.tree_map(lambda *x: jnp.stack(x), *hist)

    n = tiny_trainer.config.n_chunks
    hp = tiny_trainer.default_hparams.replace(**{k: jnp.float32(v) for k, v in lane.items()})
    got, got_m = run(tiny_vmapped, hp, n)
    want, want_m = run(compile_fns(mce), mce.default_hparams, n)
    assert want_m.keys() < got_m.keys()  # the lane also reports PAIL's preference metrics
    for k in want_m:
        np.testing.assert_array_equal(got_m[k], want_m[k], err_msg=k)
    assert _leaves_equal(got.sac, want.sac) and _leaves_equal(got.disc, want.disc)
    np.testing.assert_array_equal(got.demos.store.count, tiny_trainer.config.n_demos)
    np.testing.assert_array_equal(got.pref.buffer.ptr, tiny_trainer.config.total_queries)
    np.testing.assert_allclose(got.demos.weights[:, : mce.config.n_demos], 1.0 / 8, rtol=1e-6)
    with pytest.raises(ValueError, match="augment must be 0 or 1"):
        tiny_hparams.replace(augment=0.5).validate()
    with pytest.raises(ValueError, match="method 'mce_irl' has no augmentation to switch off"):
        make_train(mce.config, tiny_env, tiny_demos, tiny_hparams.replace(augment=0.0))


@pytest.mark.parametrize(
    "overrides, match",
    [
        (
            dict(method="gail2"),
            "valid methods: pail, mce_irl, sail_sac, ailp, airl, ssrr, pebble, bc_pebble, sac",
        ),
        (dict(query_sampler="random"), "valid samplers"),
        (dict(n_envs=7), "n_envs=7 must be positive and divide"),
        (dict(total_env_steps=-5), "total_env_steps must be at least 1, got -5"),
        (dict(iterations_per_chunk=0), "iterations_per_chunk must be at least 1, got 0"),
        (dict(sac_batch=-3), "sac_batch must be at least 1, got -3"),
        (dict(n_disc_updates=-1), "n_disc_updates must be >= 0, got -1"),
        (dict(disc_hidden=(64, 0)), "disc_hidden: every layer needs a width >= 1"),
        (dict(disc_grad_penalty=-1.0), "disc_grad_penalty must be >= 0, got -1.0"),
        (dict(bt_target_accuracy=2.0), r"bt_target_accuracy must be in \(0, 1\]"),
        (dict(segment_length=50), "longer than the episode limit"),
        (dict(queries_initial=100), "exceeds the 64 trajectory pairs"),
    ],
)
def test_config_errors(tiny_env, tiny_demos, overrides, match):
    from pail_jax.train import make_train

    with pytest.raises(ValueError, match=match):
        make_train(tiny_config(**overrides), tiny_env, tiny_demos)


def test_a_penalty_scale_without_a_penalty_is_refused(tiny_env, tiny_demos):
    """``disc_grad_penalty_scale`` scales the static weight; where that is 0 the penalty is not
    computed, so any other scale is an error, and so is a negative one."""
    from pail_jax.train import make_train

    with pytest.raises(ValueError, match="set disc_grad_penalty to the weight it scales"):
        make_train(tiny_config(), tiny_env, tiny_demos, Hyperparams(disc_grad_penalty_scale=0.5))
    with pytest.raises(ValueError, match="disc_grad_penalty_scale must be >= 0"):
        make_train(tiny_config(disc_grad_penalty=10.0), tiny_env, tiny_demos,
                   Hyperparams(disc_grad_penalty_scale=-1.0))  # fmt: skip


def test_demo_shape_mismatch_is_reported(tiny_env, tiny_demos):
    from pail_jax.train import make_train

    bad = tiny_demos.replace(obs=tiny_demos.obs[..., :3])
    with pytest.raises(ValueError, match="demonstrations must be obs"):
        make_train(tiny_config(), tiny_env, bad)


def test_mean_action_envs_act_by_the_mean(tiny_env):
    """With ``mean_action_envs=2`` of 4, envs 0-1 act by tanh of the mean once warmup is over,
    envs 2-3 keep sampling. A learning rate of 1e-30 keeps the actor at its initial parameters,
    so the replay's actions can be recomputed from the final state."""
    from pail_jax.train import make_train

    cfg = tiny_config(method="sac", mean_action_envs=2, total_env_steps=80, aug_every_env_steps=80)
    trainer = make_train(cfg, tiny_env, None, Hyperparams(alpha=0.05, lr_actor=1e-30))
    state = jax.jit(trainer.init)(jax.random.PRNGKey(0), trainer.default_hparams)
    state, _ = jax.jit(trainer.chunk)(state, jnp.int32(0))
    obs = state.collect.replay.data.obs[:80].reshape(20, 4, -1)
    action = state.collect.replay.data.action[:80].reshape(20, 4, -1)
    mean, _ = trainer.networks.actor.apply(state.sac.actor, obs)
    gap = np.abs(action - np.tanh(mean)).max(axis=-1)  # [iteration, env]
    warm = cfg.warmup_env_steps // cfg.n_envs
    np.testing.assert_allclose(gap[warm:, :2], 0.0, atol=1e-6)
    assert (gap[warm:, 2:] > 1e-3).all() and (gap[:warm] > 1e-3).all()
    with pytest.raises(ValueError, match="mean_action_envs=5 must be in"):
        make_train(tiny_config(mean_action_envs=5), tiny_env, None)


def test_target_entropy_per_dim_reaches_the_temperature_update(
    tiny_env, tiny_demos, tiny_hparams, monkeypatch
):
    """``target_entropy_per_dim`` times the action size is what ``sac_update`` gets inside
    the policy phase (seen while tracing the chunk; nothing is compiled)."""
    import pail_jax.algorithms.phases as phases_module
    import pail_jax.train as train_module

    seen = []
    real = phases_module.sac_update

    def recording(*args, **kwargs):
        seen.append((kwargs["target_entropy"], kwargs["auto_alpha"]))
        return real(*args, **kwargs)

    monkeypatch.setattr(phases_module, "sac_update", recording)
    cfg = tiny_config(target_entropy_per_dim=-0.5, auto_alpha=True)
    trainer = train_module.make_train(cfg, tiny_env, tiny_demos, tiny_hparams)
    state = jax.eval_shape(trainer.init, jax.random.PRNGKey(0))
    jax.eval_shape(trainer.chunk, state, jnp.int32(0))
    assert seen and set(seen) == {(-0.5 * tiny_env.action_size, True)}


def test_host_rounds_with_the_scripted_teacher_equal_the_in_step_run(
    tiny_env, tiny_demos, tiny_hparams, tiny_two_seed_run, tmp_path
):
    """The chunk cut into its steps, the round and its end (``run_seeds`` of a ``host_queries``
    trainer, the scripted teacher answering on the host with the in-step teacher's keys) gives
    the in-step run of the same seeds: every chunk's metrics and the final state.

    The same program (one compile, CI time) also carries two options that must not change the
    run: ``presample_batches`` (the same minibatches drawn in one gather per buffer; bit for
    bit by ``tools/step_fingerprint.py``) and ``eval_points=2`` (the same iterations in two
    stretches, whose actors pass from the chunk's steps to its end through the host). The two
    points (the chunk's middle and end) are evaluated in one rollout: ``eval/*`` is the end's,
    ``evalpoints/*`` both with their env steps; chunk 0's middle is still the warm-up, so its
    point is the initial actor's evaluation. The JSONL and TensorBoard writers keep every
    point at its env step."""
    from pail_jax.metrics import JsonlWriter, TensorBoardWriter, read_jsonl

    state, in_step = tiny_two_seed_run
    cfg = tiny_config(host_queries=True, eval_points=2, presample_batches=True)
    host = make_train(cfg, tiny_env, tiny_demos, tiny_hparams)
    rounds = []
    on_labels = lambda proposal, _state, label, answered: rounds.append(answered.shape)
    hs, history, timing = run_seeds(host, [0, 1], progress=False, on_labels=on_labels)
    assert timing["devices"] == 1  # one local device: nothing to shard over
    cfg = host.config
    # the first round after init (none inside it), then one after each augmentation
    assert rounds == [(2, cfg.queries_initial)] + [(2, cfg.queries_per_round)] * cfg.n_aug_rounds
    assert len(history) == cfg.n_chunks
    half = cfg.n_envs * cfg.iterations_per_chunk // 2
    points = {"evalpoints/" + k.removeprefix("eval/") for k in in_step if k.startswith("eval/")}
    for c, m in enumerate(history):
        assert m.keys() - in_step.keys() == points | {"evalpoints/env_steps"}
        at = [(2 * c + 1) * half, (2 * c + 2) * half]
        np.testing.assert_array_equal(m["evalpoints/env_steps"][0], at)
        np.testing.assert_array_equal(m["evalpoints/return"][:, -1], m["eval/return"])
        for k, v in in_step.items():
            np.testing.assert_allclose(m[k], v[c], rtol=1e-5, atol=1e-6, err_msg=f"{c} {k}")
    for a, b in zip(jax.tree_util.tree_leaves(hs), jax.tree_util.tree_leaves(state), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(hs.pref.buffer.pairs.label, state.pref.buffer.pairs.label)
    assert cfg.warmup_env_steps >= half
    init = host.init(jax.random.PRNGKey(0))
    first = host.evaluate(init.sac.actor, init.eval_key)["eval/return"]
    np.testing.assert_allclose(history[0]["evalpoints/return"][0, 0], first, rtol=1e-5)

    JsonlWriter(tmp_path / "m.jsonl").write_chunk(0, history[0], [0, 1])
    row = read_jsonl(tmp_path / "m.jsonl")[1]
    assert row["evalpoints/env_steps"] == [half, 2 * half]
    assert row["evalpoints/return"] == pytest.approx(history[0]["evalpoints/return"][1].tolist())
    board = TensorBoardWriter([tmp_path / "tb0", tmp_path / "tb1"])
    board.write_chunk(history[0])
    board.close()
    got = tensorboard_scalars(tmp_path / "tb1")["evalpoints/return"]
    assert [s for s, _ in got] == [half, 2 * half]
    np.testing.assert_allclose([v for _, v in got], history[0]["evalpoints/return"][1], 1e-6)


def test_host_queries_refuse_the_in_step_paths(tiny_env, tiny_demos):
    host = make_train(tiny_config(host_queries=True), tiny_env, tiny_demos)
    with pytest.raises(ValueError, match="need the host loop"):
        jax.eval_shape(host.train, jax.random.PRNGKey(0))
    with pytest.raises(ValueError, match="PEBBLE's sessions"):
        tiny_config(method="pebble", host_queries=True, unsup_env_steps=40).validate()


SHARDED = textwrap.dedent(
    """
    import json, sys
    import jax, numpy as np
    sys.path.insert(0, "tests")
    from conftest import TINY_ENV, tiny_config
    from envs.gridworld import GridWorld
    from pail_jax.config import Hyperparams
    from pail_jax.rollout import rollout
    from pail_jax.runner import run_seeds
    from pail_jax.train import make_train

    assert jax.device_count() == 2, jax.devices()
    env = GridWorld(TINY_ENV)
    act = lambda obs, k: jax.random.uniform(k, (obs.shape[0], 2), minval=-1, maxval=1)
    demos, _ = rollout(env, act, jax.random.PRNGKey(123), 8)
    hp = Hyperparams(beta=1.0, alpha=0.05, lr_reward=1e-3)  # conftest's tiny_hparams
    trainer = make_train(tiny_config(), env, demos, hp)
    state, hist, timing = run_seeds(trainer, [0, 1], progress=False)
    print(json.dumps({
        "devices": timing["devices"],
        "placement": len(jax.tree_util.tree_leaves(state.sac.actor)[0].sharding.device_set),
        "metrics": {k: np.stack([h[k] for h in hist]).tolist() for k in hist[0]},
    }))
    """
)


def test_sharded_seeds_equal_the_unsharded_run(tiny_two_seed_run):
    """The seed axis sharded over 2 (forced host) devices, one seed each, gives the one-device
    run of the same seeds (``tiny_two_seed_run``)."""
    env = {
        **os.environ,
        "XLA_FLAGS": f"{os.environ['XLA_FLAGS']} --xla_force_host_platform_device_count=2",
        "JAX_PLATFORMS": "cpu",
    }
    proc = subprocess.run(
        [sys.executable, "-c", SHARDED], capture_output=True, text=True, env=env, timeout=900
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    sharded = json.loads(proc.stdout.strip().splitlines()[-1])
    assert sharded["devices"] == 2 and sharded["placement"] == 2
    _, plain = tiny_two_seed_run
    assert sharded["metrics"].keys() == plain.keys()
    # Same computation per seed; a device holding 1 seed instead of 2 may pick other CPU kernels
    # (float summation order), so values agree to float precision, as vmapped vs sequential
    # seeds do above.
    for k, v in plain.items():
        np.testing.assert_allclose(sharded["metrics"][k], v, rtol=2e-3, atol=1e-5, err_msg=k)
