"""The phases of the one train step (Algorithm 1), each a top-level pure function.

Every phase takes ``parts`` (``Parts``: what ``make_train`` builds once and never changes: the
config, the envs, the networks, the buffers and the method), the sub-states it reads, and a
key; it returns the sub-states it changes, and metrics where it has them. Nothing here is
method-specific beyond what ``parts.method`` (a ``MethodSpec``) says, so a method is a choice of
these phases, wired in ``pail_jax.train``:

=====================  ==========================================================================
``collect``            act on ``n_envs`` envs, write the replay buffer, the ring of recent
                       trajectories and the episodes in progress
``query_round``        query segment pairs (of D^d or of recent episodes), label them by the
                       teacher, refit the Bradley-Terry ensemble (Eq. 3-4)
``preference_round``   a query round over D^d, then reweight the demonstrations (Eq. 5-6)
``augment``            add the ring's best trajectories to D^d (Eq. 10)
``discriminator_updates``  ``n_disc_updates`` steps of Eq. 7, agent batch from the replay and
                       demonstration batch drawn by rho
``policy_updates``     ``n_policy_updates`` SAC steps on the method's reward, relabelled at
                       sample time
``exploration_updates``  SAC steps on PEBBLE's k-NN state-entropy reward
``reset_critic``       PEBBLE's fresh critic after the unsupervised phase
``evaluate``           deterministic policy on fresh episodes
=====================  ==========================================================================
"""

from collections.abc import Callable
from typing import Any, NamedTuple

import flax.struct
import jax
import jax.numpy as jnp

from envs.base import Env, VecEnv, VecEnvState
from pail_jax import losses
from pail_jax.algorithms.methods import MethodSpec
from pail_jax.algorithms.updates import (
    Networks,
    SACParams,
    adam,
    airl_update,
    apply_grads,
    bt_fit,
    disc_update,
    sac_update,
)
from pail_jax.buffers import (
    PreferenceBuffer,
    PreferenceState,
    ReplayBuffer,
    ReplayState,
    SegmentPair,
    TrajectoryBatch,
    TrajectoryStore,
    TrajectoryStoreState,
    Transition,
    sample_index,
)
from pail_jax.config import Hyperparams, TrainConfig
from pail_jax.networks import policy_action, update_obs_stats, with_obs_stats
from pail_jax.queries import select_queries
from pail_jax.reweighting import augmentation_draw, discounted_return, softmax_weights
from pail_jax.rollout import rollout
from pail_jax.teacher import teacher_labels

Metrics = dict[str, jax.Array]


class Parts(NamedTuple):
    """The static pieces of a run, built once by ``make_train`` (Python objects, not traced)."""

    cfg: TrainConfig
    method: MethodSpec
    env: Env
    vec: VecEnv
    nets: Networks
    replay: ReplayBuffer
    demo_store: TrajectoryStore
    ring_store: TrajectoryStore
    pref_buf: PreferenceBuffer
    target_entropy: float
    traces: dict[str, int]  # how often each traced function was traced (tests read it)


@flax.struct.dataclass
class CollectState:
    """What acting changes: the envs, the replay buffer, the ring of the latest finished
    trajectories, the ``[n_envs, L]`` episodes in progress and their oracle returns."""

    env: VecEnvState
    replay: ReplayState
    ring: TrajectoryStoreState
    current: TrajectoryBatch
    episode_return: jax.Array  # [n_envs] oracle return so far (logging, expert normalisation)
    env_steps: jax.Array


@flax.struct.dataclass
class DiscState:
    params: Any
    opt: Any


@flax.struct.dataclass
class PreferenceModel:
    """The Bradley-Terry ensemble, its optimiser, the answered queries and the last fit's stats."""

    params: Any
    opt: Any
    buffer: PreferenceState
    stats: Metrics


@flax.struct.dataclass
class DemoState:
    """D^d (initial and augmented demonstrations), rho of Eq. 6 and r^p(tau) of Eq. 5, ``[C]``."""

    store: TrajectoryStoreState
    weights: jax.Array
    pref_return: jax.Array


def collect(
    parts: Parts, cs: CollectState, actor_params, key: jax.Array, random_phase: jax.Array
) -> tuple[CollectState, tuple[jax.Array, jax.Array]]:
    """One vectorised env step: uniform random actions while ``random_phase``, else the policy
    (sampled; tanh of the mean on the first ``mean_action_envs`` envs). Also returns
    ``(return [n], finished [n])`` of the training episodes that ended on this step (oracle
    reward: logging and expert normalisation only)."""
    cfg, n = parts.cfg, parts.cfg.n_envs
    k_pi, k_rand = jax.random.split(key)
    obs = cs.env.env.obs
    sampled = jnp.arange(n) >= cfg.mean_action_envs if cfg.mean_action_envs else True
    a_pi = policy_action(parts.nets.actor, actor_params, obs, k_pi, stochastic=sampled)
    a_rand = jax.random.uniform(k_rand, a_pi.shape, minval=-1.0, maxval=1.0)
    action = jnp.where(random_phase, a_rand, a_pi)
    t = cs.env.env.t
    env_state, out = parts.vec.step(cs.env, action)
    replay = parts.replay.add(
        cs.replay, Transition(obs, action, out.reward, out.next_obs, out.terminated)
    )
    rows = jnp.arange(n)
    cur = cs.current
    pose = None if cur.pose is None else jax.vmap(parts.env.pose)(cs.env.env)
    cur = TrajectoryBatch(
        obs=cur.obs.at[rows, t].set(obs),
        action=cur.action.at[rows, t].set(action),
        oracle_reward=cur.oracle_reward.at[rows, t].set(out.reward),
        length=t + 1,
        pose=None if pose is None else cur.pose.at[rows, t].set(pose),
    )
    done = (out.terminated + out.truncated) > 0
    ring = parts.ring_store.add(cs.ring, cur, done) if parts.method.keeps_ring else cs.ring
    ep_return = cs.episode_return + out.reward
    cs = cs.replace(
        env=env_state,
        replay=replay,
        current=cur,
        ring=ring,
        env_steps=cs.env_steps + n,
        episode_return=jnp.where(done, 0.0, ep_return),
    )
    return cs, (ep_return, done)


def observe(sac: SACParams, obs: jax.Array, mask: jax.Array | None = None) -> SACParams:
    """``obs_norm``: the actor's running observation statistics with ``obs [..., O]`` added
    (where ``mask [...]``), set into the actor, the critic and the target critic alike."""
    stats = update_obs_stats(sac.actor["obs_stats"], obs, mask)
    return sac._replace(
        actor=with_obs_stats(sac.actor, stats),
        critic=with_obs_stats(sac.critic, stats),
        target_critic=with_obs_stats(sac.target_critic, stats),
    )


def preference_returns(parts: Parts, reward_params, trajs: TrajectoryBatch, hp: Hyperparams):
    """r^p(tau) of Eq. 5 under the ensemble-mean reward, ``[N]`` for ``trajs [N, L]`` (zeros
    for a method without reward nets: its weights are then uniform or by length)."""
    if not parts.method.uses_reward_nets:
        return jnp.zeros(trajs.obs.shape[0])
    r = jnp.mean(parts.nets.reward.apply(reward_params, trajs.obs, trajs.action), axis=0)
    return discounted_return(r, trajs.step_mask(), discount=hp.pref_discount)


def demo_weights(
    parts: Parts, reward_params, store: TrajectoryStoreState, hp: Hyperparams
) -> tuple[jax.Array, jax.Array]:
    """``(rho [C], r^p(tau) [C])`` of the demonstration store (Eq. 5-6)."""
    ret = preference_returns(parts, reward_params, store.trajs, hp)
    return softmax_weights(ret, store.valid, hp.beta), ret


@flax.struct.dataclass
class Proposal:
    """A query round's pairs before they are labelled: ``pairs [n, H, ...]`` (labels unset),
    their oracle rewards ``r0, r1 [n, H]`` (for the scripted teacher only; a person never sees
    them), and the keys the round goes on with (the teacher's and the fit's)."""

    pairs: SegmentPair
    r0: jax.Array
    r1: jax.Array
    teacher_key: jax.Array
    fit_key: jax.Array


def propose_queries(
    parts: Parts,
    pref: PreferenceModel,
    pool: TrajectoryStoreState,
    key: jax.Array,
    *,
    n_queries: int,
    sampler: str,
    first_pool: jax.Array | None = None,
) -> Proposal:
    """The first half of a query round: ``n_queries`` segment pairs of the trajectories in
    ``pool`` (D^d, or PEBBLE's ring) by ``sampler``. ``first_pool [C]`` (optional): the slots
    each pair's first segment comes from."""
    k_sel, k_teach, k_fit = jax.random.split(key, 3)
    pairs, r0, r1 = select_queries(
        pool,
        k_sel,
        n=n_queries,
        segment_length=parts.cfg.segment_length,
        sampler=sampler,
        ensemble_fn=parts.nets.reward.apply,
        params=pref.params,
        n_candidates=n_queries * parts.cfg.query_candidates,
        first_pool=first_pool,
    )
    return Proposal(pairs, r0, r1, k_teach, k_fit)


def scripted_labels(proposal: Proposal, hp: Hyperparams) -> tuple[jax.Array, jax.Array]:
    """``(label [n], answered [n])`` of the scripted teacher (``hp.teacher``) for a proposal."""
    pairs = proposal.pairs
    return teacher_labels(
        proposal.teacher_key, proposal.r0, proposal.r1, pairs.mask0, pairs.mask1, hp.teacher
    )


def incorporate_labels(
    parts: Parts,
    pref: PreferenceModel,
    proposal: Proposal,
    label: jax.Array,
    answered: jax.Array,
) -> PreferenceModel:
    """The second half of a query round: add the answered pairs (``label [n]``: P[segment 1
    preferred]; ``answered [n]`` bool) to the preference buffer and refit the ensemble
    (Eq. 3-4; methods whose discriminator learns from the buffer fit nothing here)."""
    cfg = parts.cfg
    buffer = parts.pref_buf.add(pref.buffer, proposal.pairs.replace(label=label), answered)
    if not parts.method.fits_ensemble:  # AILP: the discriminator's updates use the buffer
        stats = {**pref.stats, "pref/queries": buffer.ptr.astype(jnp.float32)}
        return pref.replace(buffer=buffer, stats=stats)
    params, opt, stats = bt_fit(
        parts.nets.reward,
        pref.params,
        pref.opt,
        buffer,
        proposal.fit_key,
        n_members=cfg.n_reward_members,
        batch_size=cfg.bt_batch,
        capacity=parts.pref_buf.capacity,
        max_epochs=cfg.bt_max_epochs,
        target_accuracy=cfg.bt_target_accuracy,
        epoch_steps=cfg.bt_epoch_steps,
    )
    stats = {**stats, "pref/queries": buffer.ptr.astype(jnp.float32)}
    return PreferenceModel(params=params, opt=opt, buffer=buffer, stats=stats)


def query_round(
    parts: Parts,
    pref: PreferenceModel,
    pool: TrajectoryStoreState,
    hp: Hyperparams,
    key: jax.Array,
    *,
    n_queries: int,
    sampler: str,
    first_pool: jax.Array | None = None,
) -> PreferenceModel:
    """A whole query round inside the step: ``propose_queries``, the scripted teacher,
    ``incorporate_labels``."""
    proposal = propose_queries(
        parts, pref, pool, key, n_queries=n_queries, sampler=sampler, first_pool=first_pool
    )
    return incorporate_labels(parts, pref, proposal, *scripted_labels(proposal, hp))


def preference_round(
    parts: Parts,
    pref: PreferenceModel,
    demos: DemoState,
    hp: Hyperparams,
    key: jax.Array,
    *,
    n_queries: int,
    sampler: str,
    first_pool: jax.Array | None = None,
) -> tuple[PreferenceModel, DemoState]:
    """A ``query_round`` over D^d, then the reweighting of D^d by the refitted model (Eq. 6)."""
    pref = query_round(
        parts,
        pref,
        demos.store,
        hp,
        key,
        n_queries=n_queries,
        sampler=sampler,
        first_pool=first_pool,
    )
    weights, ret = demo_weights(parts, pref.params, demos.store, hp)
    return pref, demos.replace(weights=weights, pref_return=ret)


def augment(
    parts: Parts,
    reward_params,
    demos: DemoState,
    ring: TrajectoryStoreState,
    hp: Hyperparams,
    key: jax.Array,
) -> tuple[DemoState, TrajectoryStoreState]:
    """Eq. 10: draw ``aug_m`` ring trajectories by their preference return (top-m at
    ``beta_aug = 0``) into D^d; the drawn ones leave the ring. The weights are left as they
    were: the query round that follows recomputes them."""
    ret = preference_returns(parts, reward_params, ring.trajs, hp)
    idx = augmentation_draw(key, ret, ring.valid, hp.beta_aug, m=parts.cfg.aug_m)
    picked = jax.tree_util.tree_map(lambda x: x[idx], ring.trajs)
    store = parts.demo_store.add(demos.store, picked, ring.valid[idx])
    return demos.replace(store=store), ring.replace(valid=ring.valid.at[idx].set(False))


# The scanned updates carry the last step's metrics rather than stacking every step's and
# keeping the last: a stacked output is a dynamic-update-slice kernel per metric per update
# (6 of the GPU's 100 a SAC update in the census of 2026-12-24, docs/benchmarks.md), which XLA
# keeps although only the last row is read. ``experiments.bench --levers
# carried_metrics=false`` times the stacked form.
CARRY_LAST_METRICS = True


def repeat_updates(step: Callable, carry, n: int, scan: bool, xs=None) -> tuple[Any, Metrics]:
    """``n`` applications of ``step(carry, x) -> (carry, metrics)``, ``x`` the i-th slice of
    ``xs`` (leaves ``[n, ...]``; ``None`` without): one traced step under ``lax.scan``
    (``scan``) or unrolled. Returns the last carry and the last step's metrics (``{}`` when
    ``n == 0``)."""
    if n == 0:
        return carry, {}
    if scan and CARRY_LAST_METRICS:
        x0 = None if xs is None else jax.tree_util.tree_map(lambda v: v[0], xs)
        shapes = jax.eval_shape(lambda c, x: step(c, x)[1], carry, x0)
        zeros = jax.tree_util.tree_map(lambda s: jnp.zeros(s.shape, s.dtype), shapes)
        carried = lambda c, x: (step(c[0], x), None)
        (carry, m), _ = jax.lax.scan(carried, (carry, zeros), xs, length=n)
        return carry, m
    if scan:
        carry, m = jax.lax.scan(step, carry, xs, length=n)
        return carry, jax.tree_util.tree_map(lambda x: x[-1], m)
    m: Metrics = {}
    for i in range(n):
        x = None if xs is None else jax.tree_util.tree_map(lambda v, i=i: v[i], xs)
        carry, m = step(carry, x)
    return carry, m


def split_keys(key: jax.Array, n: int, parts_per_update: int) -> tuple[jax.Array, jax.Array]:
    """The keys ``n`` updates draw when each splits the running key into ``parts_per_update``
    (the first carried on): ``(the key handed on after the last, [n, parts_per_update - 1])``."""

    def split(k, _):
        ks = jax.random.split(k, parts_per_update)
        return ks[0], ks[1:]

    return jax.lax.scan(split, key, None, length=n)


def sail_demo_weights(
    parts: Parts,
    disc_params,
    demos: DemoState,
    d_obs: jax.Array,
    d_act: jax.Array,
    env_steps: jax.Array,
    hp: Hyperparams,
    key: jax.Array,
) -> jax.Array:
    """SAIL's weights ``[B_e]`` of a demonstration batch: the threshold k(t) from the current
    reward of the valid demonstration pairs of D^d, then soft or hard selection of the batch's
    pairs by their reward (``losses.sail_threshold``, ``losses.sail_weights``).

    SAIL scores every pair at every update. Where D^d holds more than ``sail_sample`` steps
    (GridWorld's 600 x 100), the median and minimum come from ``sail_sample`` pairs drawn
    uniformly instead (ours: all 60 000 pairs at every update cost more than the rest of the
    step on a CPU); ``sail_sample = 0`` scores them all."""
    trajs, apply, cfg = demos.store.trajs, parts.nets.disc.apply, parts.cfg
    if cfg.sail_sample and cfg.sail_sample < trajs.obs.shape[0] * trajs.obs.shape[1]:
        obs, act = parts.demo_store.sample_steps(demos.store, key, demos.weights, cfg.sail_sample)
        scores, valid = apply(disc_params, obs, act), jnp.ones((cfg.sail_sample,), bool)
    else:
        scores = apply(disc_params, trajs.obs, trajs.action).reshape(-1)
        valid = ((trajs.step_mask() > 0) & demos.store.valid[:, None]).reshape(-1)
    k = losses.sail_threshold(
        scores, valid, env_steps, t0=hp.sail_t0, horizon=hp.sail_horizon, power=hp.sail_power
    )
    return losses.sail_weights(
        apply(disc_params, d_obs, d_act),
        k,
        env_steps,
        t0=hp.sail_t0,
        mode=cfg.sail_weights,
        alpha=hp.sail_alpha,
    )


def discriminator_updates(
    parts: Parts,
    disc: DiscState,
    replay: ReplayState,
    demos: DemoState,
    hp: Hyperparams,
    key: jax.Array,
    env_steps: jax.Array,
    prefs: PreferenceState | None = None,
    actor_params=None,
) -> tuple[DiscState, jax.Array, Metrics]:
    """``n_disc_updates`` steps of Eq. 7 (or the logistic loss, ``disc_objective``; plus DAC's
    gradient penalty when its weight is set): agent batch ``[disc_batch]`` uniform from the
    replay, demonstration batch drawn from D^d by rho (a trajectory by rho, then a uniform valid
    step); with ``sail_selection`` each demonstration pair is weighted by SAIL's schedule at
    ``env_steps``; with ``discriminator_preferences`` (AILP) ``hp.pref_weight`` times the
    Bradley-Terry loss of ``[disc_pref_batch]`` answered pairs of ``prefs`` drawn uniformly (no
    term before the first answer). ``disc_objective="airl"``: AIRL's update on replay and
    demonstration transitions instead (``updates.airl_update``, needing ``actor_params`` for
    log pi).

    Returns the new state, the key the last update handed on (the policy phase continues from
    it, as the step did before it was split into phases) and the last update's metrics."""
    cfg = parts.cfg

    def airl_step(carry, _):
        params, opt, key = carry
        key, k_agent, k_demo = jax.random.split(key, 3)
        agent = parts.replay.sample(replay, k_agent, cfg.disc_batch)
        d_obs, d_act, d_next = parts.demo_store.sample_transitions(
            demos.store, k_demo, demos.weights, cfg.disc_batch
        )
        log_pi = lambda obs, act: losses.tanh_gaussian_log_prob(
            *parts.nets.actor.apply(actor_params, obs), act
        )
        params, opt, m = airl_update(
            parts.nets.disc,
            params,
            opt,
            agent,
            log_pi(agent.obs, agent.action),
            d_obs,
            d_next,
            log_pi(d_obs, d_act),
            discount=cfg.discount,
            weight_decay=hp.disc_weight_decay,
        )
        return (params, opt, key), m

    def step(carry, pre):
        params, opt, key = carry
        if pre is None:
            key, k_agent, k_demo, k_gp = jax.random.split(key, 4)
            agent = parts.replay.sample(replay, k_agent, cfg.disc_batch)
            d_obs, d_act = parts.demo_store.sample_steps(
                demos.store, k_demo, demos.weights, cfg.disc_batch
            )
        else:  # drawn for every update at once (``presample_batches``)
            agent, (d_obs, d_act), k_gp = pre
        pref_args = {}
        if parts.method.discriminator_preferences:
            k_pref = jax.random.fold_in(k_gp, 2)
            answered = prefs.valid.astype(jnp.float32)
            idx = sample_index(k_pref, answered, (cfg.disc_pref_batch,))
            pref_args = dict(
                pref_pairs=jax.tree_util.tree_map(lambda x: x[idx], prefs.pairs),
                pref_valid=prefs.valid[idx],
                pref_weight=hp.pref_weight,
            )
        w = None
        if parts.method.sail_selection:
            k_sail = jax.random.fold_in(k_gp, 1)
            w = sail_demo_weights(parts, params, demos, d_obs, d_act, env_steps, hp, k_sail)
        params, opt, m = disc_update(
            parts.nets.disc.apply,
            params,
            opt,
            agent.obs,
            agent.action,
            d_obs,
            d_act,
            k_gp,
            weight_decay=hp.disc_weight_decay,
            grad_penalty=cfg.disc_grad_penalty,
            grad_penalty_scale=hp.disc_grad_penalty_scale,
            demo_weight=w,
            objective=cfg.disc_objective,
            one_pass=cfg.disc_one_pass,
            **pref_args,
        )
        if w is not None:
            m = {**m, "train/sail_weight_mean": jnp.mean(w)}
        return (params, opt, key), m

    if cfg.disc_objective == "airl":
        carry, m = repeat_updates(
            airl_step, (disc.params, disc.opt, key), cfg.n_disc_updates, cfg.scan_updates
        )
        return DiscState(carry[0], carry[1]), carry[2], m
    pre = None
    if cfg.presample_batches and cfg.n_disc_updates:
        # every update's minibatches in one gather per buffer (vmapped over the same keys the
        # updates would draw: the same rows, so the same run bit for bit)
        last, ks = split_keys(key, cfg.n_disc_updates, 4)
        agent = jax.vmap(lambda k: parts.replay.sample(replay, k, cfg.disc_batch))(ks[:, 0])
        draw = lambda k: parts.demo_store.sample_steps(
            demos.store, k, demos.weights, cfg.disc_batch
        )
        pre = (agent, jax.vmap(draw)(ks[:, 1]), ks[:, 2])
    (params, opt, key), m = repeat_updates(
        step, (disc.params, disc.opt, key), cfg.n_disc_updates, cfg.scan_updates, pre
    )
    if pre is not None:  # the carried key is unused on this path; hand on the one drawn
        key = last
    return DiscState(params, opt), key, m


def policy_reward(parts: Parts, disc_params, reward_params, batch: Transition) -> jax.Array:
    """The ``[B]`` reward SAC maximises on a replay batch, relabelled at sample time: the
    discriminator's r_d (plus ``reward_offset``; AIRL's ``f(s, s')``), the ensemble-mean r-hat
    of the preference model (PEBBLE), SSRR's regressed ``r(s')`` (mean of its nets), or the
    oracle reward."""
    source = parts.method.policy_reward
    if source == "discriminator" and parts.cfg.disc_objective == "airl":
        disc = parts.nets.disc
        g, h, h_next = (
            disc.apply(disc_params, batch.obs, None),
            disc.potential(disc_params, batch.obs),
            disc.potential(disc_params, batch.next_obs),
        )
        f = losses.airl_shaped_reward(g, h, h_next, batch.terminated, discount=parts.cfg.discount)
        return f + parts.cfg.reward_offset
    if source == "regression":  # SSRR: the learned r(s') of the frozen reward nets
        return jnp.mean(parts.nets.reward.apply(reward_params, batch.next_obs, None), axis=0)
    if source == "discriminator":
        # Eq. 7 is unchanged by a constant shift of r_d; the offset only sets the sign of the
        # per-step reward the policy sees (a survival bonus where tasks end).
        r = parts.nets.disc.apply(disc_params, batch.obs, batch.action)
        return r + parts.cfg.reward_offset
    if source == "preference":
        return jnp.mean(parts.nets.reward.apply(reward_params, batch.obs, batch.action), axis=0)
    return batch.reward


def policy_updates(
    parts: Parts,
    sac: SACParams,
    disc_params,
    reward_params,
    replay: ReplayState,
    hp: Hyperparams,
    key: jax.Array,
    n_updates: int | None = None,
) -> tuple[SACParams, Metrics]:
    """``n_updates`` (default ``n_policy_updates``, unrolled unless ``scan_updates``; any other
    count is scanned, so PEBBLE's 100 updates after the reset compile once) SAC steps on
    ``[sac_batch]`` replay batches rewarded by ``policy_reward``. Returns the new parameters
    and the last step's metrics."""
    cfg = parts.cfg

    def step(carry, pre):
        sac, key = carry
        if pre is None:
            key, k_batch, k_upd = jax.random.split(key, 3)
            batch = parts.replay.sample(replay, k_batch, cfg.sac_batch)
        else:  # drawn for every update at once (``presample_batches``)
            batch, k_upd = pre
        sac, m = sac_update(
            parts.nets,
            sac,
            batch,
            policy_reward(parts, disc_params, reward_params, batch),
            k_upd,
            discount=cfg.discount,
            tau=hp.tau,
            target_entropy=parts.target_entropy,
            auto_alpha=cfg.auto_alpha,
            fused=cfg.sac_fused,
        )
        return (sac, key), m

    n, scan = (cfg.n_policy_updates, cfg.scan_updates) if n_updates is None else (n_updates, True)
    pre = None
    if cfg.presample_batches and n:
        _, ks = split_keys(key, n, 3)
        draw = lambda k: parts.replay.sample(replay, k, cfg.sac_batch)
        pre = (jax.vmap(draw)(ks[:, 0]), ks[:, 1])  # as the discriminator's, above
    (sac, _), m = repeat_updates(step, (sac, key), n, scan, pre)
    return sac, m


def exploration_updates(
    parts: Parts,
    sac: SACParams,
    moments: losses.RunningMoments,
    replay: ReplayState,
    demos: DemoState,
    hp: Hyperparams,
    key: jax.Array,
) -> tuple[tuple[SACParams, losses.RunningMoments], Metrics]:
    """PEBBLE's unsupervised phase: ``n_policy_updates`` SAC steps on the state-entropy reward
    ``knn_state_entropy(s) / std`` (B-Pref's ``update_state_ent``), the running moments updated
    by each batch first. The neighbours are the ``first_session_env_steps`` replay rows the
    agent collected, all it holds during this phase (unfilled rows masked); BC-PEBBLE's
    demonstration rows in front of them are not neighbours (ours: B-Pref, without
    demonstrations, has no such rows; with GridWorld's 60 000 they would make this phase 11x
    dearer)."""
    cfg = parts.cfg
    start = replay_demo_rows(parts, demos)  # traced: a dataset lane's own count
    n_ref = min(cfg.first_session_env_steps, cfg.replay_capacity)
    reference = jax.lax.dynamic_slice_in_dim(replay.data.obs, start, n_ref)
    valid = jnp.arange(n_ref) < replay.size - start

    def step(carry, _):
        sac, moments, key = carry
        key, k_batch, k_upd = jax.random.split(key, 3)
        batch = parts.replay.sample(replay, k_batch, cfg.sac_batch)
        entropy = losses.knn_state_entropy(batch.obs, reference, valid, cfg.knn_k)
        moments = losses.running_moments(moments, entropy)
        sac, m = sac_update(
            parts.nets,
            sac,
            batch,
            entropy / moments.std,
            k_upd,
            discount=cfg.discount,
            tau=hp.tau,
            target_entropy=parts.target_entropy,
            auto_alpha=cfg.auto_alpha,
            fused=cfg.sac_fused,
        )
        return (sac, moments, key), m

    (sac, moments, _), m = repeat_updates(
        step, (sac, moments, key), cfg.n_policy_updates, cfg.scan_updates
    )
    return (sac, moments), m


def demo_transition_mask(length: jax.Array, episode_length: int) -> tuple[jax.Array, jax.Array]:
    """``[n_demos, episode_length]`` masks of the demonstration transitions that go into the
    replay (``kept``) and of their terminations (``terminated``), from ``length [n_demos]``.
    Every step but the last of each trajectory has its next observation; the last step of a
    trajectory that ended before ``episode_length`` is a termination (its next observation is
    never used); that of a full-length one has no next observation and is left out. Works on
    the host (numpy) and traced alike, so one lane's count may differ from another's."""
    t = jnp.arange(episode_length)[None, :]
    n = jnp.asarray(length)[:, None]
    keep = jnp.where(n < episode_length, n, n - 1)
    return t < keep, (t == n - 1) & (n < episode_length)


def n_demo_transitions(length: jax.Array, episode_length: int) -> jax.Array:
    """How many demonstration transitions ``demo_transition_mask`` keeps (int32 scalar)."""
    return jnp.sum(demo_transition_mask(length, episode_length)[0], dtype=jnp.int32)


def replay_demo_rows(parts: Parts, demos: DemoState) -> jax.Array:
    """How many replay rows, from row 0, hold demonstration transitions (``demos_in_replay``,
    BC-PEBBLE: D^d's first ``n_demos`` slots, which it never changes; 0 for other methods)."""
    if not parts.method.demos_in_replay:
        return jnp.zeros((), jnp.int32)
    length = demos.store.trajs.length[: parts.cfg.n_demos]
    return n_demo_transitions(length, parts.env.episode_length)


def demo_transitions(parts: Parts, demos: TrajectoryBatch) -> tuple[Transition, jax.Array]:
    """BC-PEBBLE's demonstration transitions for the replay: ``[n_demos * episode_length]``
    rows, the kept ones first in (trajectory, step) order and zeros after them, and how many
    are kept. Computed from the traced lengths, so each lane of one program writes its own
    dataset's (the rows are the same whatever the count: ``n_demos * episode_length``)."""
    L = parts.env.episode_length
    kept, term = demo_transition_mask(demos.length, L)
    kept = kept.reshape(-1)
    order = jnp.argsort(~kept, stable=True)  # kept rows first, each group in its own order
    traj, step = order // L, order % L
    nxt = jnp.minimum(step + 1, L - 1)
    rows = Transition(
        demos.obs[traj, step],
        demos.action[traj, step],
        demos.oracle_reward[traj, step],
        demos.obs[traj, nxt],
        term.reshape(-1)[order].astype(jnp.float32),
    )
    live = kept[order]
    zero = lambda x: jnp.where(live.reshape(-1, *(1,) * (x.ndim - 1)), x, jnp.zeros_like(x))
    return jax.tree_util.tree_map(zero, rows), jnp.sum(kept, dtype=jnp.int32)


def behaviour_cloning(
    parts: Parts, sac: SACParams, demos: DemoState, key: jax.Array
) -> tuple[SACParams, Metrics]:
    """BC-PEBBLE's pre-training: ``bc_steps`` Adam steps of the actor (its own optimizer) on the
    tanh-Gaussian NLL of ``[bc_batch]`` demonstration pairs drawn by ``demos.weights``
    (uniform over pairs where they are proportional to length)."""
    cfg, actor_fn = parts.cfg, parts.nets.actor.apply

    def step(carry, k):
        actor, opt = carry
        obs, act = parts.demo_store.sample_steps(demos.store, k, demos.weights, cfg.bc_batch)
        loss, grads = jax.value_and_grad(lambda p: losses.bc_loss(*actor_fn(p, obs), act))(actor)
        actor, opt = apply_grads(actor, opt, grads)
        return (actor, opt), loss

    (actor, opt), loss = jax.lax.scan(
        step, (sac.actor, sac.actor_opt), jax.random.split(key, cfg.bc_steps)
    )
    return sac._replace(actor=actor, actor_opt=opt), {"train/bc_loss": loss[-1]}


def query_pool(parts: Parts, demos: DemoState, ring: TrajectoryStoreState) -> TrajectoryStoreState:
    """The trajectories a session queries: the ring of recent episodes, with D^d's slots in
    front of it for ``query_source="demos+ring"`` (BC-PEBBLE: the demonstrations never leave
    the pool)."""
    if parts.method.query_source == "ring":
        return ring
    cat = lambda a, b: jnp.concatenate([a, b], axis=0)
    return ring.replace(
        trajs=jax.tree_util.tree_map(cat, demos.store.trajs, ring.trajs),
        valid=cat(demos.store.valid, ring.valid),
    )


def reset_critic(parts: Parts, sac: SACParams, hp: Hyperparams, key: jax.Array) -> SACParams:
    """PEBBLE's reset after the unsupervised phase: fresh critic, target critic and critic
    optimizer; the actor, the temperature and their optimizers are kept (B-Pref
    ``reset_critic``)."""
    critic = parts.nets.critic.init(key)
    if parts.cfg.obs_norm:  # the statistics describe the replay, which is kept
        critic = with_obs_stats(critic, sac.critic["obs_stats"])
    return sac._replace(
        critic=critic, critic_opt=adam(hp.lr_critic).init(critic), target_critic=critic
    )


def evaluate(parts: Parts, actor_params, key: jax.Array, start: Any = None) -> Metrics:
    """Deterministic policy (tanh of the mean) on ``n_eval_envs`` fresh episodes; the env's
    episode metrics under ``eval/``. ``start``: the episodes' start states (``rollout``'s),
    where the state holds them (``TrainState.eval_start``); else reset here."""
    nets = parts.nets
    policy = lambda obs, k: policy_action(nets.actor, actor_params, obs, k, stochastic=False)
    trajs, metrics = rollout(parts.env, policy, key, parts.cfg.n_eval_envs, start=start)
    out = parts.env.episode_metrics(metrics, trajs.oracle_reward, trajs.step_mask())
    return {f"eval/{k}": v for k, v in out.items()}


def evaluate_actors(parts: Parts, actors, key: jax.Array, start: Any = None) -> Metrics:
    """``evaluate`` of K actors (leaves ``[K, ...]``) on the same ``n_eval_envs`` episodes, as
    one rollout of ``K * n_eval_envs`` envs (``rollout(copies=K)``); every metric ``[K]``,
    actor k's what ``evaluate(parts, actor k, key)`` gives."""
    nets, n = parts.nets, parts.cfg.n_eval_envs
    k_actors = jax.tree_util.tree_leaves(actors)[0].shape[0]
    per_actor = lambda x: x.reshape((k_actors, n, *x.shape[1:]))

    def policy(obs, k):
        act = lambda a, o: policy_action(nets.actor, a, o, k, stochastic=False)
        return jax.vmap(act)(actors, per_actor(obs)).reshape((obs.shape[0], -1))

    trajs, metrics = rollout(parts.env, policy, key, n, copies=k_actors, start=start)
    trajs, metrics = jax.tree_util.tree_map(per_actor, (trajs, metrics))
    out = jax.vmap(lambda m, t: parts.env.episode_metrics(m, t.oracle_reward, t.step_mask()))(
        metrics, trajs
    )
    return {f"eval/{k}": v for k, v in out.items()}
