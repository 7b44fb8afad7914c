"""Task registry: ``envs.make(name)`` returns an object following ``envs.base.Env``."""

from collections.abc import Callable

from envs.base import Env, EnvState, StepOutput, VecEnv, VecEnvState
from envs.gridworld import GridWorld, GridWorldConfig

_REGISTRY: dict[str, Callable[[], Env]] = {
    "gridworld": GridWorld,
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
