"""The typed command line (``pail_jax.cli``): choices and defaults in ``--help``, errors for
values that do not parse, no jax before the arguments parse. Nothing here compiles."""

import json
import subprocess
import sys

import jax
import pytest

from pail_jax import cli
from pail_jax.algorithms.methods import METHOD_SPECS
from pail_jax.tasks import TASKS


def test_the_cli_module_imports_no_jax():
    """``--help`` is quick because parsing happens before jax, brax or MuJoCo import."""
    code = (
        "import sys, pail_jax.cli; "
        "print(sorted(m for m in ('jax', 'brax', 'mujoco', 'flax', 'envs') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_help_lists_choices_and_defaults(capsys):
    assert cli.main(["run", "--help"]) == 0
    out = capsys.readouterr().out
    for name in (*TASKS, *METHOD_SPECS, "oracle-host"):
        assert name in out
    assert "(default: 5)" in out and "--max-wall" in out and "FIELD=VALUE" in out
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in cli.COMMANDS)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["run", "--task", "hopperx"], "invalid choice 'hopperx'"),
        (["run", "--task", "gridworld", "--methods", "pail,x"], "valid methods: pail, mce_irl"),
        (["run", "--task", "gridworld", "--seeds", "two"], "--seeds"),
        (["run", "--task", "gridworld", "--max-wall", "soon"], "--max-wall"),
        (["run", "--task", "gridworld", "--labeller", "me"], "invalid choice 'me'"),
        (["run", "--task", "gridworld", "--colour", "red"], "--colour"),
        (["experts", "--task", "gridworld"], "invalid choice 'gridworld'"),
        (["sweep", "--field", "beta", "--values", "1,a"], "could not convert string to float"),
        (["sweep", "--field", "beta", "--values", "1,2", "--seeds", "0,x"], "--seeds"),
        (["demos", "--task", "gridworld", "--pool", "3.5"], "--pool"),
        (["train"], "train"),
    ],
)
def test_a_value_that_does_not_parse_is_an_error(argv, message, capsys):
    assert cli.main(argv) == 2
    err = " ".join(capsys.readouterr().err.split())  # the message box may wrap
    assert message in err and "Traceback" not in err


def test_parsed_values_are_typed():
    args = cli.parse(
        cli.RunArgs,
        [
            "--task",
            "hopper",
            "--methods",
            "pail,sac",
            "--set",
            "beta=3",
            "--set",
            "x=1",
            "--steps",
            "1000",
            "--resume",
        ],
        "t",
    )
    assert args.methods == ("pail", "sac") and args.set == ("beta=3", "x=1")
    assert (
        args.steps == 1000
        and args.control.resume
        and args.control.max_wall is None
        and args.seeds == 5
    )
    sweep = cli.parse(cli.SweepArgs, ["--field", "beta", "--values", "3,10", "--seeds", "0,1"], "t")
    assert sweep.values == (3.0, 10.0) and sweep.seeds == (0, 1)


def test_config_lists_the_preset_with_overrides(capsys):
    """``pail-jax config``: every ``--set`` field, the teacher's included, at the preset's
    value after the overrides; a bad override is the same one sentence as ``run``'s."""
    argv = ["config", "--task", "gridworld", "--set", "beta=3", "--set", "teacher.mistake_prob=0.1"]
    assert cli.main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    row = {ln.split()[0]: ln.split()[1] for ln in lines if ln.startswith("  ")}
    assert row["beta"] == "3.0" and row["teacher.mistake_prob"] == "0.1"
    assert row["task"] == "'gridworld'" and row["n_envs"] == json.dumps(10)
    assert cli.main(["config", "--task", "gridworld", "--set", "auto_alpha=ture"]) == 2
    assert "'ture' is not a bool" in capsys.readouterr().err


def test_commands_turn_on_the_persistent_compilation_cache(tmp_path):
    """A command keeps ``JAX_COMPILATION_CACHE_DIR`` where given (empty: no cache) and else
    caches under ``$XDG_CACHE_HOME/pail-jax/xla`` (or ``~/.cache``)."""
    env = {"XDG_CACHE_HOME": str(tmp_path)}
    assert cli.compile_cache(env) == str(tmp_path / "pail-jax" / "xla")
    assert env["JAX_COMPILATION_CACHE_DIR"] == str(tmp_path / "pail-jax" / "xla")
    assert cli.compile_cache({"JAX_COMPILATION_CACHE_DIR": ""}) == ""
    assert cli.compile_cache({"JAX_COMPILATION_CACHE_DIR": "/x", "XDG_CACHE_HOME": "/y"}) == "/x"
    assert cli.compile_cache({}).endswith("/.cache/pail-jax/xla")
    # python -m experiments.run imports jax first: the folder goes into jax's config then
    code = (
        "import os, sys, jax; os.environ.pop('JAX_COMPILATION_CACHE_DIR', None); "
        f"os.environ['XDG_CACHE_HOME'] = {str(tmp_path)!r}; from pail_jax import cli; "
        "cli.compile_cache(); print(jax.config.jax_compilation_cache_dir)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == str(tmp_path / "pail-jax" / "xla")


def test_deterministic_and_no_autotune_add_xlas_flags_before_the_backend_starts(
    monkeypatch, capsys
):
    """``--deterministic`` and ``--no-autotune`` (run, sweep, experts; table and ablations pass
    them on): XLA's ``--xla_gpu_deterministic_ops=true`` / ``--xla_gpu_autotune_level=0`` join
    ``XLA_FLAGS`` once each; after jax has started its backend (as here) each is refused in one
    sentence naming its option, status 2, as the flags would not be read; a fresh process with
    both computes on the CPU and records them in each timing row's stamp."""
    det, auto = cli.DETERMINISTIC_FLAG, cli.NO_AUTOTUNE_FLAG
    env = {"XLA_FLAGS": "--xla_cpu_a=1"}
    assert cli.xla_flag(det, env) == f"--xla_cpu_a=1 {det}"
    assert cli.xla_flag(det, env) == env["XLA_FLAGS"] == f"--xla_cpu_a=1 {det}"
    assert cli.xla_flag(auto, env) == f"--xla_cpu_a=1 {det} {auto}"
    assert cli.xla_flag(auto, {}) == auto
    table = cli.TableArgs(deterministic=True, no_autotune=True)
    assert cli.xla_options_argv(table) == ["--deterministic", "--no-autotune"]
    assert cli.xla_options_argv(cli.AblationsArgs(no_autotune=True)) == ["--no-autotune"]
    assert cli.xla_options_argv(cli.TableArgs()) == []
    code = (
        "import sys; from pail_jax import cli, metrics; "
        "assert cli._setup(cli.RunArgs(task='gridworld', "
        "control=cli.RunControl(deterministic=True, no_autotune=True))) is None; "
        "import jax.numpy as jnp; print(float(jnp.ones(3).sum())); "
        "print(metrics.invocation_stamp('/nonexistent', 'experiments.run', [])['xla_flags'])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    total, flags = out.stdout.split("\n")[:2]
    assert total == "3.0" and {det, auto} <= set(flags.split())
    jax.devices()
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_a=1")
    with pytest.raises(ValueError, match="--no-autotune must come before jax starts its backend"):
        cli.xla_flag(auto)
    assert cli.main(["run", "--task", "gridworld", "--deterministic"]) == 2
    assert f"set XLA_FLAGS={det}" in capsys.readouterr().err
    assert cli.main(["sweep", "--task", "gridworld", "--no-autotune"]) == 2
    assert f"--no-autotune must come before jax starts its backend: set XLA_FLAGS={auto}" in (
        capsys.readouterr().err
    )
