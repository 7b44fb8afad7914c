"""MuJoCo locomotion tasks (hopper, walker2d, halfcheetah, ant, humanoid) on brax's MJX backend.

Each task wraps ``brax.envs.get_environment(name, backend="mjx")`` in the ``Env`` protocol:
brax's ``done`` (the task's own unhealthy termination) becomes ``terminated``, and our 1000-step
time limit becomes ``truncated`` (never both). The oracle reward is brax's reward (forward
velocity + healthy bonus - control cost, as in Gym's v2-v4 tasks).

Solver settings. brax's defaults for hopper/walker2d/halfcheetah keep MuJoCo's Newton solver
with 4 iterations and 50 line-search iterations; on the GPU the solver's while loops dominate the
step (measured on an H200, 2026-12-13: hopper 8.8 ms -> 1.1 ms per batched step at 1 / 4). The
``fast_solver`` table below is what our tasks use; ``tests/test_envs.py`` and
``experiments/solver_check.py`` measure how much the return of a fixed policy changes.
"""

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp

from envs.base import EnvState

EPISODE_LENGTH = 1000

# brax env name of each task.
BRAX_NAMES = {
    "hopper": "hopper",
    "walker2d": "walker2d",
    "halfcheetah": "halfcheetah",
    "ant": "ant",
    "humanoid": "humanoid",
}


@dataclasses.dataclass(frozen=True)
class Solver:
    """MuJoCo constraint-solver iteration caps (``None`` keeps the model's own value)."""

    iterations: int | None = None
    ls_iterations: int | None = None


# ant and humanoid already use (1, 4) in brax's own mjx setup (kept as the task's own). hopper
# uses (2, 8): with a fixed BC policy over 64 episodes the mean return changed by -0.68 % against
# brax's default (4, 50), while (1, 4) changed it by -12.6 % (experiments/solver_check.py,
# bench/solver_check.jsonl). halfcheetah uses (3, 12): with an expert snapshot (return ~5170)
# over 64 episodes, (3, 12) changed the mean return by +0.32 %, (4, 16) by -0.06 % and (2, 8) by
# -2.5 % (fails); at (1, 4) random actions diverged to NaN. walker2d uses (3, 12): with its
# expert snapshot (return ~3540) over 32 episodes, (3, 12) changed the mean return by +0.03 % and
# (2, 8) by -4.2 % (fails); its 1.32e6-step expert was trained at brax's (4, 50).
FAST_SOLVER = {
    "hopper": Solver(2, 8),
    "walker2d": Solver(3, 12),
    "halfcheetah": Solver(3, 12),
    "ant": Solver(),
    "humanoid": Solver(),
}


class BraxTask:
    """A brax MJX locomotion task behind the ``Env`` protocol.

    Observation ``[O]`` is brax's (positions without the x coordinate, clipped velocities, ...);
    action ``[A]`` in ``[-1, 1]`` goes to the actuators unchanged (their ctrlrange is [-1, 1]).
    """

    reset_pool = 256

    def __init__(
        self,
        name: str,
        solver: Solver | None = None,
        episode_length: int = EPISODE_LENGTH,
        **brax_kwargs: Any,
    ):
        from brax import envs as brax_envs

        if name not in BRAX_NAMES:
            raise ValueError(f"unknown brax task {name!r}; valid: {', '.join(BRAX_NAMES)}")
        env = brax_envs.get_environment(BRAX_NAMES[name], backend="mjx", **brax_kwargs)
        solver = FAST_SOLVER[name] if solver is None else solver
        updates = {}
        if solver.iterations is not None:
            updates["opt.iterations"] = solver.iterations
        if solver.ls_iterations is not None:
            updates["opt.ls_iterations"] = solver.ls_iterations
        if updates:
            env.sys = env.sys.tree_replace(updates)
        self._env = env
        self.name = name
        self.solver = Solver(int(env.sys.opt.iterations), int(env.sys.opt.ls_iterations))
        self.episode_length = episode_length
        # brax's ``observation_size`` compiles ``reset``; tracing its shape is enough.
        self.obs_size = int(jax.eval_shape(env.reset, jax.random.PRNGKey(0)).obs.shape[-1])
        self.action_size = int(env.action_size)
        self.dt = float(env.dt)

    @property
    def mj_model(self):
        """The task's ``mujoco.MjModel`` (at this task's solver settings), for rendering."""
        return self._env.sys.mj_model

    def _wrap(self, bstate, t, terminated) -> EnvState:
        limit = (t >= self.episode_length).astype(jnp.float32)
        return EnvState(
            obs=bstate.obs.astype(jnp.float32),
            reward=bstate.reward.astype(jnp.float32),
            terminated=terminated,
            truncated=limit * (1.0 - terminated),
            t=t,
            metrics={},
            internal=bstate,
        )

    def reset(self, key: jax.Array) -> EnvState:
        bstate = self._env.reset(key)
        zero = jnp.zeros((), jnp.float32)
        return self._wrap(bstate, jnp.zeros((), jnp.int32), zero)

    def step(self, state: EnvState, action: jax.Array) -> EnvState:
        bstate = self._env.step(state.internal, jnp.clip(action, -1.0, 1.0))
        # with terminate_when_unhealthy=False brax's done is the Python float 0.0
        bstate = bstate.replace(done=jnp.asarray(bstate.done, jnp.float32))
        return self._wrap(bstate, state.t + 1, bstate.done)

    def episode_metrics(
        self, metrics: dict[str, jax.Array], rewards: jax.Array, mask: jax.Array
    ) -> dict[str, jax.Array]:
        """Mean return and length of ``[E, T]`` evaluation episodes."""
        return episode_returns(rewards, mask)


def episode_returns(rewards: jax.Array, mask: jax.Array) -> dict[str, jax.Array]:
    """``return`` (mean over episodes of the masked sum), its min/max, and mean ``length``."""
    ret = jnp.sum(rewards * mask, axis=1)
    return {
        "return": jnp.mean(ret),
        "return_min": jnp.min(ret),
        "return_max": jnp.max(ret),
        "length": jnp.mean(jnp.sum(mask, axis=1)),
    }
