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
    # an argument with a space stays one argument when the line is run again
    line = command_line("experiments.hlo_census", ["--bench-args", "--seeds 1 --no-eval"])
    assert line == "python -m experiments.hlo_census --bench-args '--seeds 1 --no-eval'"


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


def test_wandb_writer_logs_eval_points_at_their_steps(monkeypatch):
    """``evalpoints/*`` (``[S, K]``): each point at its env step, before the chunk's scalars."""
    import types

    import numpy as np

    from pail_jax.metrics import WandbWriter

    logged = []
    run = types.SimpleNamespace(log=lambda row, step: logged.append((step, row)), finish=None)
    monkeypatch.setitem(sys.modules, "wandb", types.SimpleNamespace(init=lambda **kw: run))
    w = WandbWriter("proj", "hopper/pail", {}, [0, 3])
    w.write_chunk({
        "env_steps": np.array([200, 200]),
        "eval/return": np.array([2.0, 4.0]),
        "evalpoints/return": np.array([[1.0, 2.0], [3.0, 4.0]]),
        "evalpoints/env_steps": np.array([[100, 200], [100, 200]]),
    })  # fmt: skip
    assert logged == [
        (100, {"seed0/evalpoints/return": 1.0, "seed3/evalpoints/return": 3.0}),
        (200, {"seed0/evalpoints/return": 2.0, "seed3/evalpoints/return": 4.0}),
        (200, {"seed0/eval/return": 2.0, "seed3/eval/return": 4.0}),
    ]


def test_the_stamp_records_xla_flags_and_notes_a_change(tmp_path, monkeypatch, capsys):
    """Each ``timing.jsonl`` row's stamp carries ``XLA_FLAGS``; a call whose flags differ from
    the last invocation's (``--deterministic`` on one only) says so on stderr, once."""
    import json

    from pail_jax import metrics
    from pail_jax.metrics import invocation_stamp

    monkeypatch.setattr(metrics, "hardware", lambda: "h")  # no backend under made-up flags
    timing = tmp_path / "timing.jsonl"
    monkeypatch.setenv("XLA_FLAGS", "--a=1")
    first = invocation_stamp(timing, "experiments.run", [])
    assert first["invocation"] == 1 and first["xla_flags"] == "--a=1"
    assert capsys.readouterr().err == ""
    timing.write_text(json.dumps(first) + "\n")
    assert invocation_stamp(timing, "experiments.run", [])["invocation"] == 2
    assert capsys.readouterr().err == ""  # the same flags
    monkeypatch.setenv("XLA_FLAGS", "--a=1 --xla_gpu_deterministic_ops=true")
    assert invocation_stamp(timing, "experiments.run", [])["invocation"] == 2
    assert "differ from invocation 1's '--a=1'" in capsys.readouterr().err
    timing.write_text(json.dumps({k: v for k, v in first.items() if k != "xla_flags"}) + "\n")
    invocation_stamp(timing, "experiments.run", [])  # a row from before the field: no note
    assert capsys.readouterr().err == ""
