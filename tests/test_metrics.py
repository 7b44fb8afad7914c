"""Host-side record helpers."""

import sys

from pail_jax.metrics import command_line


def test_command_line_records_the_cli_arguments(monkeypatch):
    monkeypatch.setattr(sys, "argv", ["solver_check.py", "--task", "quadruped_walk"])
    assert command_line("experiments.solver_check", None) == (
        "python -m experiments.solver_check --task quadruped_walk"
    )
    assert (
        command_line("experiments.run", ["--seeds", "2"]) == "python -m experiments.run --seeds 2"
    )
    assert command_line("experiments.run", []) == "python -m experiments.run"


def test_wandb_writer_logs_each_seed_under_its_prefix(monkeypatch):
    import types

    import numpy as np
    import pytest

    from pail_jax.metrics import WandbWriter

    logged, runs = [], []

    class Run:
        def log(self, row, step):
            logged.append((step, row))

        def finish(self):
            runs.append("finished")

    fake = types.SimpleNamespace(init=lambda **kw: runs.append(kw) or Run())
    monkeypatch.setitem(sys.modules, "wandb", fake)
    w = WandbWriter("proj", "gridworld/pail", {"beta": 5.0}, [0, 3])
    w.write_chunk({"env_steps": np.array([500, 500]), "eval/return": np.array([1.0, 2.0])})
    w.close()
    assert runs[0] == {"project": "proj", "name": "gridworld/pail", "config": {"beta": 5.0},
                       "reinit": True}  # fmt: skip
    assert logged == [(500, {"seed0/eval/return": 1.0, "seed3/eval/return": 2.0})]
    assert runs[-1] == "finished"
    monkeypatch.setitem(sys.modules, "wandb", None)  # not installed: import fails
    with pytest.raises(ValueError, match="pip install wandb"):
        WandbWriter("proj", "x", {}, [0])
