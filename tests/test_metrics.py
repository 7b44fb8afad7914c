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
