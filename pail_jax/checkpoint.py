"""Orbax checkpoints of the whole train state (every network, optimizer state, buffer, the
demonstration store and its weights, the preference buffer, env state, counters and keys).

A checkpoint is written to a temporary directory and renamed when complete (orbax's atomic
commit), so a crash mid-write leaves the previous one usable. ``restore_latest`` walks back from
the newest step and skips any checkpoint that fails to restore (truncated or corrupt files).
"""

import pathlib
from collections.abc import Callable, Sequence
from typing import Any

import jax
import orbax.checkpoint as ocp


class Checkpointer:
    """Keep the last ``keep`` checkpoints of a run under ``directory``; steps are chunk counts."""

    def __init__(self, directory: str | pathlib.Path, *, keep: int = 3):
        if keep < 1:
            raise ValueError(f"keep must be at least 1, got {keep}")
        self.directory = pathlib.Path(directory).absolute()
        self.manager = ocp.CheckpointManager(
            self.directory,
            options=ocp.CheckpointManagerOptions(max_to_keep=keep, create=True),
        )

    def save(self, step: int, state: Any) -> None:
        """Write ``state`` as checkpoint ``step`` and wait until it is committed on disk.
        Raises ``RuntimeError`` if orbax did not write it (it skips a step that is not newer
        than the newest one there, e.g. another run's)."""
        self.manager.save(step, args=ocp.args.StandardSave(_fill_empty(state)))
        self.manager.wait_until_finished()
        if step not in self.manager.all_steps():
            raise RuntimeError(
                f"checkpoint {step} was not written under {self.directory} (it holds steps "
                f"{self.steps()}: another run's?)"
            )

    def steps(self) -> list[int]:
        return sorted(self.manager.all_steps())

    def restore_latest(
        self, like: Any, older: Sequence[tuple[Any, Callable[[Any], Any]]] = ()
    ) -> tuple[int, Any] | None:
        """``(step, state)`` of the newest checkpoint that restores, shaped like ``like``
        (a state or its ``jax.eval_shape``); ``None`` when there is none. ``older``: the
        layouts of earlier versions, each ``(like_then, upgrade)``, tried in turn where
        ``like`` fails; ``upgrade`` turns what restored into the state of today's layout."""
        layouts = [(like, lambda state: state), *older]
        for step in reversed(self.steps()):
            errors = []
            for shape, upgrade in layouts:
                abstract = jax.tree_util.tree_map(ocp.utils.to_shape_dtype_struct, shape)
                try:
                    args = ocp.args.StandardRestore(_fill_empty(abstract))
                    state = self.manager.restore(step, args=args)
                    state = jax.tree_util.tree_map(_unfill, state, abstract)
                except Exception as e:  # any failure means this layout does not fit
                    errors.append(e)
                    continue
                return step, upgrade(state)
            print(
                f"warning: checkpoint {self.directory / str(step)} is unreadable ({errors[0]}); "
                "trying the previous one"
            )
        return None

    def close(self) -> None:
        self.manager.close()


def _fill_empty(tree: Any) -> Any:
    """Orbax refuses zero-size arrays (MJX data has some, e.g. ``act`` of a model without
    activations): store a one-element stand-in, put back by ``_unfill`` on restore."""

    def fill(x):
        if x.size:
            return x
        if isinstance(x, jax.ShapeDtypeStruct):
            return jax.ShapeDtypeStruct((1,), x.dtype)
        return jax.numpy.zeros((1,), x.dtype)

    return jax.tree_util.tree_map(fill, tree)


def _unfill(restored: Any, abstract: Any) -> Any:
    return jax.numpy.zeros(abstract.shape, abstract.dtype) if not abstract.size else restored
