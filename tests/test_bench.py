"""The benchmark's bookkeeping (no compile): variant configs and the phase split."""

import pytest

from experiments.bench import phase_split, variant_config, warm_chunks
from pail_jax.presets import locomotion_preset


@pytest.mark.parametrize("variant", ["env", "sac", "disc", "full"])
def test_variant_config_is_valid_and_warms_up_before_timing(variant):
    preset, _ = locomotion_preset("hopper", "pail", "M")
    cfg = variant_config(preset, variant, iterations=100, chunks=2)
    cfg.validate()
    method = {"env": "sac", "sac": "sac", "disc": "mce_irl", "full": "pail"}[variant]
    assert cfg.method == method
    assert (cfg.n_policy_updates == 0) == (variant == "env")
    assert cfg.n_disc_updates == preset.n_disc_updates
    # one augmentation per chunk; warm-up (5000 steps = 157 iterations) fills 2 chunks of 100
    assert cfg.aug_every_env_steps == cfg.n_envs * 100
    assert warm_chunks(cfg) == 2
    assert cfg.warmup_env_steps <= warm_chunks(cfg) * cfg.n_envs * 100
    assert cfg.n_iterations == 100 * (2 + 2 + 1)
    assert cfg.eval_points == 1  # as every row before --eval-points, whatever the preset's
    assert preset.eval_points == 5  # every 2e4 env steps of the 1e5-step chunk
    assert variant_config(preset, variant, 100, 2, eval_points=0).eval_points == 0


def test_phase_split_differences_and_amortised_reward_model():
    preset, _ = locomotion_preset("hopper", "pail", "M")
    steps = 3200
    rows = {
        v: {"seeds": 5, "env_steps_per_chunk": steps, "steady_s_per_chunk": t}
        for v, t in {"env": 1.0, "sac": 3.0, "disc": 7.0, "full": 9.0}.items()
    }
    split = phase_split(rows, preset)
    per = 1e5 / steps
    s = split["s_per_1e5_env_steps"]
    assert s["env"] == pytest.approx(1.0 * per, abs=1e-3)
    assert s["sac"] == pytest.approx(2.0 * per, abs=1e-3)
    assert s["disc"] == pytest.approx(4.0 * per, abs=1e-3)
    # 2 s per round, one round per 1e5 env steps in the preset
    assert s["reward_model_round_s"] == pytest.approx(2.0)
    assert s["reward_model"] == pytest.approx(2.0)
    total = 7.0 * per + 2.0
    assert split["preset_env_steps_per_s_per_seed"] == pytest.approx(1e5 / total, abs=0.1)
    assert split["preset_env_steps_per_s_total"] == pytest.approx(5e5 / total, abs=0.5)
    assert sum(split["fraction"].values()) == pytest.approx(1.0, abs=2e-3)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--task", "chess"], "unknown task 'chess'"),
        (["--modes", "cold,hot"], "unknown modes ['hot']"),
        (["--seeds", "0"], "--seeds must be >= 1"),
    ],
)
def test_compile_bench_refuses_bad_arguments_before_compiling(argv, message, capsys):
    from experiments import bench_compile

    assert bench_compile.main(argv) == 2
    assert message in capsys.readouterr().err
