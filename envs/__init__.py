"""Task registry: ``envs.make(name)`` returns an object following ``envs.base.Env``."""

from collections.abc import Callable

from envs.base import Env, EnvState, StepOutput, VecEnv, VecEnvState
from envs.gridworld import GridWorld, GridWorldConfig


def _brax(name: str) -> Callable[[], Env]:
    def make_task() -> Env:
        from envs.mujoco import BraxTask

        return BraxTask(name)

    return make_task


def _dmc(name: str) -> Callable[[], Env]:
    def make_task() -> Env:
        from envs.dmc import DMCTask

        return DMCTask(name)

    return make_task


MUJOCO_TASKS = ("hopper", "walker2d", "halfcheetah", "ant", "humanoid")
DMC_TASKS = ("cheetah_run", "walker_walk", "quadruped_walk")

_REGISTRY: dict[str, Callable[[], Env]] = {
    "gridworld": GridWorld,
    **{name: _brax(name) for name in MUJOCO_TASKS},
    **{name: _dmc(name) for name in DMC_TASKS},
}


def names() -> list[str]:
    """Every registered task name."""
    return sorted(_REGISTRY)


def make(name: str) -> Env:
    """Build the task ``name``; an unknown name raises with the valid choices."""
    if name not in _REGISTRY:
        raise ValueError(f"unknown task {name!r}; valid tasks: {', '.join(names())}")
    return _REGISTRY[name]()


__all__ = [
    "DMC_TASKS",
    "MUJOCO_TASKS",
    "Env",
    "EnvState",
    "GridWorld",
    "GridWorldConfig",
    "StepOutput",
    "VecEnv",
    "VecEnvState",
    "make",
    "names",
]
