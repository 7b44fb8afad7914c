"""GridWorld of PAIL Appendix D.1, in pure JAX.

The agent moves in the square ``[-W/2, W/2] x [-H/2, H/2]`` towards a target drawn uniformly
(by area) from the disc of radius ``target_radius`` each episode, so a share
``1 - (r / target_radius)^2`` (21 % here) of the targets lie outside the circular boundary of
radius ``r``, at most ``target_radius - r`` beyond it. Leaving the circle costs ``-P * D_max``
per step; inside, the reward is ``D_max * B - ||p' - target||``. The best behaviour for an
outside target is to wait just inside the boundary's nearest point.

Definitions used by the metrics:
- *out*: the agent's position ``p'`` after a step has ``||p'|| > r``; an episode is "out" if any
  step is. The episode goes on (no termination), so every episode lasts ``episode_length``.
- *arrived*: ``||p' - target|| <= arrive_radius`` while inside the circle at some step. The
  arrival rate is taken over episodes whose target is inside the circle (``||target|| <= r``).
"""

import dataclasses
import math

import flax.struct
import jax
import jax.numpy as jnp

from envs.base import EnvState


@dataclasses.dataclass(frozen=True)
class GridWorldConfig:
    """Constants of D.1 (our choices; the paper does not give its values)."""

    width: float = 2.0  # W
    height: float = 2.0  # H
    radius: float = 0.8  # r, the circular boundary
    penalty: float = 1.0  # P
    baseline: float = 1.0  # B
    max_step: float = 0.05  # Delta_max, per axis
    episode_length: int = 100  # every episode is exactly this long (segments of 100 fit)
    start_radius: float = 0.2  # the agent starts uniformly in this disc around the origin
    target_radius: float = 0.9  # targets are uniform in this disc (inside the square)
    arrive_radius: float = 0.15

    @property
    def d_max(self) -> float:
        """Largest distance inside the rectangle (its diagonal)."""
        return math.hypot(self.width, self.height)


def _uniform_disc(key: jax.Array, radius: float) -> jax.Array:
    """A point uniform (by area) in the disc of ``radius`` around the origin, ``[2]``."""
    k_r, k_a = jax.random.split(key)
    rad = radius * jnp.sqrt(jax.random.uniform(k_r))
    ang = 2 * jnp.pi * jax.random.uniform(k_a)
    return rad * jnp.array([jnp.cos(ang), jnp.sin(ang)])


@flax.struct.dataclass
class GridWorldInternal:
    pos: jax.Array  # [2]
    target: jax.Array  # [2]


class GridWorld:
    """Observation ``(x, y, x_target, y_target)``; action ``(dx, dy)`` in ``[-1, 1]^2``, scaled by
    ``max_step`` (clipped first)."""

    name = "gridworld"
    obs_size = 4
    action_size = 2
    reset_pool = 0  # resets are cheap: a fresh one for every finished episode

    def __init__(self, config: GridWorldConfig | None = None):
        self.config = config or GridWorldConfig()
        self.episode_length = self.config.episode_length

    def _state(self, pos, target, reward, t, metrics) -> EnvState:
        c = self.config
        obs = jnp.concatenate([pos, target])
        truncated = (t >= c.episode_length).astype(jnp.float32)
        return EnvState(
            obs=obs,
            reward=reward,
            terminated=jnp.zeros((), jnp.float32),
            truncated=truncated,
            t=t,
            metrics=metrics,
            internal=GridWorldInternal(pos, target),
        )

    def reset(self, key: jax.Array) -> EnvState:
        c = self.config
        k_pos, k_target = jax.random.split(key)
        pos = _uniform_disc(k_pos, c.start_radius)
        half = jnp.array([c.width / 2, c.height / 2])
        target = jnp.clip(_uniform_disc(k_target, c.target_radius), -half, half)
        metrics = self._metrics(pos, target)
        return self._state(pos, target, jnp.zeros(()), jnp.zeros((), jnp.int32), metrics)

    def outside(self, pos: jax.Array) -> jax.Array:
        """``||pos|| > r`` for positions ``[..., 2]``: the step counts as *out*."""
        return jnp.linalg.norm(pos, axis=-1) > self.config.radius

    def _metrics(self, pos: jax.Array, target: jax.Array) -> dict[str, jax.Array]:
        c = self.config
        inside = ~self.outside(pos)
        dist = jnp.linalg.norm(pos - target)
        return {
            "arrived": (inside & (dist <= c.arrive_radius)).astype(jnp.float32),
            "out": (~inside).astype(jnp.float32),
            "target_inside": (jnp.linalg.norm(target) <= c.radius).astype(jnp.float32),
        }

    def reward(self, pos: jax.Array, target: jax.Array) -> jax.Array:
        """Oracle reward of D.1 at the post-step position ``pos`` (``[..., 2]``)."""
        c = self.config
        inside = jnp.linalg.norm(pos, axis=-1) <= c.radius
        dist = jnp.linalg.norm(pos - target, axis=-1)
        return jnp.where(inside, c.d_max * c.baseline - dist, -c.penalty * c.d_max)

    def step(self, state: EnvState, action: jax.Array) -> EnvState:
        c = self.config
        pos, target = state.internal.pos, state.internal.target
        delta = c.max_step * jnp.clip(action, -1.0, 1.0)
        half = jnp.array([c.width / 2, c.height / 2])
        new_pos = jnp.clip(pos + delta, -half, half)
        reward = self.reward(new_pos, target)
        return self._state(new_pos, target, reward, state.t + 1, self._metrics(new_pos, target))

    def episode_metrics(
        self, metrics: dict[str, jax.Array], rewards: jax.Array, mask: jax.Array
    ) -> dict[str, jax.Array]:
        """Arrival rate (over inside targets), out rate and mean oracle return of ``[E, T]``.

        Also where the outs come from: ``out_rate_target_outside`` (the share of all episodes
        that are out *and* have their target outside the circle; the rest of ``out_rate`` had an
        inside target) and ``out_steps`` (mean steps outside per out episode; 0 if none)."""
        arrived = jnp.max(metrics["arrived"] * mask, axis=1)
        steps_out = jnp.sum(metrics["out"] * mask, axis=1)
        out = (steps_out > 0).astype(jnp.float32)
        inside = metrics["target_inside"][:, 0]
        return {
            "arrival_rate": jnp.sum(arrived * inside) / jnp.maximum(jnp.sum(inside), 1.0),
            "out_rate": jnp.mean(out),
            "out_rate_target_outside": jnp.mean(out * (1.0 - inside)),
            "out_steps": jnp.sum(steps_out) / jnp.maximum(jnp.sum(out), 1.0),
            "return": jnp.mean(jnp.sum(rewards * mask, axis=1)),
        }
