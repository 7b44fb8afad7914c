"""The per-task presets carry the paper's per-task settings (Table 6 and Appendix D.5)."""

import pytest

from pail_jax.presets import BETA, locomotion_preset


@pytest.mark.parametrize(
    ("task", "dataset", "n_disc"),
    [
        ("halfcheetah", "M", 8),
        ("halfcheetah", "H", 8),
        ("halfcheetah", "L", 16),
        ("hopper", "M", 16),
    ],
)
def test_halfcheetah_m_h_update_the_policy_twice_per_discriminator_update(task, dataset, n_disc):
    """Appendix D.5: n_disr = 1, n_policy = 2 for HalfCheetah M and H, 1 : 1 elsewhere."""
    cfg, _ = locomotion_preset(task, "pail", dataset)
    assert (cfg.n_disc_updates, cfg.n_policy_updates) == (n_disc, 16)


@pytest.mark.parametrize(
    ("task", "method", "weight"),
    [
        ("halfcheetah", "pail", 10.0),
        ("halfcheetah", "mce_irl", 10.0),
        ("halfcheetah", "ailp", 0.0),  # AILP's own discriminator: none
        ("halfcheetah", "airl", 0.0),  # AIRL's code: none
        ("halfcheetah", "pebble", 0.0),  # no discriminator phase
        ("halfcheetah", "sail_sac", 10.0),  # SAIL's own 10, on every task
        ("hopper", "pail", 10.0),
        ("walker2d", "mce_irl", 10.0),
        ("hopper", "ailp", 0.0),
        ("cheetah_run", "pail", 10.0),  # results/cheetah_run-M-gp10/
        ("walker_walk", "pail", 0.0),  # not run with it yet
        ("humanoid", "pail", 0.0),
        ("cheetah_run", "sail_sac", 10.0),
    ],
)
def test_the_mujoco_discriminators_take_dacs_gradient_penalty(task, method, weight):
    """``GRAD_PENALTY``: PAIL's and MCE-IRL's discriminator on halfcheetah, hopper, walker2d and
    cheetah_run (issue 28's controlled runs, results/{halfcheetah-M,hopper-L,walker2d-M,
    cheetah_run-M}-gp10/); each baseline keeps its own code's choice."""
    cfg, _ = locomotion_preset(task, method, "M")
    assert cfg.disc_grad_penalty == weight


def test_hopper_h_keeps_no_gradient_penalty():
    """``NO_GRAD_PENALTY``: hopper H's controlled run (results/hopper-H-gp10/) fell to 0.79 with
    the penalty against 0.93 without, so its cell alone of hopper's runs without it."""
    weights = {d: locomotion_preset("hopper", "pail", d)[0].disc_grad_penalty for d in "LMH"}
    assert weights == {"L": 10.0, "M": 10.0, "H": 0.0}
    assert locomotion_preset("hopper", "mce_irl", "H")[0].disc_grad_penalty == 0.0
    assert locomotion_preset("hopper", "sail_sac", "H")[0].disc_grad_penalty == 10.0


def test_beta_comes_from_table_6():
    for (task, dataset), beta in BETA.items():
        _, hp = locomotion_preset(task, "pail", dataset)
        assert float(hp.beta) == beta
    assert BETA[("walker2d", "M")] == 7 and BETA[("halfcheetah", "H")] == 15


def test_locomotion_evaluates_every_2e4_env_steps_where_the_chunk_allows():
    """PAIL's 1e5-step chunks: 5 points (every 2e4); AILP's 2e4 and PEBBLE's 1e4-step chunks
    already evaluate at least that often (1). ``eval_points_every`` needs whole stretches of
    whole iterations."""
    import dataclasses

    from pail_jax.presets import eval_points_every

    points = {m: locomotion_preset("hopper", m, "M")[0].eval_points for m in
              ("pail", "mce_irl", "sail_sac", "ailp", "pebble", "bc_pebble")}  # fmt: skip
    assert points == dict(pail=5, mce_irl=5, sail_sac=5, ailp=1, pebble=1, bc_pebble=1)
    cfg = locomotion_preset("hopper", "pail", "M")[0]
    assert eval_points_every(cfg, 4_000) == 25
    assert eval_points_every(cfg, 50_000) == 1  # 1 562.5 iterations a stretch
    assert eval_points_every(cfg, 30_000) == 1  # 1e5 is not a multiple of 3e4
    odd = dataclasses.replace(cfg, n_envs=40, iterations_per_chunk=2_500)  # 1e5 steps
    assert eval_points_every(odd, 20_000) == 5
    assert eval_points_every(dataclasses.replace(odd, iterations_per_chunk=2_000), 20_000) == 4


def test_a_query_budget_scales_the_presets_schedule():
    """``scale_queries``: the preset's own budget gives it back (locomotion 15 + 9 x 5 = 60,
    GridWorld 140 + 9 x 40 = 500), the paper's Table 3 budget is 95 + 9 x 145 = 1 400 for
    PAIL (the first round's distinct pairs of 10 demonstrations are 100) and 140 a session for
    the baselines; too small a budget, or one for a method that
    asks no queries, is refused."""
    from pail_jax.presets import preset

    def q(task, method, n):
        cfg = preset(task, method, "M", n)[0]
        return cfg.queries_initial, cfg.queries_per_round, cfg.total_queries

    assert q("hopper", "pail", 60) == q("hopper", "pail", None) == (15, 5, 60)
    assert q("gridworld", "pail", 500) == q("gridworld", "pail", None) == (140, 40, 500)
    assert q("hopper", "pail", 1400) == (95, 145, 1400)
    for method in ("pebble", "bc_pebble", "ailp"):
        assert q("walker2d", method, 1400) == (140, 140, 1400)
    assert q("hopper", "pail", 20) == (11, 1, 20)
    assert q("hopper", "pail", 2) == (2, 0, 2)  # all in the first round
    assert q("hopper", "pail", 300) == (75, 25, 300)
    with pytest.raises(ValueError, match="at least 1"):
        preset("hopper", "pail", "M", 0)
    with pytest.raises(ValueError, match="asks no preference queries"):
        preset("hopper", "mce_irl", "M", 1400)
