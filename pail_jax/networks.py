"""Network factories: each ``make_*`` returns an ``(init, apply)`` pair of pure functions.

Shapes: ``obs [..., O]``, ``action [..., A]``. The reward ensemble stacks its members on a
leading axis and vmaps ``apply`` over it, so one call scores a batch under every member.
"""

from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jnp

from pail_jax.losses.bc import tanh_gaussian_log_prob_pre_tanh

Params = Any

LOG_STD_MIN = -5.0
LOG_STD_MAX = 2.0


class Network(NamedTuple):
    """A pure network: ``init(key) -> params`` and ``apply(params, *inputs) -> outputs``."""

    init: Callable[..., Params]
    apply: Callable[..., Any]


class EnsembleNetwork(NamedTuple):
    """A stacked ensemble: ``apply`` scores one input under every member; ``apply_each`` scores
    member ``i``'s own input ``[N, ...]`` under member ``i``."""

    init: Callable[..., Params]
    apply: Callable[..., Any]
    apply_each: Callable[..., Any]


class MLP(nn.Module):
    """Dense layers with an activation between them; no activation on the output."""

    hidden: Sequence[int]
    out: int
    activation: Callable[[jax.Array], jax.Array] = nn.relu

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        for h in self.hidden:
            x = self.activation(nn.Dense(h)(x))
        return nn.Dense(self.out)(x)


OBS_CLIP = 5.0  # normalised observations are clipped to [-OBS_CLIP, OBS_CLIP]
OBS_VAR_EPS = 1e-6


def init_obs_stats(obs_size: int) -> dict[str, jax.Array]:
    """Running observation statistics before any observation: mean 0, variance 1, count 0
    (normalising with them is the identity)."""
    return {
        "mean": jnp.zeros((obs_size,), jnp.float32),
        "var": jnp.ones((obs_size,), jnp.float32),
        "count": jnp.zeros((), jnp.float32),
    }


def update_obs_stats(
    stats: dict[str, jax.Array], obs: jax.Array, mask: jax.Array | None = None
) -> dict[str, jax.Array]:
    """``stats`` with the observations ``obs [..., O]`` added (where ``mask [...]``, if given),
    by Chan et al.'s parallel update of the count, mean and (population) variance, so that
    adding a batch equals adding its rows one by one. The variance starts at 1 but carries no
    weight: after the first batch it is that batch's variance. A batch with no row (all of
    ``mask`` false) leaves ``stats`` as they were."""
    x = obs.reshape(-1, obs.shape[-1]).astype(jnp.float32)
    w = jnp.ones(x.shape[:1], jnp.float32) if mask is None else mask.reshape(-1).astype(jnp.float32)
    n_b = jnp.sum(w)
    mean_b = jnp.sum(w[:, None] * x, 0) / jnp.maximum(n_b, 1.0)
    m2_b = jnp.sum(w[:, None] * (x - mean_b) ** 2, 0)
    n_a, mean_a = stats["count"], stats["mean"]
    n = n_a + n_b
    delta = mean_b - mean_a
    mean = mean_a + delta * n_b / jnp.maximum(n, 1.0)
    m2 = stats["var"] * n_a + m2_b + delta**2 * n_a * n_b / jnp.maximum(n, 1.0)
    new = {"mean": mean, "var": m2 / jnp.maximum(n, 1.0), "count": n}
    # no row: the statistics unchanged, bit for bit
    return jax.tree_util.tree_map(lambda a, b: jnp.where(n_b > 0, a, b), new, stats)


def normalise_obs(stats: dict[str, jax.Array], obs: jax.Array) -> jax.Array:
    """``(obs - mean) / sqrt(var + eps)``, clipped to ``[-OBS_CLIP, OBS_CLIP]``; no gradient
    flows into the statistics (they are set by ``update_obs_stats``, not trained)."""
    stats = jax.lax.stop_gradient(stats)
    z = (obs - stats["mean"]) / jnp.sqrt(stats["var"] + OBS_VAR_EPS)
    return jnp.clip(z, -OBS_CLIP, OBS_CLIP)


def with_obs_stats(params: Params, stats: dict[str, jax.Array]) -> Params:
    """A normalising network's ``params`` (``{"net", "obs_stats"}``) with ``stats`` in."""
    return {**params, "obs_stats": stats}


def _normalising(init, apply, obs_size: int, obs_norm: bool) -> Network:
    """``(init, apply)`` as given, or (``obs_norm``) with params ``{"net": ..., "obs_stats":
    ...}`` whose ``apply`` normalises the observation (its first input) first."""
    if not obs_norm:
        return Network(init, apply)

    def init_n(key: jax.Array) -> Params:
        return {"net": init(key), "obs_stats": init_obs_stats(obs_size)}

    def apply_n(params: Params, obs: jax.Array, *rest):
        return apply(params["net"], normalise_obs(params["obs_stats"], obs), *rest)

    return Network(init_n, apply_n)


def make_actor(
    obs_size: int, action_size: int, hidden: Sequence[int], obs_norm: bool = False
) -> Network:
    """Tanh-Gaussian policy: ``apply(params, obs [..., O]) -> (mean, log_std)``, each ``[..., A]``.

    ``log_std`` is squashed into ``[LOG_STD_MIN, LOG_STD_MAX]`` with a tanh, as in SAC codebases.
    With ``obs_norm`` the params also hold running observation statistics and ``apply``
    normalises ``obs`` with them (``normalise_obs``; a snapshot of the actor carries them).
    """
    mlp = MLP(tuple(hidden), 2 * action_size)

    def init(key: jax.Array) -> Params:
        return mlp.init(key, jnp.zeros((1, obs_size)))

    def apply(params: Params, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        mean, raw = jnp.split(mlp.apply(params, obs), 2, axis=-1)
        log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (jnp.tanh(raw) + 1.0)
        return mean, log_std

    return _normalising(init, apply, obs_size, obs_norm)


def sample_tanh_gaussian(
    key: jax.Array, mean: jax.Array, log_std: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """Reparameterised ``a = tanh(mean + std * eps)`` and its log-probability ``[...]``."""
    u = mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)
    log_prob = tanh_gaussian_log_prob_pre_tanh(u, mean, log_std)
    return jnp.tanh(u), log_prob


def policy_action(
    actor: Network, params: Params, obs: jax.Array, key: jax.Array, stochastic: bool | jax.Array
) -> jax.Array:
    """The actor's action ``[..., A]`` for ``obs [..., O]``: a tanh-Gaussian sample (acting in
    training) or, with ``stochastic=False``, tanh of the mean (evaluation; ``key`` unused).

    ``stochastic`` may also be a boolean array of shape ``obs.shape[:-1]`` (or a scalar array):
    sampled where true, tanh of the mean elsewhere."""
    mean, log_std = actor.apply(params, obs)
    if stochastic is False:
        return jnp.tanh(mean)
    sampled = sample_tanh_gaussian(key, mean, log_std)[0]
    if stochastic is True:
        return sampled
    return jnp.where(jnp.asarray(stochastic)[..., None], sampled, jnp.tanh(mean))


def make_critic(
    obs_size: int,
    action_size: int,
    hidden: Sequence[int],
    obs_norm: bool = False,
    vmapped: bool = False,
) -> Network:
    """Twin Q-network: ``apply(params, obs [B, O], action [B, A]) -> (q1, q2)`` each ``[B]``
    (with ``obs_norm``, the observation normalised as in ``make_actor``).

    Two MLPs (``MLP_0``, ``MLP_1``), as SAC codebases and brax write them; with ``vmapped`` one
    MLP vmapped over the pair, its params stacked on a leading axis of 2 (``twin_params``
    converts), so that each layer of both is one batched matrix product (a speed lever,
    ``TrainConfig.critic_vmap``): the same function of the params, another draw at init."""

    class Twin(nn.Module):
        @nn.compact
        def __call__(self, obs, action):
            x = jnp.concatenate([obs, action], axis=-1)
            if vmapped:
                pair = nn.vmap(
                    MLP,
                    variable_axes={"params": 0},
                    split_rngs={"params": True},
                    in_axes=None,
                    axis_size=2,
                )(tuple(hidden), 1)
                q = pair(x)[..., 0]  # [2, B]
                return q[0], q[1]
            q1 = MLP(tuple(hidden), 1)(x)[..., 0]
            q2 = MLP(tuple(hidden), 1)(x)[..., 0]
            return q1, q2

    twin = Twin()

    def init(key: jax.Array) -> Params:
        return twin.init(key, jnp.zeros((1, obs_size)), jnp.zeros((1, action_size)))

    return _normalising(init, twin.apply, obs_size, obs_norm)


def twin_params(params: Params) -> Params:
    """Two-MLP critic params (``make_critic``'s ``{"params": {"MLP_0": ..., "MLP_1": ...}}``)
    as the vmapped critic's (``vmapped=True``: one ``VmapMLP_0`` whose leaves are stacked
    ``[2, ...]``), so that both compute the same Q-values; with ``obs_norm``'s statistics
    beside them, those are kept."""
    if "net" in params:
        return {**params, "net": twin_params(params["net"])}
    inner = params["params"]
    stacked = jax.tree_util.tree_map(lambda a, b: jnp.stack([a, b]), inner["MLP_0"], inner["MLP_1"])
    return {"params": {"VmapMLP_0": stacked}}


DISC_OUTPUTS = ("tanh", "sigmoid", "linear", "clip")


def make_discriminator(
    obs_size: int,
    action_size: int,
    hidden: Sequence[int],
    *,
    state_only: bool = False,
    reward_bound: float = 1.0,
    output: str = "tanh",
) -> Network:
    """Discriminator reward ``r_xi(s, a)`` (or ``r_xi(s)`` when ``state_only``), Eq. 7.

    ``apply(params, obs [..., O], action [..., A]) -> [...]``. The output is
    ``reward_bound * tanh(f(x))``: the bounded part of the regulariser psi, which keeps the linear
    maximum-causal-entropy objective from diverging; ``output="sigmoid"`` gives
    ``reward_bound * sigmoid(f(x))`` (SAIL's ``5 sigmoid(f)``), ``output="linear"`` the
    unbounded logit ``f(x)`` itself (the logistic discriminator of AILP; ``reward_bound`` unused)
    and ``output="clip"`` the logit clipped to ``[-reward_bound, reward_bound]`` (f-IRL's
    ``MLPReward``, the maximum-entropy IRL code PAIL's authors modified, at its
    ``clamp_magnitude`` of 10: linear inside the bounds, zero gradient beyond them).
    """
    if output not in DISC_OUTPUTS:
        raise ValueError(f"discriminator output must be one of {DISC_OUTPUTS}, got {output!r}")
    squash = {
        "tanh": lambda f: reward_bound * jnp.tanh(f),
        "sigmoid": lambda f: reward_bound * jax.nn.sigmoid(f),
        "linear": lambda f: f,
        "clip": lambda f: jnp.clip(f, -reward_bound, reward_bound),
    }[output]
    mlp = MLP(tuple(hidden), 1)
    in_size = obs_size if state_only else obs_size + action_size

    def init(key: jax.Array) -> Params:
        return mlp.init(key, jnp.zeros((1, in_size)))

    def apply(params: Params, obs: jax.Array, action: jax.Array) -> jax.Array:
        x = obs if state_only else jnp.concatenate([obs, action], axis=-1)
        return squash(mlp.apply(params, x)[..., 0])

    return Network(init, apply)


class AIRLNetwork(NamedTuple):
    """AIRL's state-only discriminator: ``apply(params, obs, action) -> g(s)`` (the reward,
    ``action`` unused) and ``potential(params, obs) -> h(s)`` (the shaping term)."""

    init: Callable[..., Params]
    apply: Callable[..., Any]
    potential: Callable[..., Any]


def make_airl_discriminator(obs_size: int, hidden: Sequence[int]) -> AIRLNetwork:
    """AIRL's ``g(s)`` and ``h(s)``, two MLPs of ``hidden`` ReLU layers on the observation
    (SSRR's state-only AIRL); ``[..., O] -> [...]`` each, unbounded (the logistic loss)."""
    g, h = MLP(tuple(hidden), 1), MLP(tuple(hidden), 1)

    def init(key: jax.Array) -> Params:
        k_g, k_h = jax.random.split(key)
        x = jnp.zeros((1, obs_size))
        return {"g": g.init(k_g, x), "h": h.init(k_h, x)}

    def apply(params: Params, obs: jax.Array, action: jax.Array) -> jax.Array:
        return g.apply(params["g"], obs)[..., 0]

    def potential(params: Params, obs: jax.Array) -> jax.Array:
        return h.apply(params["h"], obs)[..., 0]

    return AIRLNetwork(init, apply, potential)


ACTIVATIONS: dict[str, Callable[[jax.Array], jax.Array]] = {
    "tanh": nn.tanh,
    "relu": nn.relu,
    "leaky_relu": nn.leaky_relu,  # slope 0.01, as torch's nn.LeakyReLU() in BPref
    "linear": lambda x: x,
}


def make_reward_ensemble(
    obs_size: int,
    action_size: int,
    hidden: Sequence[int],
    *,
    n_members: int,
    hidden_activation: str = "tanh",
    output_activation: str = "linear",
    state_only: bool = False,
) -> EnsembleNetwork:
    """Bradley-Terry preference reward ensemble ``{r^p_phi_i}`` (Table 7: 3 members, 3x256).

    ``hidden_activation`` between the layers and ``output_activation`` on the per-step reward
    (``ACTIVATIONS``). BPref's reward model, the paper's reward code, is ``leaky_relu`` hidden
    layers with a ``tanh`` output (its ``activation='tanh'`` is the output's; Table 7's "tanh"),
    so each step's reward lies in (-1, 1). ``init(key)`` returns params stacked on a leading
    ``[N]`` axis.
    ``apply(params, obs [..., O], action [..., A]) -> [N, ...]``: every member's reward.
    ``apply_each(params, obs [N, ..., O], action [N, ..., A]) -> [N, ...]``.
    The preference reward of the paper is the mean over members. ``state_only``: each member
    scores the observation alone (``action`` is ignored; SSRR's ``r(s)``).
    """
    for name in (hidden_activation, output_activation):
        if name not in ACTIVATIONS:
            raise ValueError(f"unknown activation {name!r}; valid: {', '.join(ACTIVATIONS)}")
    mlp = MLP(tuple(hidden), 1, activation=ACTIVATIONS[hidden_activation])
    out_fn = ACTIVATIONS[output_activation]

    in_size = obs_size if state_only else obs_size + action_size

    def init_one(key: jax.Array) -> Params:
        return mlp.init(key, jnp.zeros((1, in_size)))

    def init(key: jax.Array) -> Params:
        return jax.vmap(init_one)(jax.random.split(key, n_members))

    def apply_one(params: Params, obs: jax.Array, action: jax.Array) -> jax.Array:
        x = obs if state_only else jnp.concatenate([obs, action], axis=-1)
        return out_fn(mlp.apply(params, x)[..., 0])

    def apply(params: Params, obs: jax.Array, action: jax.Array) -> jax.Array:
        return jax.vmap(apply_one, in_axes=(0, None, None))(params, obs, action)

    def apply_each(params: Params, obs: jax.Array, action: jax.Array) -> jax.Array:
        return jax.vmap(apply_one)(params, obs, action)

    return EnsembleNetwork(init, apply, apply_each)
