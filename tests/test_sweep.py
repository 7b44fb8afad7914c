"""``experiments.sweep``'s bad input (its runs: ``test_resume.py``, against a run there)."""

from experiments.sweep import main


def test_sweep_rejects_untraced_field(capsys):
    assert main(["--field", "n_envs", "--values", "1,2"]) == 2
    assert "not a traced hyperparameter" in capsys.readouterr().err


def test_sweep_needs_a_seed_per_value(capsys):
    assert main(["--field", "beta", "--values", "1,2", "--seeds", "0"]) == 2
    assert "one seed per value" in capsys.readouterr().err


def test_sweep_refuses_a_value_the_field_cannot_take(capsys):
    assert main(["--field", "beta", "--values", "1,0"]) == 2
    assert "beta must be > 0" in capsys.readouterr().err


def test_sweep_refuses_ssrr(capsys):
    assert main(["--field", "beta", "--values", "1", "--method", "ssrr"]) == 2
    assert "sweep airl instead" in capsys.readouterr().err
