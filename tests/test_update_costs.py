"""experiments.update_costs: XLA's cost of one update against the matrix products it must do."""

import dataclasses
import json

import pytest

from experiments import update_costs
from pail_jax.presets import locomotion_preset


def test_a_discriminator_update_costs_its_products_and_lanes_scale_it():
    # hopper's obs 11 and action 3 through a small discriminator, no penalty: the forward pass
    # is 2 * (14*64 + 64*64 + 64) flops a row over the agent's and demonstrations' rows, the
    # backward about twice that (weight gradients, and input gradients past the first layer)
    preset, hp = locomotion_preset("hopper", "pail", "M")
    cfg = dataclasses.replace(
        preset,
        disc_batch=256,
        disc_hidden=(64, 64),
        disc_grad_penalty=0.0,
    )
    one = update_costs.measure("disc", cfg, hp, 11, 3, lanes=1, updates=2, repeats=1)
    forward = 2 * (14 * 64 + 64 * 64 + 64) * 2 * 256
    products = 3 * forward - 2 * 2 * 256 * 14 * 64  # no gradient into the inputs
    assert products <= one["flops_per_update"] <= 1.15 * products
    assert one["bytes_per_update"] > 0 and one["s_per_update_best"] > 0
    two = update_costs.measure("disc", cfg, hp, 11, 3, lanes=2, updates=1, repeats=1)
    assert two["flops_per_update"] == pytest.approx(2 * one["flops_per_update"], rel=0.01)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--kinds", "disc,bt"], "unknown kinds ['bt']"),
        (["--lanes", "0"], "must be >= 1"),
        (["--set", "colour=red"], "unknown field 'colour'"),
        (["--task", "chess"], "unknown task 'chess'"),
    ],
)
def test_update_costs_refuses_bad_arguments_before_compiling(argv, message, capsys):
    assert update_costs.main(argv) == 2
    assert message in capsys.readouterr().err


def test_update_costs_appends_a_row_with_its_settings_and_flags(tmp_path, monkeypatch, capsys):
    # a row names what it measured: the --set switches, the XLA_FLAGS of its process (a flag
    # lever is compared across processes) and the batch; tiny sizes keep the compile short
    monkeypatch.setenv("XLA_FLAGS", "--xla_dump_to=/nowhere")  # read, never applied here
    out = tmp_path / "costs.jsonl"
    sets = ["disc_batch=16", "disc_hidden=8", "disc_grad_penalty=0"]
    argv = ["--kinds", "disc", "--lanes", "1", "--updates", "1", "--repeats", "1"]
    argv += [a for s in sets for a in ("--set", s)] + ["--out", str(out)]
    assert update_costs.main(argv) == 0
    (row,) = [json.loads(line) for line in out.read_text().splitlines()]
    assert row["xla_flags"] == "--xla_dump_to=/nowhere"
    assert row["set"] == sets and row["batch"] == 16 and row["disc_hidden"] == [8]
    assert row["kind"] == "disc" and row["lanes"] == 1 and row["flops_per_update"] > 0
    # the module's own kernels: at least the two layers' products and their gradients
    assert row["kernels_per_update"] >= 4 and row["kernel_bytes_per_update"] > 0
    assert sum(row["kernel_bytes_by_kind"].values()) == row["kernel_bytes_per_update"]
    assert "| disc | 1 |" in capsys.readouterr().out
