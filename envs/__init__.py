"""Task registry: ``envs.make(name)`` returns an object following ``envs.base.Env``."""

from collections.abc import Callable

from envs.base import Env, EnvState, StepOutput, VecEnv, VecEnvState
from envs.gridworld import GridWorld, GridWorldConfig
from pail_jax.tasks import DMC_TASKS, MUJOCO_TASKS


def _brax(name: str) -> Callable[..., Env]:
    def make_task(solver=None) -> Env:
        from envs.mujoco import BraxTask

        return BraxTask(name, solver=solver)

    return make_task


def _dmc(name: str) -> Callable[..., Env]:
    def make_task(solver=None) -> Env:
        from envs.dmc import DMCTask

        return DMCTask(name, solver=solver)

    return make_task


_REGISTRY: dict[str, Callable[..., Env]] = {
    "gridworld": GridWorld,
    **{name: _brax(name) for name in MUJOCO_TASKS},
    **{name: _dmc(name) for name in DMC_TASKS},
}


def names() -> list[str]:
    """Every registered task name."""
    return sorted(_REGISTRY)


def make(name: str, solver: str | None = None) -> Env:
    """Build the task ``name``; an unknown name raises with the valid choices.

    ``solver`` (MJX tasks only): ``"ITER:LS"`` caps the constraint solver's iterations and
    line-search iterations, ``"model"`` keeps the model's own; ``None`` is the task's default
    (``envs.mujoco.FAST_SOLVER`` / ``envs.dmc.FAST_SOLVER``).
    """
    if name not in _REGISTRY:
        raise ValueError(f"unknown task {name!r}; valid tasks: {', '.join(names())}")
    if solver is None:
        return _REGISTRY[name]()
    if name == "gridworld":
        raise ValueError("--solver applies to the MJX tasks only")
    from envs.mujoco import Solver

    if solver == "model":
        return _REGISTRY[name](Solver())
    it, sep, ls = solver.partition(":")
    if not (sep and it.isdigit() and ls.isdigit() and int(it) > 0 and int(ls) > 0):
        raise ValueError(f"--solver must be ITER:LS (positive integers) or 'model', got {solver!r}")
    return _REGISTRY[name](Solver(int(it), int(ls)))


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
