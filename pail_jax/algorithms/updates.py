"""Pure update rules composed by the train step: SAC, the discriminator, the BT ensemble.

Each takes parameters, optimizer states, a batch and a key, and returns new parameters, new
optimizer states and a metrics dict. Nothing here touches buffers or envs.
"""

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax

from pail_jax import losses
from pail_jax.buffers.preference import PreferenceState, SegmentPair
from pail_jax.buffers.replay import Transition
from pail_jax.buffers.trajectory import sample_index
from pail_jax.networks import (
    AIRLNetwork,
    EnsembleNetwork,
    Network,
    make_actor,
    make_airl_discriminator,
    make_critic,
    make_discriminator,
    make_reward_ensemble,
    sample_tanh_gaussian,
)


class Networks(NamedTuple):
    actor: Network
    critic: Network
    disc: Network | AIRLNetwork
    reward: EnsembleNetwork


def make_networks(cfg, obs_size: int, action_size: int) -> Networks:
    """All networks of a run, from the static config."""
    return Networks(
        actor=make_actor(obs_size, action_size, cfg.actor_hidden, cfg.obs_norm),
        critic=make_critic(
            obs_size, action_size, cfg.critic_hidden, cfg.obs_norm, vmapped=cfg.critic_vmap
        ),
        disc=make_airl_discriminator(obs_size, cfg.disc_hidden)
        if cfg.disc_objective == "airl"
        else make_discriminator(
            obs_size,
            action_size,
            cfg.disc_hidden,
            state_only=cfg.disc_state_only,
            reward_bound=cfg.reward_bound,
            output=cfg.disc_output,
        ),
        reward=make_reward_ensemble(
            obs_size,
            action_size,
            cfg.reward_hidden,
            n_members=cfg.n_reward_members,
            hidden_activation=cfg.reward_hidden_activation,
            output_activation=cfg.reward_output_activation,
            state_only=cfg.reward_state_only,
        ),
    )


def adam(learning_rate: jax.Array) -> optax.GradientTransformation:
    """Adam whose learning rate lives in its state, so it can be a traced, vmapped leaf."""
    return optax.inject_hyperparams(optax.adam)(learning_rate=learning_rate)


def apply_grads(params, opt_state, grads):
    """One optimizer step; the transformation is rebuilt from the state's own learning rate."""
    opt = adam(opt_state.hyperparams["learning_rate"])
    updates, opt_state = opt.update(grads, opt_state, params)
    return optax.apply_updates(params, updates), opt_state


class SACParams(NamedTuple):
    actor: Any
    actor_opt: Any
    critic: Any
    critic_opt: Any
    target_critic: Any
    log_alpha: jax.Array
    alpha_opt: Any


def init_sac(nets: Networks, hp, actor_key: jax.Array, critic_key: jax.Array) -> SACParams:
    """Fresh SAC parameters: actor and critic from their keys, the target critic equal to the
    critic, ``log alpha`` at ``hp.alpha``, and an Adam state each at ``hp``'s learning rates
    (``lr_actor``, ``lr_critic``, ``lr_alpha``)."""
    actor, critic = nets.actor.init(actor_key), nets.critic.init(critic_key)
    log_alpha = jnp.log(jnp.asarray(hp.alpha, jnp.float32))
    return SACParams(
        actor=actor,
        actor_opt=adam(hp.lr_actor).init(actor),
        critic=critic,
        critic_opt=adam(hp.lr_critic).init(critic),
        target_critic=critic,
        log_alpha=log_alpha,
        alpha_opt=adam(hp.lr_alpha).init(log_alpha),
    )


def sac_update(
    nets: Networks,
    sac: SACParams,
    batch: Transition,
    reward: jax.Array,
    key: jax.Array,
    *,
    discount: jax.Array,
    tau: jax.Array,
    target_entropy: float,
    auto_alpha: bool,
    fused: bool = False,
) -> tuple[SACParams, dict[str, jax.Array]]:
    """One SAC step on ``batch [B]`` with rewards ``reward [B]`` (discriminator or oracle).

    The critic regresses on the soft Bellman target (Eqs. 3 and 5 of arXiv:1812.05905), then
    the actor (Eq. 7) and, with ``auto_alpha``, the temperature (Eq. 18) step. By default the
    actor's loss sees the critic just updated, as BPref's SAC does. ``fused`` (a speed lever,
    ``TrainConfig.sac_fused``) takes critic and actor gradients from one backward pass of
    their summed losses at the step's starting parameters, the actor's ``Q`` under
    ``stop_gradient`` (brax's SAC order: the actor sees the critic of the step before), so
    neither half waits for the other.
    """
    k_next, k_pi = jax.random.split(key)
    alpha = jnp.exp(sac.log_alpha)

    def target_from(next_mean, next_log_std):
        next_a, next_logp = sample_tanh_gaussian(k_next, next_mean, next_log_std)
        nq1, nq2 = nets.critic.apply(sac.target_critic, batch.next_obs, next_a)
        return losses.sac_target(
            reward, batch.terminated, nq1, nq2, next_logp, alpha=alpha, discount=discount
        )

    def critic_loss(p, target):
        q1, q2 = nets.critic.apply(p, batch.obs, batch.action)
        return jnp.mean(losses.sac_critic_loss(q1, q2, target)), jnp.mean(q1)

    def actor_loss(mean, log_std, critic_params):
        a, logp = sample_tanh_gaussian(k_pi, mean, log_std)
        q1, q2 = nets.critic.apply(critic_params, batch.obs, a)
        return jnp.mean(losses.sac_actor_loss(logp, q1, q2, alpha=alpha)), logp

    target = target_from(*nets.actor.apply(sac.actor, batch.next_obs))
    if fused:

        def joint_loss(params):
            critic_p, actor_p = params
            c_loss, q_mean = critic_loss(critic_p, target)
            mean, log_std = nets.actor.apply(actor_p, batch.obs)
            a_loss, logp = actor_loss(mean, log_std, jax.lax.stop_gradient(critic_p))
            return c_loss + a_loss, (c_loss, q_mean, a_loss, logp)

        (_, (c_loss, q_mean, a_loss, logp)), (c_grads, a_grads) = jax.value_and_grad(
            joint_loss, has_aux=True
        )((sac.critic, sac.actor))
        critic, critic_opt = apply_grads(sac.critic, sac.critic_opt, c_grads)
    else:
        (c_loss, q_mean), c_grads = jax.value_and_grad(critic_loss, has_aux=True)(
            sac.critic, target
        )
        critic, critic_opt = apply_grads(sac.critic, sac.critic_opt, c_grads)
        (a_loss, logp), a_grads = jax.value_and_grad(
            lambda p: actor_loss(*nets.actor.apply(p, batch.obs), critic), has_aux=True
        )(sac.actor)
    actor, actor_opt = apply_grads(sac.actor, sac.actor_opt, a_grads)

    log_alpha, alpha_opt = sac.log_alpha, sac.alpha_opt
    if auto_alpha:
        al_grad = jax.grad(
            lambda la: jnp.mean(losses.sac_alpha_loss(la, logp, target_entropy=target_entropy))
        )(log_alpha)
        log_alpha, alpha_opt = apply_grads(log_alpha, alpha_opt, al_grad)

    target_critic = optax.incremental_update(critic, sac.target_critic, tau)
    new = SACParams(actor, actor_opt, critic, critic_opt, target_critic, log_alpha, alpha_opt)
    metrics = {
        "train/critic_loss": c_loss,
        "train/actor_loss": a_loss,
        "train/q_mean": q_mean,
        "train/entropy": -jnp.mean(logp),
        "train/alpha": alpha,
        "train/reward_mean": jnp.mean(reward),
    }
    return new, metrics


def disc_update(
    disc_fn: Callable,
    params,
    opt_state,
    agent_obs: jax.Array,
    agent_action: jax.Array,
    demo_obs: jax.Array,
    demo_action: jax.Array,
    key: jax.Array,
    *,
    weight_decay: jax.Array,
    grad_penalty: float,
    grad_penalty_scale: jax.Array | float = 1.0,
    demo_weight: jax.Array | None = None,
    objective: str = "mce_irl",
    pref_pairs: SegmentPair | None = None,
    pref_valid: jax.Array | None = None,
    pref_weight: jax.Array | float = 0.0,
    one_pass: bool = False,
):
    """One step of the discriminator objective: Eq. 7 (``objective="mce_irl"``,
    ``losses.mce_irl_discriminator_loss``) or the logistic loss of adversarial imitation
    (``"logistic"``, ``losses.gail_discriminator_loss`` on the logits, plus the same weight
    decay), plus ``grad_penalty`` (static: 0 skips it) times ``grad_penalty_scale`` (traced)
    times the gradient penalty on agent/demo interpolates (DAC);
    ``demo_weight [B_e]`` weighs the demonstration term (SAIL). With ``pref_pairs`` (``[B_p, H,
    ...]`` segment pairs, ``pref_valid [B_p]``) AILP's preference term
    ``pref_weight * losses.discriminator_preference_loss`` on the discriminator's outputs is
    added. ``one_pass`` (a speed lever, ``TrainConfig.disc_one_pass``) applies ``disc_fn`` once
    to ``[agent; demo]`` (``[B + B_e, ...]``) instead of once to each: XLA merges the two
    forward passes' matrix products itself, not their backward ones, which stay two weight
    gradients a layer (``bench/hlo/disc--*``). The same loss; the weight gradients summed in
    another order, so the same run to float rounding."""
    obs_size = agent_obs.shape[-1]

    def loss_fn(p):
        if one_pass:
            n = agent_obs.shape[0]
            both = disc_fn(
                p,
                jnp.concatenate([agent_obs, demo_obs]),
                jnp.concatenate([agent_action, demo_action]),
            )
            r_agent, r_demo = both[:n], both[n:]
        else:
            r_agent = disc_fn(p, agent_obs, agent_action)
            r_demo = disc_fn(p, demo_obs, demo_action)
        if objective == "mce_irl":
            loss = losses.mce_irl_discriminator_loss(
                r_agent, r_demo, params=p, weight_decay=weight_decay, demo_weight=demo_weight
            )
        elif objective == "logistic":
            if demo_weight is not None:
                raise ValueError("demo_weight (SAIL) weighs Eq. 7's demonstration term only")
            loss = losses.gail_discriminator_loss(r_agent, r_demo)
            loss = loss + weight_decay * losses.l2_penalty(p)
        else:
            raise ValueError(f"objective must be 'mce_irl' or 'logistic', got {objective!r}")
        pref = jnp.zeros(())
        if pref_pairs is not None:
            pref = losses.discriminator_preference_loss(
                disc_fn(p, pref_pairs.obs0, pref_pairs.action0),
                disc_fn(p, pref_pairs.obs1, pref_pairs.action1),
                pref_pairs.mask0,
                pref_pairs.mask1,
                pref_pairs.label,
                pref_valid,
            )
        total = loss + pref_weight * pref
        gp = jnp.zeros(())
        if grad_penalty:  # static: the penalty's vmapped gradients cost as much as the step
            point = lambda x: disc_fn(p, x[None, :obs_size], x[None, obs_size:])[0]
            gp = losses.gradient_penalty(
                point,
                jnp.concatenate([agent_obs, agent_action], -1),
                jnp.concatenate([demo_obs, demo_action], -1),
                key,
            )
            total = total + grad_penalty * grad_penalty_scale * gp
        return total, (loss, gp, pref, jnp.mean(r_agent), jnp.mean(r_demo))

    (_, (loss, gp, pref, ra, rd)), grads = jax.value_and_grad(loss_fn, has_aux=True)(params)
    params, opt_state = apply_grads(params, opt_state, grads)
    metrics = {
        "train/disc_loss": loss,
        "train/disc_grad_penalty": gp,
        "train/disc_agent_reward": ra,
        "train/disc_demo_reward": rd,
    }
    if pref_pairs is not None:
        metrics["train/disc_preference_loss"] = pref
    return params, opt_state, metrics


def airl_update(
    disc: AIRLNetwork,
    params,
    opt_state,
    agent: Transition,
    agent_log_pi: jax.Array,
    demo_obs: jax.Array,
    demo_next_obs: jax.Array,
    demo_log_pi: jax.Array,
    *,
    discount: float,
    weight_decay: jax.Array,
):
    """One step of AIRL's state-only discriminator (``losses.airl_discriminator_loss`` on
    ``f = g(s) + gamma h(s') - h(s)``, plus weight decay): replay transitions ``agent [B]``
    against demonstration transitions ``[B_e]``, each with the current policy's
    ``log pi(a|s)``. Demonstration transitions never terminate (their last steps are not
    drawn)."""

    def f(p, obs, nxt, terminated):
        g, h, h_next = disc.apply(p, obs, None), disc.potential(p, obs), disc.potential(p, nxt)
        return losses.airl_shaped_reward(g, h, h_next, terminated, discount=discount)

    def loss_fn(p):
        f_agent = f(p, agent.obs, agent.next_obs, agent.terminated)
        f_demo = f(p, demo_obs, demo_next_obs, jnp.zeros(demo_obs.shape[0]))
        loss = losses.airl_discriminator_loss(f_agent, agent_log_pi, f_demo, demo_log_pi)
        return loss + weight_decay * losses.l2_penalty(p), (
            loss,
            jnp.mean(f_agent),
            jnp.mean(f_demo),
        )

    (_, (loss, fa, fd)), grads = jax.value_and_grad(loss_fn, has_aux=True)(params)
    params, opt_state = apply_grads(params, opt_state, grads)
    metrics = {
        "train/disc_loss": loss,
        "train/disc_agent_reward": fa,
        "train/disc_demo_reward": fd,
    }
    return params, opt_state, metrics


def bt_fit(
    reward_net: EnsembleNetwork,
    params,
    opt_state,
    prefs: PreferenceState,
    key: jax.Array,
    *,
    n_members: int,
    batch_size: int,
    capacity: int,
    max_epochs: int,
    target_accuracy: float,
    epoch_steps: str = "labelled",
):
    """Fit the Bradley-Terry ensemble on the preference buffer (Eq. 3-4), B-Pref style.

    An epoch is ``ceil(n / batch_size)`` minibatch steps, each member drawing its own minibatch
    from the answered queries, where ``n`` is the number of answered queries
    (``epoch_steps="labelled"``, B-Pref's ``train_reward``) or the buffer's ``capacity``
    (``"capacity"``, what this function did until 2026-12-16). Training stops after the first
    epoch whose mean accuracy on hard labels reaches ``target_accuracy``, or after
    ``max_epochs``. Returns ``(params, opt_state, metrics)``.
    """
    if epoch_steps not in ("labelled", "capacity"):
        raise ValueError(f"epoch_steps must be 'labelled' or 'capacity', got {epoch_steps!r}")
    max_steps = math.ceil(capacity / batch_size)
    apply_each = reward_net.apply_each
    answered = prefs.valid.astype(jnp.float32)
    if epoch_steps == "labelled":
        n_steps = jnp.maximum((jnp.sum(prefs.valid) + batch_size - 1) // batch_size, 1)
    else:
        n_steps = max_steps

    def loss_fn(p, pairs):
        r0 = apply_each(p, pairs.obs0, pairs.action0)
        r1 = apply_each(p, pairs.obs1, pairs.action1)
        per = losses.bt_loss(r0, r1, pairs.mask0, pairs.mask1, pairs.label)  # [N, B]
        logit = losses.segment_return(r1, pairs.mask1) - losses.segment_return(r0, pairs.mask0)
        hard = pairs.label != 0.5
        correct = ((logit > 0) == (pairs.label > 0.5)) & hard
        acc = jnp.sum(correct) / jnp.maximum(jnp.sum(hard), 1)
        return jnp.sum(jnp.mean(per, axis=-1)), (jnp.mean(per), acc)

    def sgd_step(carry, k):
        p, o = carry
        idx = sample_index(k, answered, (n_members, batch_size))
        pairs = jax.tree_util.tree_map(lambda buf: buf[idx], prefs.pairs)
        (_, (loss, acc)), grads = jax.value_and_grad(loss_fn, has_aux=True)(p, pairs)
        p, o = apply_grads(p, o, grads)
        return (p, o), (loss, acc)

    def epoch(carry):
        p, o, k, n, _, _ = carry
        k, k_epoch = jax.random.split(k)
        keys = jax.random.split(k_epoch, max_steps)
        if epoch_steps == "capacity":
            (p, o), (loss, acc) = jax.lax.scan(sgd_step, (p, o), keys)
            return p, o, k, n + 1, jnp.mean(loss), jnp.mean(acc)

        def body(i, c):
            p, o, loss_sum, acc_sum = c
            (p, o), (loss, acc) = sgd_step((p, o), keys[i])
            return p, o, loss_sum + loss, acc_sum + acc

        zero = jnp.zeros(())
        p, o, loss_sum, acc_sum = jax.lax.fori_loop(0, n_steps, body, (p, o, zero, zero))
        return p, o, k, n + 1, loss_sum / n_steps, acc_sum / n_steps

    def keep_going(carry):
        *_, n, _, acc = carry
        return (n < max_epochs) & (acc < target_accuracy)

    init = (params, opt_state, key, jnp.zeros((), jnp.int32), jnp.zeros(()), jnp.zeros(()))
    params, opt_state, _, n, loss, acc = jax.lax.while_loop(keep_going, epoch, init)
    return params, opt_state, {"pref/bt_loss": loss, "pref/bt_accuracy": acc, "pref/bt_epochs": n}
