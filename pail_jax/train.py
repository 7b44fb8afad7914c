"""``make_train(config, env, demos) -> Trainer``: the phases of the step wired into one scan.

Per iteration (Algorithm 1, DESIGN.md "The train step"), with the phases of
``pail_jax.algorithms.phases`` that the method (``pail_jax.algorithms.methods``) chooses:
  1. ``collect``: act with the policy on ``n_envs`` envs; store transitions; finished episodes
     -> recent ring;
  2. ``discriminator_updates``: ``n_disc_updates`` steps of Eq. 7;
  3. ``policy_updates``: ``n_policy_updates`` SAC steps on the method's reward;
  4. every ``aug_every_iterations`` iterations (a multiple of the chunk, so at a chunk's end, under
     ``lax.cond`` on the unbatched chunk index): ``augment`` the demonstrations from the ring
     (Eq. 10), then a ``preference_round`` (disagreement queries, teacher, BT refit, Eq. 6).
The oracle reward reaches only the teacher, evaluation, and the ``sac`` method (expert training).

``Trainer.train(key, hparams)`` is pure end to end, so ``jax.jit(jax.vmap(train))(keys)`` trains
many seeds in one program. ``Trainer.init`` and ``Trainer.chunk`` are the same computation cut at
chunk boundaries for a host loop (eval output, logging, checkpoints).
"""

import functools
from collections.abc import Callable
from typing import Any, NamedTuple

import flax.struct
import jax
import jax.numpy as jnp
import numpy as np

from envs.base import Env, EnvState, VecEnv, pose_size
from pail_jax.algorithms import phases
from pail_jax.algorithms.methods import MethodSpec, method_spec
from pail_jax.algorithms.phases import (
    CollectState,
    DemoState,
    DiscState,
    Metrics,
    Parts,
    PreferenceModel,
)
from pail_jax.algorithms.updates import SACParams, adam, init_sac, make_networks
from pail_jax.buffers import (
    TrajectoryBatch,
    TrajectoryStoreState,
    make_preference_buffer,
    make_replay_buffer,
    make_trajectory_store,
)
from pail_jax.config import Hyperparams, TrainConfig, check_grad_penalty_scale
from pail_jax.losses import RunningMoments
from pail_jax.reweighting import softmax_weights
from pail_jax.rollout import start_keys


@flax.struct.dataclass
class TrainState:
    """Everything that changes during training (one seed; a leading axis when vmapped)."""

    sac: SACParams
    disc: DiscState
    pref: PreferenceModel
    demos: DemoState
    collect: CollectState
    explore: RunningMoments  # PEBBLE's running std of the state-entropy reward
    hparams: Hyperparams
    key: jax.Array
    eval_key: jax.Array  # fixed per run: every eval sees the same episodes
    # ``[n_eval_envs]`` start states of those episodes (``rollout.start_keys(eval_key, n)``),
    # reset once at init beside the collecting envs; None without evaluations
    eval_start: EnvState | None = None


class Trainer(NamedTuple):
    config: TrainConfig
    env: Env
    default_hparams: Hyperparams
    init: Callable[[jax.Array, Hyperparams], TrainState]
    chunk: Callable[[TrainState, jax.Array], tuple[TrainState, Metrics]]
    train: Callable[..., tuple[TrainState, Metrics]]
    evaluate: Callable[[Any, jax.Array], Metrics]
    demo_weights: Callable[[Any, TrajectoryStoreState, Hyperparams], tuple[jax.Array, jax.Array]]
    # The chunk cut where a query round answered on the host goes (``host_queries``):
    # chunk_steps(state, idx) -> (state, steps); propose_initial(state, seed_key) -> proposal;
    # propose_augmentation(state, steps.round_key) -> (state, proposal); scripted_labels(
    # proposal, hp) -> (label, answered); incorporate(state, proposal, label, answered) ->
    # state; chunk_finish(state, steps) -> metrics. ``round_due(idx)`` says when (host ints).
    chunk_steps: Callable[[TrainState, jax.Array], tuple[TrainState, Any]]
    chunk_finish: Callable[[TrainState, Any], Metrics]
    propose_initial: Callable[[TrainState, jax.Array], Any]
    propose_augmentation: Callable[[TrainState, jax.Array], tuple[TrainState, Any]]
    scripted_labels: Callable[[Any, Hyperparams], tuple[jax.Array, jax.Array]]
    incorporate: Callable[[TrainState, Any, jax.Array, jax.Array], TrainState]
    round_due: Callable[[int], bool]
    networks: Any
    trace_counts: dict[str, int]


class InitKeys(NamedTuple):
    """The keys ``init`` derives from a seed's key, one per consumer."""

    actor: jax.Array
    critic: jax.Array
    disc: jax.Array
    reward: jax.Array
    env: jax.Array
    run: jax.Array  # the state's key, split on by every iteration
    eval: jax.Array
    queries: jax.Array  # the initial uniform query round
    bc: jax.Array  # BC-PEBBLE's behaviour cloning


def init_keys(key: jax.Array) -> InitKeys:
    return InitKeys(*jax.random.split(key, 9))


def eval_start_keys(cfg: TrainConfig, eval_key: jax.Array) -> jax.Array | None:
    """The reset keys of the run's evaluation episodes (``[n_eval_envs, 2]``), None without
    evaluations (``eval_points = 0``)."""
    return start_keys(eval_key, cfg.n_eval_envs) if cfg.eval_points else None


def eval_starts(trainer: "Trainer", eval_key: jax.Array) -> EnvState:
    """A seed's evaluation start states from its ``eval_key`` (one seed): what init keeps in
    ``TrainState.eval_start``, for a checkpoint that lacks them."""
    keys = eval_start_keys(trainer.config, eval_key)
    return jax.vmap(trainer.env.reset)(keys)


def eval_key_for(key: jax.Array) -> jax.Array:
    """The fixed evaluation key of a seed's key (``[2]``): every evaluation of that run sees the
    episodes it starts (``experiments.eval_actor`` reuses it)."""
    return init_keys(key).eval


def _as_batch(demos: TrajectoryBatch, pose: int = 0) -> TrajectoryBatch:
    """``demos`` as float32/int32 arrays, with a ``pose [N, L, pose]`` where the env has one
    (zeros where ``demos`` brings none: its clips cannot be drawn, training is the same)."""
    if pose and demos.pose is None:
        demos = demos.replace(pose=np.zeros((*np.shape(demos.obs)[:2], pose), np.float32))
    return TrajectoryBatch(
        obs=jnp.asarray(demos.obs, jnp.float32),
        action=jnp.asarray(demos.action, jnp.float32),
        oracle_reward=jnp.asarray(demos.oracle_reward, jnp.float32),
        length=jnp.asarray(demos.length, jnp.int32),
        pose=jnp.asarray(demos.pose, jnp.float32) if pose else None,
    )


def check_inputs(cfg: TrainConfig, env: Env, demos: TrajectoryBatch | None) -> None:
    """Raise ``ValueError`` (one sentence) for a config, env and demonstrations that cannot run
    together; called by ``make_train`` before anything compiles."""
    cfg.validate()
    method = method_spec(cfg.method)
    L, O, A = env.episode_length, env.obs_size, env.action_size
    if method.preferences and cfg.segment_length > L:
        raise ValueError(
            f"segment_length={cfg.segment_length} is longer than the episode limit {L} of "
            f"{env.name}"
        )
    if method.needs_demos:
        if demos is None:
            raise ValueError(f"method {cfg.method!r} needs demonstrations")
        shape = tuple(demos.obs.shape)
        if shape != (cfg.n_demos, L, O) or tuple(demos.action.shape) != (cfg.n_demos, L, A):
            raise ValueError(
                f"demonstrations must be obs [{cfg.n_demos}, {L}, {O}] and action "
                f"[{cfg.n_demos}, {L}, {A}]; got {shape} and {tuple(demos.action.shape)}"
            )
        P = pose_size(env)
        if P and demos.pose is not None and tuple(demos.pose.shape) != (cfg.n_demos, L, P):
            raise ValueError(
                f"demonstrations' pose must be [{cfg.n_demos}, {L}, {P}] for {env.name}; got "
                f"{tuple(demos.pose.shape)}"
            )
    if method.ring_sessions:
        if max(cfg.queries_initial, cfg.queries_per_round) > cfg.aug_recent**2:
            raise ValueError(
                f"a session's queries exceed the {cfg.aug_recent**2} trajectory pairs of the "
                f"ring of {cfg.aug_recent} recent episodes (aug_recent)"
            )
        return
    if method.preferences and cfg.queries_initial > cfg.n_demos * cfg.n_demos:
        raise ValueError(
            f"queries_initial={cfg.queries_initial} exceeds the {cfg.n_demos**2} trajectory "
            f"pairs of {cfg.n_demos} demonstrations"
        )
    if method.preferences and cfg.queries_per_round > cfg.demo_capacity**2:
        raise ValueError(
            f"queries_per_round={cfg.queries_per_round} exceeds the {cfg.demo_capacity**2} "
            f"trajectory pairs of the demonstration store"
        )


def make_parts(cfg: TrainConfig, env: Env) -> Parts:
    """The static pieces of a run: networks, buffers sized by ``cfg``, the vectorised env."""
    L, O, A, P = env.episode_length, env.obs_size, env.action_size, pose_size(env)
    return Parts(
        cfg=cfg,
        method=method_spec(cfg.method),
        env=env,
        vec=VecEnv(env, cfg.n_envs),
        nets=make_networks(cfg, O, A),
        replay=make_replay_buffer(cfg.replay_capacity, O, A),
        demo_store=make_trajectory_store(max(cfg.demo_capacity, 1), L, O, A, P),
        ring_store=make_trajectory_store(cfg.aug_recent, L, O, A, P),
        pref_buf=make_preference_buffer(max(cfg.total_queries, 1), cfg.segment_length, O, A),
        target_entropy=cfg.target_entropy_per_dim * float(A),
        traces={"iteration": 0, "chunk": 0},
    )


def initial_demo_weights(parts: Parts, store: TrajectoryStoreState) -> jax.Array:
    """rho before any query ``[C]``: uniform over the valid trajectories, or proportional to
    their length for methods that sample state-action pairs uniformly (``demo_weighting``)."""
    uniform = softmax_weights(jnp.zeros(parts.demo_store.capacity), store.valid, jnp.inf)
    if parts.method.demo_weighting != "length":
        return uniform
    steps = jnp.where(store.valid, store.trajs.length, 0).astype(jnp.float32)
    return steps / jnp.maximum(jnp.sum(steps), 1.0)


def initial_pref_stats(method: MethodSpec) -> dict[str, jax.Array]:
    """The preference metrics a fresh run reports: the ensemble's fit (``pref/bt_*``) where one
    is fitted, the number of answered queries where there are queries, nothing otherwise."""
    stats = {}
    if method.fits_ensemble:
        stats["pref/bt_loss"] = jnp.zeros(())
        stats["pref/bt_accuracy"] = jnp.zeros(())
        stats["pref/bt_epochs"] = jnp.zeros((), jnp.int32)
    if method.preferences:
        stats["pref/queries"] = jnp.zeros(())
    return stats


def init(
    parts: Parts, demos: TrajectoryBatch | None, key: jax.Array, hp: Hyperparams
) -> TrainState:
    """A fresh run: networks, optimisers, empty buffers, D^d holding ``demos``, reset envs, and
    (methods with preferences) the first uniform query round on D^d."""
    cfg, nets, n = parts.cfg, parts.nets, parts.cfg.n_envs
    L, O, A = parts.env.episode_length, parts.env.obs_size, parts.env.action_size
    P = pose_size(parts.env)
    ks = init_keys(key)
    sac = init_sac(nets, hp, ks.actor, ks.critic)
    disc = nets.disc.init(ks.disc)
    reward = nets.reward.init(ks.reward) if parts.method.uses_reward_nets else {}
    vec_env, eval_start = parts.vec.reset_with(ks.env, eval_start_keys(cfg, ks.eval))
    store = parts.demo_store.init()
    if demos is not None:
        store = parts.demo_store.add(store, demos, jnp.ones((cfg.n_demos,), bool))
    zeros = lambda *s: jnp.zeros((n, L, *s), jnp.float32)
    state = TrainState(
        sac=sac,
        disc=DiscState(disc, adam(hp.lr_disc).init(disc)),
        pref=PreferenceModel(
            params=reward,
            opt=adam(hp.lr_reward).init(reward),
            buffer=parts.pref_buf.init(),
            stats=initial_pref_stats(parts.method),
        ),
        demos=DemoState(
            store=store,
            weights=initial_demo_weights(parts, store),
            pref_return=jnp.zeros(parts.demo_store.capacity),
        ),
        collect=CollectState(
            env=vec_env,
            replay=parts.replay.init(),
            ring=parts.ring_store.init(),
            current=TrajectoryBatch(
                zeros(O), zeros(A), zeros(), jnp.zeros((n,), jnp.int32), zeros(P) if P else None
            ),
            episode_return=jnp.zeros((n,), jnp.float32),
            env_steps=jnp.zeros((), jnp.int32),
        ),
        explore=RunningMoments.init(),
        hparams=hp,
        key=ks.run,
        eval_key=ks.eval,
        eval_start=eval_start,
    )
    method = parts.method
    if method.demos_in_replay:
        rows, count = phases.demo_transitions(parts, demos)
        # rows past ``count`` are zeros and stay unfilled: the pointer goes on from ``count``
        replay = parts.replay.add(state.collect.replay, rows).replace(ptr=count, size=count)
        state = state.replace(collect=state.collect.replace(replay=replay))
        if cfg.obs_norm:  # the replay (and behaviour cloning) starts with the demonstrations
            steps = jnp.arange(demos.obs.shape[1]) < demos.length[:, None]
            state = state.replace(sac=phases.observe(state.sac, demos.obs, steps))
    if method.bc_pretrain:
        sac, _ = phases.behaviour_cloning(parts, state.sac, state.demos, ks.bc)
        state = state.replace(sac=sac)
    if method.preferences and method.query_source == "demos" and not cfg.host_queries:
        pref, demos_state = phases.preference_round(
            parts,
            state.pref,
            state.demos,
            hp,
            ks.queries,
            n_queries=cfg.queries_initial,
            sampler="uniform",
        )
        state = state.replace(pref=pref, demos=demos_state)
    return state


def learn(
    parts: Parts, state: TrainState, key: jax.Array, exploring: jax.Array
) -> tuple[tuple[Any, ...], Metrics]:
    """The discriminator phase, then the policy phase (PEBBLE's exploration phase instead while
    ``exploring``, an unbatched flag). Returns only what they change (``(sac, disc,
    explore)``): inside ``lax.cond`` an output that carried the replay buffer would be copied on
    every iteration."""
    hp, replay = state.hparams, state.collect.replay
    disc, metrics = state.disc, {}
    if parts.method.discriminator:
        disc, key, metrics = phases.discriminator_updates(
            parts,
            disc,
            replay,
            state.demos,
            hp,
            key,
            state.collect.env_steps,
            state.pref.buffer,
            state.sac.actor,
        )

    def policy(sac, explore):
        sac, m = phases.policy_updates(parts, sac, disc.params, state.pref.params, replay, hp, key)
        return (sac, explore), m

    if parts.method.unsupervised:
        explore_fn = lambda sac, ex: phases.exploration_updates(
            parts, sac, ex, replay, state.demos, hp, key
        )
        (sac, explore), m = jax.lax.cond(exploring, explore_fn, policy, state.sac, state.explore)
    else:
        (sac, explore), m = policy(state.sac, state.explore)
    return (sac, disc, explore), {**metrics, **m}


def iteration(
    parts: Parts, state: TrainState, i: jax.Array
) -> tuple[TrainState, tuple[Metrics, Any, Any]]:
    """One iteration; ``i`` is the global iteration index, never batched over seeds, so the
    warm-up ``lax.cond`` skips the updates for every seed at once."""
    parts.traces["iteration"] += 1
    cfg = parts.cfg
    key, k_act, k_learn = jax.random.split(state.key, 3)
    obs = state.collect.env.env.obs
    collect, episodes = phases.collect(
        parts, state.collect, state.sac.actor, k_act, i * cfg.n_envs < cfg.warmup_env_steps
    )
    state = state.replace(key=key, collect=collect)
    if cfg.obs_norm:  # the statistics take the step's observations, then the updates use them
        state = state.replace(sac=phases.observe(state.sac, obs))
    learning = i * cfg.n_envs >= cfg.warmup_env_steps
    exploring = i * cfg.n_envs < cfg.first_session_env_steps
    # jitted so that the shapes below and the ``lax.cond`` share one trace of the phases (tracing
    # ``learn`` twice had cost about half of the tiny GridWorld chunk's 9 s trace)
    step = jax.jit(functools.partial(learn, parts))
    shapes = jax.eval_shape(step, state, k_learn, exploring)
    skip = lambda s, _, __: (
        (s.sac, s.disc, s.explore),
        jax.tree_util.tree_map(lambda x: jnp.zeros(x.shape, x.dtype), shapes[1]),
    )
    (sac, disc, explore), metrics = jax.lax.cond(learning, step, skip, state, k_learn, exploring)
    return state.replace(sac=sac, disc=disc, explore=explore), (metrics, learning, episodes)


def propose_augmentation(
    parts: Parts, state: TrainState, key: jax.Array
) -> tuple[TrainState, phases.Proposal]:
    """Eq. 10 from the ring into D^d, then the pairs of the query round that follows (by
    ``query_sampler``), not yet labelled."""
    cfg = parts.cfg
    k_draw, k_pref = jax.random.split(key)
    demos, ring = phases.augment(
        parts, state.pref.params, state.demos, state.collect.ring, state.hparams, k_draw
    )
    on = state.hparams.augment > 0  # 0: D^d and the ring stay (an MCE-IRL lane)
    keep = lambda new, old: jax.tree_util.tree_map(lambda a, b: jnp.where(on, a, b), new, old)
    demos, ring = keep(demos, state.demos), keep(ring, state.collect.ring)
    # Slots from n_demos on hold augmented trajectories (the store never wraps:
    # demo_capacity = n_demos + rounds x m).
    augmented = jnp.arange(cfg.demo_capacity) >= cfg.n_demos
    proposal = phases.propose_queries(
        parts,
        state.pref,
        demos.store,
        k_pref,
        n_queries=cfg.queries_per_round,
        sampler=cfg.query_sampler,
        first_pool=augmented if cfg.query_pool == "augmented" else None,
    )
    return state.replace(demos=demos, collect=state.collect.replace(ring=ring)), proposal


def propose_initial(parts: Parts, state: TrainState, seed_key: jax.Array) -> phases.Proposal:
    """The first round's ``queries_initial`` uniform pairs of D^d: those ``init`` asks in the
    step, from the same key (``seed_key`` is the run's key, ``[2]``)."""
    return phases.propose_queries(
        parts,
        state.pref,
        state.demos.store,
        init_keys(seed_key).queries,
        n_queries=parts.cfg.queries_initial,
        sampler="uniform",
    )


def incorporate(
    parts: Parts,
    state: TrainState,
    proposal: phases.Proposal,
    label: jax.Array,
    answered: jax.Array,
) -> TrainState:
    """A proposal's answers (``label [n]``: P[segment 1 preferred], ``answered [n]``) into the
    preference buffer, the refit ensemble (Eq. 3-4) and D^d's new weights (Eq. 6)."""
    pref = phases.incorporate_labels(parts, state.pref, proposal, label, answered)
    weights, ret = phases.demo_weights(parts, pref.params, state.demos.store, state.hparams)
    return state.replace(pref=pref, demos=state.demos.replace(weights=weights, pref_return=ret))


def augmentation_round(parts: Parts, state: TrainState, key: jax.Array) -> TrainState:
    """Eq. 10 from the ring into D^d, then a query round answered by the scripted teacher."""
    state, proposal = propose_augmentation(parts, state, key)
    return incorporate(parts, state, proposal, *phases.scripted_labels(proposal, state.hparams))


def first_session(parts: Parts, state: TrainState, key: jax.Array) -> TrainState:
    """PEBBLE's first session at the end of the unsupervised phase: ``queries_initial`` uniform
    queries over the ring (and D^d for BC-PEBBLE, ``phases.query_pool``), the fit, then
    (``critic_reset``) a fresh critic and ``reset_updates`` SAC updates on the new reward
    (B-Pref ``update_after_reset``)."""
    cfg = parts.cfg
    k_q, k_reset, k_upd = jax.random.split(key, 3)
    pref = phases.query_round(
        parts,
        state.pref,
        phases.query_pool(parts, state.demos, state.collect.ring),
        state.hparams,
        k_q,
        n_queries=cfg.queries_initial,
        sampler="uniform",
    )
    sac = state.sac
    if parts.method.critic_reset:
        sac = phases.reset_critic(parts, sac, state.hparams, k_reset)
        sac, _ = phases.policy_updates(
            parts,
            sac,
            state.disc.params,
            pref.params,
            state.collect.replay,
            state.hparams,
            k_upd,
            n_updates=cfg.reset_updates,
        )
    return state.replace(pref=pref, sac=sac)


def later_session(parts: Parts, state: TrainState, key: jax.Array) -> TrainState:
    """One of PEBBLE's later sessions: ``queries_per_round`` queries over the ring by
    ``query_sampler`` (disagreement: the most disputed of 10x uniform candidates), the fit."""
    pref = phases.query_round(
        parts,
        state.pref,
        phases.query_pool(parts, state.demos, state.collect.ring),
        state.hparams,
        key,
        n_queries=parts.cfg.queries_per_round,
        sampler=parts.cfg.query_sampler,
    )
    return state.replace(pref=pref)


def session_index(cfg: TrainConfig, done_iterations: jax.Array) -> jax.Array:
    """Which session ends the chunk that ends at ``done_iterations`` (unbatched): 0 none, 1 the
    first, 2 a later one (of ``n_query_rounds``)."""
    first = cfg.first_session_env_steps // cfg.n_envs
    later = jnp.zeros((), bool)
    if cfg.n_query_rounds:
        every = cfg.query_every_iterations
        k = (done_iterations - first) // every
        later = (done_iterations > first) & ((done_iterations - first) % every == 0)
        later = later & (k <= cfg.n_query_rounds)
    return jnp.where(done_iterations == first, 1, jnp.where(later, 2, 0))


def _finite(tree) -> jax.Array:
    return jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in jax.tree_util.tree_leaves(tree)]))


def evaluations(parts: Parts, state: TrainState, snapshots: Any = None) -> Metrics:
    """The chunk's evaluation of the state's actor (``eval/*``); with ``snapshots`` (K - 1
    earlier actors, ``[K - 1, ...]``) every point's in one rollout of the K actors side by side
    (``phases.evaluate_actors``; ``evalpoints/*``, ``[K]``, with the env steps of each point),
    ``eval/*`` the last's; none with ``eval_points = 0``."""
    if parts.cfg.eval_points == 0:
        return {}
    if snapshots is None:
        return phases.evaluate(parts, state.sac.actor, state.eval_key, state.eval_start)
    actors = jax.tree_util.tree_map(
        lambda a, b: jnp.concatenate([a, b[None]]), snapshots, state.sac.actor
    )
    points = phases.evaluate_actors(parts, actors, state.eval_key, state.eval_start)
    cfg = parts.cfg
    stretch = cfg.n_envs * cfg.iterations_per_chunk // cfg.eval_points
    back = jnp.arange(cfg.eval_points - 1, -1, -1)
    out = {k: v[-1] for k, v in points.items()}
    out |= {"evalpoints/" + k.removeprefix("eval/"): v for k, v in points.items()}
    out["evalpoints/env_steps"] = state.collect.env_steps - stretch * back
    return out


def chunk_metrics(
    parts: Parts,
    state: TrainState,
    metrics: Metrics,
    learning,
    ep_ret,
    ep_done,
    snapshots: Any = None,
) -> Metrics:
    """One chunk's metrics: the update metrics averaged over the iterations that learned, the
    training episodes that ended, health flags, the weights' spread and the evaluations."""
    cfg = parts.cfg
    w = learning.astype(jnp.float32)
    agg = {k: jnp.sum(v * w) / jnp.maximum(jnp.sum(w), 1.0) for k, v in metrics.items()}
    n_ep = jnp.sum(ep_done)
    extra = {
        "env_steps": state.collect.env_steps,
        "train/episodes": n_ep,
        "train/episode_return": jnp.sum(jnp.where(ep_done, ep_ret, 0.0)) / jnp.maximum(n_ep, 1),
        # 0 when no episode ended in this chunk (``train/episodes`` says how many did)
        "train/episode_return_min": jnp.where(
            n_ep > 0, jnp.min(jnp.where(ep_done, ep_ret, jnp.inf)), 0.0
        ),
        "train/episode_return_max": jnp.where(
            n_ep > 0, jnp.max(jnp.where(ep_done, ep_ret, -jnp.inf)), 0.0
        ),
        "health/actor_finite": _finite(state.sac.actor),
        "health/critic_finite": _finite(state.sac.critic),
        "health/discriminator_finite": _finite(state.disc.params),
    }
    if parts.method.needs_demos:  # without demonstrations rho is 0/0 (PEBBLE, SAC)
        weights = state.demos.weights
        is_init = jnp.arange(weights.shape[0]) < cfg.n_demos
        extra["pref/weight_entropy"] = -jnp.sum(
            jnp.where(weights > 0, weights * jnp.log(weights), 0)
        )
        extra["pref/augmented_weight"] = jnp.sum(jnp.where(is_init, 0.0, weights))
    if parts.method.uses_reward_nets:
        extra["health/reward_model_finite"] = _finite(state.pref.params)
    evals = evaluations(parts, state, snapshots)
    out = {**agg, **state.pref.stats, **extra, **evals}
    if cfg.log_episodes:  # every finished training episode: [ipc, n] returns and flags
        out["episodes/return"], out["episodes/done"] = ep_ret, ep_done
    return out


class ChunkSteps(NamedTuple):
    """What a chunk's iterations hand to its end: the per-iteration update metrics and
    learning flags ``[ipc]``, the training episodes that ended ``[ipc, n]``, the key of the
    round that may follow (split off the state's key after every chunk of methods that query
    during training) and, with ``eval_points = K > 1``, the actors to evaluate beside the
    chunk's last."""

    metrics: Metrics
    learning: jax.Array
    episode_return: jax.Array
    episode_done: jax.Array
    round_key: jax.Array
    snapshots: Any = None  # the actor at the chunk's first K - 1 eval points, ``[K - 1, ...]``


def chunk_steps(
    parts: Parts, state: TrainState, chunk_idx: jax.Array
) -> tuple[TrainState, ChunkSteps]:
    """A chunk's ``iterations_per_chunk`` iterations. ``chunk_idx`` is unbatched."""
    parts.traces["chunk"] += 1
    ipc, points = parts.cfg.iterations_per_chunk, parts.cfg.eval_points
    idx = chunk_idx * ipc + jnp.arange(ipc)
    step = functools.partial(iteration, parts)
    snapshots = None
    if points <= 1:
        state, (metrics, learning, (ep_ret, ep_done)) = jax.lax.scan(step, state, idx)
    else:  # the same iterations in K stretches, keeping the actor after each but the last

        def stretch(s, ids):
            s, out = jax.lax.scan(step, s, ids)
            return s, (out, s.sac.actor)

        state, (out, actors) = jax.lax.scan(stretch, state, idx.reshape(points, -1))
        flat = lambda x: x.reshape((ipc, *x.shape[2:]))
        metrics, learning, (ep_ret, ep_done) = jax.tree_util.tree_map(flat, out)
        snapshots = jax.tree_util.tree_map(lambda x: x[:-1], actors)
    round_key = jnp.zeros_like(state.key)
    if parts.method.augmentation or parts.method.ring_sessions:
        key, round_key = jax.random.split(state.key)
        if parts.method.augmentation:  # a lane without augmentation keeps MCE-IRL's stream
            key = jnp.where(state.hparams.augment > 0, key, state.key)
        state = state.replace(key=key)
    return state, ChunkSteps(metrics, learning, ep_ret, ep_done, round_key, snapshots)


def round_due(cfg: TrainConfig, chunk_idx) -> Any:
    """Whether an augmentation round ends chunk ``chunk_idx`` (an int on the host, or an
    unbatched array in the step): every ``aug_every_iterations`` iterations, a multiple of the
    chunk (checked by the config), none after the last iteration."""
    done = (chunk_idx + 1) * cfg.iterations_per_chunk
    return (done % cfg.aug_every_iterations == 0) & (done < cfg.n_iterations)


def chunk_rounds(
    parts: Parts, state: TrainState, chunk_idx: jax.Array, key: jax.Array
) -> TrainState:
    """The query round that ends the chunk, where one is due, answered inside the step (none
    with ``host_queries``: the host runs it between ``chunk_steps`` and ``chunk_finish``)."""
    cfg = parts.cfg
    if parts.method.augmentation and not cfg.host_queries:
        state = jax.lax.cond(
            round_due(cfg, chunk_idx),
            functools.partial(augmentation_round, parts),
            lambda s, _: s,
            state,
            key,
        )
    if parts.method.ring_sessions:
        done = (chunk_idx + 1) * cfg.iterations_per_chunk
        state = jax.lax.switch(
            session_index(cfg, done),
            [
                lambda s, _: s,
                functools.partial(first_session, parts),
                functools.partial(later_session, parts),
            ],
            state,
            key,
        )
    return state


def chunk_finish(parts: Parts, state: TrainState, steps: ChunkSteps) -> Metrics:
    """The chunk's metrics and evaluation, from the state after its round."""
    return chunk_metrics(
        parts,
        state,
        steps.metrics,
        steps.learning,
        steps.episode_return,
        steps.episode_done,
        steps.snapshots,
    )


def chunk(parts: Parts, state: TrainState, chunk_idx: jax.Array) -> tuple[TrainState, Metrics]:
    """``iterations_per_chunk`` iterations, the query round when one is due, then the chunk's
    metrics and evaluation. ``chunk_idx`` is unbatched."""
    state, steps = chunk_steps(parts, state, chunk_idx)
    state = chunk_rounds(parts, state, chunk_idx, steps.round_key)
    return state, chunk_finish(parts, state, steps)


def check_replay_room(config: TrainConfig, n_rows: int, padded: int, whose: str = "") -> None:
    """``demos_in_replay``: ``ValueError`` unless the replay holds the ``n_rows``
    demonstration transitions and the run's env steps, so that none is overwritten, and the
    ``padded`` rows (``n_demos * episode_length``) that ``phases.demo_transitions`` writes."""
    if padded > config.replay_capacity:
        raise ValueError(
            f"replay_capacity={config.replay_capacity} is below the {padded} rows (n_demos x "
            "episode_length) that the demonstrations are written into; raise it to at least that"
        )
    if n_rows + config.total_env_steps > config.replay_capacity:
        raise ValueError(
            f"replay_capacity={config.replay_capacity} would overwrite {whose}{n_rows} "
            f"demonstration transitions within the run's {config.total_env_steps} env steps; "
            f"raise it to at least {n_rows + config.total_env_steps}"
        )


def make_train(
    config: TrainConfig,
    env: Env,
    demos: TrajectoryBatch | None,
    hparams: Hyperparams | None = None,
) -> Trainer:
    """Check the inputs, build the static parts, and return the pure functions of a run.

    Args:
      config: static configuration (validated here, before anything compiles).
      env: a task following ``envs.base.Env``.
      demos: ``[n_demos, episode_length, ...]`` padded demonstrations (``None`` for ``sac``).
      hparams: traced hyperparameter defaults (the method's own values are applied to them).
    """
    check_inputs(config, env, demos)
    parts = make_parts(config, env)
    hp_default = parts.method.hyperparams(hparams or Hyperparams())
    hp_default.validate()
    if not parts.method.augmentation and float(hp_default.augment) != 1.0:
        raise ValueError(
            f"augment={float(hp_default.augment):g}: method {config.method!r} has no "
            "augmentation to switch off"
        )
    check_grad_penalty_scale(config, [hp_default.disc_grad_penalty_scale])
    hp_default = hp_default.as_arrays()
    demo_batch = _as_batch(demos, pose_size(env)) if parts.method.needs_demos else None
    if parts.method.demos_in_replay:
        n_rows = int(phases.n_demo_transitions(demos.length, env.episode_length))
        check_replay_room(config, n_rows, int(np.prod(np.shape(demos.obs)[:2])))

    def init_fn(
        key: jax.Array, hp: Hyperparams | None = None, demos: TrajectoryBatch | None = None
    ) -> TrainState:
        """A fresh state; ``demos`` (``[n_demos, L, ...]``, shaped as make_train's) puts another
        D^d in place of make_train's: a dataset lane of one program (``runner.run_seeds``)."""
        hp = hp_default if hp is None else hp
        if demos is None:
            return init(parts, demo_batch, key, hp)
        if demo_batch is None:
            raise ValueError(f"method {config.method!r} takes no demonstrations")
        lane = _as_batch(demos, pose_size(env))
        want = jax.tree_util.tree_map(jnp.shape, demo_batch)
        if jax.tree_util.tree_map(jnp.shape, lane) != want:
            raise ValueError(
                f"a lane's demonstrations must be shaped as make_train's: obs {want.obs}, got "
                f"{tuple(lane.obs.shape)}"
            )
        if parts.method.demos_in_replay:  # a lane's lengths may be traced: room for them all
            padded = int(np.prod(lane.obs.shape[:2]))
            check_replay_room(config, padded, padded, "a lane's ")
        return init(parts, lane, key, hp)

    chunk_fn = functools.partial(chunk, parts)

    def train(key: jax.Array, hp: Hyperparams | None = None) -> tuple[TrainState, Metrics]:
        """Pure: init, then every chunk in one ``lax.scan``. Metrics are ``[n_chunks]``."""
        if config.host_queries:
            raise ValueError("host_queries: the query rounds need the host loop, not train()")
        return jax.lax.scan(chunk_fn, init_fn(key, hp), jnp.arange(config.n_chunks))

    return Trainer(
        config=config,
        env=env,
        default_hparams=hp_default,
        init=init_fn,
        chunk=chunk_fn,
        train=train,
        evaluate=functools.partial(phases.evaluate, parts),
        demo_weights=functools.partial(phases.demo_weights, parts),
        chunk_steps=functools.partial(chunk_steps, parts),
        chunk_finish=functools.partial(chunk_finish, parts),
        propose_initial=functools.partial(propose_initial, parts),
        propose_augmentation=functools.partial(propose_augmentation, parts),
        scripted_labels=phases.scripted_labels,
        incorporate=functools.partial(incorporate, parts),
        round_due=lambda c: bool(parts.method.augmentation and round_due(config, c)),
        networks=parts.nets,
        trace_counts=parts.traces,
    )
