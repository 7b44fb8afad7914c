"""``make_train(config, env, demos) -> Trainer``: the combined PAIL step in one ``lax.scan``.

Per iteration (Algorithm 1, DESIGN.md "The train step"):
  1. act with the policy on ``n_envs`` envs; store transitions; finished episodes -> recent ring;
  2. ``n_disc_updates`` discriminator steps (Eq. 7): agent batch from replay, demo batch by rho;
  3. ``n_policy_updates`` SAC steps on the discriminator reward, relabelled at sample time;
  4. every ``aug_every_iterations`` iterations (a multiple of the chunk, so at a chunk's end, under
     ``lax.cond`` on the unbatched chunk index): augment the demonstrations from the ring
     (Eq. 10), query K segment pairs by disagreement, label them with the scripted teacher, refit
     the Bradley-Terry ensemble (Eq. 3-4), recompute rho (Eq. 6).
The oracle reward reaches only the teacher, evaluation, and the ``sac`` method (expert training).

``Trainer.train(key, hparams)`` is pure end to end, so ``jax.jit(jax.vmap(train))(keys)`` trains
many seeds in one program. ``Trainer.init`` and ``Trainer.chunk`` are the same computation cut at
chunk boundaries for a host loop (eval output, logging, checkpoints).
"""

from collections.abc import Callable
from typing import Any, NamedTuple

import flax.struct
import jax
import jax.numpy as jnp

from envs.base import Env, VecEnv, VecEnvState
from pail_jax.algorithms.updates import (
    SACParams,
    adam,
    bt_fit,
    disc_update,
    make_networks,
    sac_update,
)
from pail_jax.buffers import (
    TrajectoryBatch,
    Transition,
    make_preference_buffer,
    make_replay_buffer,
    make_trajectory_store,
)
from pail_jax.buffers.preference import PreferenceState
from pail_jax.buffers.replay import ReplayState
from pail_jax.buffers.trajectory import TrajectoryStoreState
from pail_jax.config import Hyperparams, TrainConfig, method_hyperparams
from pail_jax.networks import policy_action
from pail_jax.queries import select_queries
from pail_jax.reweighting import augmentation_draw, discounted_return, softmax_weights
from pail_jax.rollout import rollout
from pail_jax.teacher import teacher_labels

Metrics = dict[str, jax.Array]


@flax.struct.dataclass
class TrainState:
    """Everything that changes during training (one seed; a leading axis when vmapped)."""

    sac: SACParams
    disc_params: Any
    disc_opt: Any
    reward_params: Any
    reward_opt: Any
    replay: ReplayState
    demos: TrajectoryStoreState  # D^d: initial + augmented demonstrations
    demo_weights: jax.Array  # [C] rho of Eq. 6
    demo_pref_return: jax.Array  # [C] r^p(tau)
    prefs: PreferenceState
    ring: TrajectoryStoreState  # the latest M finished trajectories
    current: TrajectoryBatch  # [n_envs, L] episodes in progress
    env: VecEnvState
    episode_return: jax.Array  # [n_envs] oracle return of the training episodes in progress
    hparams: Hyperparams
    env_steps: jax.Array
    pref_stats: Metrics  # last Bradley-Terry fit
    key: jax.Array
    eval_key: jax.Array  # fixed per run: every eval sees the same episodes


class Trainer(NamedTuple):
    config: TrainConfig
    env: Env
    default_hparams: Hyperparams
    init: Callable[[jax.Array, Hyperparams], TrainState]
    chunk: Callable[[TrainState, jax.Array], tuple[TrainState, Metrics]]
    train: Callable[..., tuple[TrainState, Metrics]]
    evaluate: Callable[[Any, jax.Array], Metrics]
    demo_weights: Callable[[Any, TrajectoryStoreState, Hyperparams], tuple[jax.Array, jax.Array]]
    networks: Any
    trace_counts: dict[str, int]


def _as_batch(demos: TrajectoryBatch) -> TrajectoryBatch:
    return TrajectoryBatch(
        obs=jnp.asarray(demos.obs, jnp.float32),
        action=jnp.asarray(demos.action, jnp.float32),
        oracle_reward=jnp.asarray(demos.oracle_reward, jnp.float32),
        length=jnp.asarray(demos.length, jnp.int32),
    )


def eval_key_for(key: jax.Array) -> jax.Array:
    """The fixed evaluation key that ``init`` derives from a seed's key (``[2]``): every
    evaluation of that run sees the episodes it starts (``experiments.eval_actor`` reuses it)."""
    return jax.random.split(key, 9)[6]


def make_train(
    config: TrainConfig,
    env: Env,
    demos: TrajectoryBatch | None,
    hparams: Hyperparams | None = None,
) -> Trainer:
    """Decide everything static, check it, and return the pure functions of a run.

    Args:
      config: static configuration (validated here, before anything compiles).
      env: a task following ``envs.base.Env``.
      demos: ``[n_demos, episode_length, ...]`` padded demonstrations (``None`` for ``sac``).
      hparams: traced hyperparameter defaults (``method_hyperparams`` is applied to them).
    """
    cfg = config
    cfg.validate()
    use_disc = cfg.method in ("pail", "mce_irl")
    use_prefs = cfg.method == "pail"
    L, O, A, n = env.episode_length, env.obs_size, env.action_size, cfg.n_envs
    if use_prefs and cfg.segment_length > L:
        raise ValueError(
            f"segment_length={cfg.segment_length} is longer than the episode limit {L} of "
            f"{env.name}"
        )
    if use_disc:
        if demos is None:
            raise ValueError(f"method {cfg.method!r} needs demonstrations")
        shape = tuple(demos.obs.shape)
        if shape != (cfg.n_demos, L, O) or tuple(demos.action.shape) != (cfg.n_demos, L, A):
            raise ValueError(
                f"demonstrations must be obs [{cfg.n_demos}, {L}, {O}] and action "
                f"[{cfg.n_demos}, {L}, {A}]; got {shape} and {tuple(demos.action.shape)}"
            )
    if use_prefs and cfg.queries_initial > cfg.n_demos * cfg.n_demos:
        raise ValueError(
            f"queries_initial={cfg.queries_initial} exceeds the {cfg.n_demos**2} trajectory "
            f"pairs of {cfg.n_demos} demonstrations"
        )
    if use_prefs and cfg.queries_per_round > cfg.demo_capacity**2:
        raise ValueError(
            f"queries_per_round={cfg.queries_per_round} exceeds the {cfg.demo_capacity**2} "
            f"trajectory pairs of the demonstration store"
        )
    hp_default = method_hyperparams(cfg.method, hparams or Hyperparams())
    hp_default.validate()
    hp_default = hp_default.as_arrays()
    demo_batch = _as_batch(demos) if use_disc else None

    nets = make_networks(cfg, O, A)
    vec = VecEnv(env, n)
    replay_buf = make_replay_buffer(cfg.replay_capacity, O, A)
    demo_store = make_trajectory_store(max(cfg.demo_capacity, 1), L, O, A)
    ring_store = make_trajectory_store(cfg.aug_recent, L, O, A)
    pref_buf = make_preference_buffer(max(cfg.total_queries, 1), cfg.segment_length, O, A)
    target_entropy = cfg.target_entropy_per_dim * float(A)
    traces = {"iteration": 0, "chunk": 0}

    def demo_weights(reward_params, demos_state: TrajectoryStoreState, hp: Hyperparams):
        """``(rho [C], r^p(tau) [C])`` of the demo store under the ensemble-mean reward."""
        t = demos_state.trajs
        r = jnp.mean(nets.reward.apply(reward_params, t.obs, t.action), axis=0)
        ret = discounted_return(r, t.step_mask(), discount=hp.pref_discount)
        return softmax_weights(ret, demos_state.valid, hp.beta), ret

    def refresh_preferences(
        state: TrainState, key, n_queries: int, sampler: str, first_pool=None
    ) -> TrainState:
        """Query, label with the teacher, refit the ensemble, reweight (Algorithm 1).
        ``first_pool [C]`` (optional): the demo slots each pair's first segment comes from."""
        k_sel, k_teach, k_fit = jax.random.split(key, 3)
        pairs, r0, r1 = select_queries(
            state.demos,
            k_sel,
            n=n_queries,
            segment_length=cfg.segment_length,
            sampler=sampler,
            ensemble_fn=nets.reward.apply,
            params=state.reward_params,
            n_candidates=n_queries * cfg.query_candidates,
            first_pool=first_pool,
        )
        hp = state.hparams
        label, answered = teacher_labels(k_teach, r0, r1, pairs.mask0, pairs.mask1, hp.teacher)
        prefs = pref_buf.add(state.prefs, pairs.replace(label=label), answered)
        params, opt, stats = bt_fit(
            nets.reward,
            state.reward_params,
            state.reward_opt,
            prefs,
            k_fit,
            n_members=cfg.n_reward_members,
            batch_size=cfg.bt_batch,
            capacity=pref_buf.capacity,
            max_epochs=cfg.bt_max_epochs,
            target_accuracy=cfg.bt_target_accuracy,
        )
        weights, ret = demo_weights(params, state.demos, hp)
        stats = {**stats, "pref/queries": prefs.ptr.astype(jnp.float32)}
        return state.replace(
            prefs=prefs,
            reward_params=params,
            reward_opt=opt,
            demo_weights=weights,
            demo_pref_return=ret,
            pref_stats=stats,
        )

    def init(key: jax.Array, hp: Hyperparams | None = None) -> TrainState:
        hp = hp_default if hp is None else hp
        ks = jax.random.split(key, 9)
        actor = nets.actor.init(ks[0])
        critic = nets.critic.init(ks[1])
        log_alpha = jnp.log(jnp.asarray(hp.alpha, jnp.float32))
        sac = SACParams(
            actor=actor,
            actor_opt=adam(hp.lr_actor).init(actor),
            critic=critic,
            critic_opt=adam(hp.lr_critic).init(critic),
            target_critic=critic,
            log_alpha=log_alpha,
            alpha_opt=adam(hp.lr_alpha).init(log_alpha),
        )
        disc = nets.disc.init(ks[2])
        reward = nets.reward.init(ks[3])
        demos_state = demo_store.init()
        if use_disc:
            demos_state = demo_store.add(demos_state, demo_batch, jnp.ones((cfg.n_demos,), bool))
        zeros = lambda *s: jnp.zeros((n, L, *s), jnp.float32)
        state = TrainState(
            sac=sac,
            disc_params=disc,
            disc_opt=adam(hp.lr_disc).init(disc),
            reward_params=reward,
            reward_opt=adam(hp.lr_reward).init(reward),
            replay=replay_buf.init(),
            demos=demos_state,
            demo_weights=softmax_weights(
                jnp.zeros(demo_store.capacity), demos_state.valid, jnp.inf
            ),
            demo_pref_return=jnp.zeros(demo_store.capacity),
            prefs=pref_buf.init(),
            ring=ring_store.init(),
            current=TrajectoryBatch(zeros(O), zeros(A), zeros(), jnp.zeros((n,), jnp.int32)),
            env=vec.reset(ks[4]),
            episode_return=jnp.zeros((n,), jnp.float32),
            hparams=hp,
            env_steps=jnp.zeros((), jnp.int32),
            pref_stats={
                "pref/bt_loss": jnp.zeros(()),
                "pref/bt_accuracy": jnp.zeros(()),
                "pref/bt_epochs": jnp.zeros((), jnp.int32),
                "pref/queries": jnp.zeros(()),
            },
            key=ks[5],
            eval_key=eval_key_for(key),
        )
        if use_prefs:
            state = refresh_preferences(state, ks[7], cfg.queries_initial, "uniform")
        return state

    def act(state: TrainState, key, random_phase) -> tuple[TrainState, tuple[jax.Array, ...]]:
        """One vectorised env step. Also returns ``(return [n], finished [n])`` of the training
        episodes that ended on this step (oracle reward: logging and expert normalisation)."""
        k_pi, k_rand = jax.random.split(key)
        obs = state.env.env.obs
        sampled = jnp.arange(n) >= cfg.mean_action_envs if cfg.mean_action_envs else True
        a_pi = policy_action(nets.actor, state.sac.actor, obs, k_pi, stochastic=sampled)
        a_rand = jax.random.uniform(k_rand, a_pi.shape, minval=-1.0, maxval=1.0)
        action = jnp.where(random_phase, a_rand, a_pi)
        t = state.env.env.t
        env_state, out = vec.step(state.env, action)
        replay = replay_buf.add(
            state.replay, Transition(obs, action, out.reward, out.next_obs, out.terminated)
        )
        rows = jnp.arange(n)
        cur = state.current
        cur = TrajectoryBatch(
            obs=cur.obs.at[rows, t].set(obs),
            action=cur.action.at[rows, t].set(action),
            oracle_reward=cur.oracle_reward.at[rows, t].set(out.reward),
            length=t + 1,
        )
        done = (out.terminated + out.truncated) > 0
        ring = ring_store.add(state.ring, cur, done) if use_prefs else state.ring
        ep_return = state.episode_return + out.reward
        state = state.replace(
            env=env_state,
            replay=replay,
            current=cur,
            ring=ring,
            env_steps=state.env_steps + n,
            episode_return=jnp.where(done, 0.0, ep_return),
        )
        return state, (ep_return, done)

    def augment(state: TrainState, key) -> TrainState:
        """Eq. 10 from the ring into D^d, then a disagreement query round and a refit."""
        k_draw, k_pref = jax.random.split(key)
        t = state.ring.trajs
        r = jnp.mean(nets.reward.apply(state.reward_params, t.obs, t.action), axis=0)
        ret = discounted_return(r, t.step_mask(), discount=state.hparams.pref_discount)
        idx = augmentation_draw(k_draw, ret, state.ring.valid, state.hparams.beta_aug, m=cfg.aug_m)
        picked = jax.tree_util.tree_map(lambda x: x[idx], t)
        demos_state = demo_store.add(state.demos, picked, state.ring.valid[idx])
        ring = state.ring.replace(valid=state.ring.valid.at[idx].set(False))
        state = state.replace(demos=demos_state, ring=ring)
        # Slots from n_demos on hold augmented trajectories (the store never wraps:
        # demo_capacity = n_demos + rounds x m).
        augmented = jnp.arange(cfg.demo_capacity) >= cfg.n_demos
        pool = augmented if cfg.query_pool == "augmented" else None
        return refresh_preferences(state, k_pref, cfg.queries_per_round, cfg.query_sampler, pool)

    def learn(state: TrainState, key) -> tuple[tuple[SACParams, Any, Any], Metrics]:
        """Discriminator then SAC updates. Returns only what they change: inside ``lax.cond``
        an output that carried the replay buffer would be copied on every iteration."""
        metrics: Metrics = {}
        hp = state.hparams

        def disc_step(carry, _):
            disc_params, disc_opt, key = carry
            key, k_agent, k_demo, k_gp = jax.random.split(key, 4)
            agent = replay_buf.sample(state.replay, k_agent, cfg.disc_batch)
            d_obs, d_act = demo_store.sample_steps(
                state.demos, k_demo, state.demo_weights, cfg.disc_batch
            )
            disc_params, disc_opt, m = disc_update(
                nets.disc.apply,
                disc_params,
                disc_opt,
                agent.obs,
                agent.action,
                d_obs,
                d_act,
                k_gp,
                weight_decay=hp.disc_weight_decay,
                grad_penalty=cfg.disc_grad_penalty,
            )
            return (disc_params, disc_opt, key), m

        def repeat(step, carry, n):
            """``n`` updates: scanned (one traced update) or unrolled; metrics of the last."""
            if n == 0:
                return carry
            if cfg.scan_updates:
                carry, m = jax.lax.scan(step, carry, None, length=n)
                metrics.update(jax.tree_util.tree_map(lambda x: x[-1], m))
                return carry
            for _ in range(n):
                carry, m = step(carry, None)
                metrics.update(m)
            return carry

        disc_params, disc_opt, key = repeat(
            disc_step,
            (state.disc_params, state.disc_opt, key),
            cfg.n_disc_updates if use_disc else 0,
        )

        def policy_update(carry, _):
            sac, key = carry
            key, k_batch, k_upd = jax.random.split(key, 3)
            batch = replay_buf.sample(state.replay, k_batch, cfg.sac_batch)
            if use_disc:
                # Eq. 7 is unchanged by a constant shift of r_d; the offset only sets the sign
                # of the per-step reward the policy sees (a survival bonus where tasks end).
                reward = nets.disc.apply(disc_params, batch.obs, batch.action) + cfg.reward_offset
            else:
                reward = batch.reward
            sac, m = sac_update(
                nets,
                sac,
                batch,
                reward,
                k_upd,
                discount=cfg.discount,
                tau=hp.tau,
                target_entropy=target_entropy,
                auto_alpha=cfg.auto_alpha,
            )
            return (sac, key), m

        carry = repeat(policy_update, (state.sac, key), cfg.n_policy_updates)
        return (carry[0], disc_params, disc_opt), metrics

    def iteration(state: TrainState, i: jax.Array) -> tuple[TrainState, tuple[Metrics, Any]]:
        """One iteration; ``i`` is the global iteration index, never batched over seeds."""
        traces["iteration"] += 1
        key, k_act, k_learn = jax.random.split(state.key, 3)
        state, episodes = act(state.replace(key=key), k_act, i * n < cfg.warmup_env_steps)
        learning = i * n >= cfg.warmup_env_steps
        shapes = jax.eval_shape(learn, state, k_learn)
        skip = lambda s, _: (
            (s.sac, s.disc_params, s.disc_opt),
            jax.tree_util.tree_map(lambda x: jnp.zeros(x.shape, x.dtype), shapes[1]),
        )
        (sac, disc, disc_opt), metrics = jax.lax.cond(learning, learn, skip, state, k_learn)
        state = state.replace(sac=sac, disc_params=disc, disc_opt=disc_opt)
        return state, (metrics, learning, episodes)

    def evaluate(actor_params, key: jax.Array) -> Metrics:
        """Deterministic policy (tanh of the mean) on ``n_eval_envs`` fresh episodes."""
        policy = lambda obs, k: policy_action(nets.actor, actor_params, obs, k, stochastic=False)
        trajs, metrics = rollout(env, policy, key, cfg.n_eval_envs)
        out = env.episode_metrics(metrics, trajs.oracle_reward, trajs.step_mask())
        return {f"eval/{k}": v for k, v in out.items()}

    def chunk(state: TrainState, chunk_idx: jax.Array) -> tuple[TrainState, Metrics]:
        """``iterations_per_chunk`` iterations, then an evaluation. ``chunk_idx`` is unbatched."""
        traces["chunk"] += 1
        ipc = cfg.iterations_per_chunk
        idx = chunk_idx * ipc + jnp.arange(ipc)
        state, (metrics, learning, (ep_ret, ep_done)) = jax.lax.scan(iteration, state, idx)
        if use_prefs:
            # Every aug_every_iterations iterations (a multiple of the chunk, checked by the
            # config); the predicate depends on the unbatched chunk index only.
            done = (chunk_idx + 1) * ipc
            is_aug = (done % cfg.aug_every_iterations == 0) & (done < cfg.n_iterations)
            key, k_aug = jax.random.split(state.key)
            state = jax.lax.cond(is_aug, augment, lambda s, _: s, state.replace(key=key), k_aug)
        w = learning.astype(jnp.float32)
        agg = {k: jnp.sum(v * w) / jnp.maximum(jnp.sum(w), 1.0) for k, v in metrics.items()}
        weights = state.demo_weights
        is_init = jnp.arange(weights.shape[0]) < cfg.n_demos
        finite = lambda tree: jnp.all(
            jnp.stack([jnp.all(jnp.isfinite(x)) for x in jax.tree_util.tree_leaves(tree)])
        )
        n_ep = jnp.sum(ep_done)
        extra = {
            "env_steps": state.env_steps,
            "train/episodes": n_ep,
            "train/episode_return": jnp.sum(jnp.where(ep_done, ep_ret, 0.0)) / jnp.maximum(n_ep, 1),
            # 0 when no episode ended in this chunk (``train/episodes`` says how many did)
            "train/episode_return_min": jnp.where(
                n_ep > 0, jnp.min(jnp.where(ep_done, ep_ret, jnp.inf)), 0.0
            ),
            "train/episode_return_max": jnp.where(
                n_ep > 0, jnp.max(jnp.where(ep_done, ep_ret, -jnp.inf)), 0.0
            ),
            "health/actor_finite": finite(state.sac.actor),
            "health/critic_finite": finite(state.sac.critic),
            "health/discriminator_finite": finite(state.disc_params),
            "health/reward_model_finite": finite(state.reward_params),
            "pref/weight_entropy": -jnp.sum(jnp.where(weights > 0, weights * jnp.log(weights), 0)),
            "pref/augmented_weight": jnp.sum(jnp.where(is_init, 0.0, weights)),
        }
        out = {**agg, **state.pref_stats, **extra, **evaluate(state.sac.actor, state.eval_key)}
        if cfg.log_episodes:  # every finished training episode: [ipc, n] returns and flags
            out["episodes/return"], out["episodes/done"] = ep_ret, ep_done
        return state, out

    def train(key: jax.Array, hp: Hyperparams | None = None) -> tuple[TrainState, Metrics]:
        """Pure: init, then every chunk in one ``lax.scan``. Metrics are ``[n_chunks]``."""
        state = init(key, hp)
        return jax.lax.scan(chunk, state, jnp.arange(cfg.n_chunks))

    return Trainer(
        config=cfg,
        env=env,
        default_hparams=hp_default,
        init=init,
        chunk=chunk,
        train=train,
        evaluate=evaluate,
        demo_weights=demo_weights,
        networks=nets,
        trace_counts=traces,
    )
