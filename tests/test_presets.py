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


def test_beta_comes_from_table_6():
    for (task, dataset), beta in BETA.items():
        _, hp = locomotion_preset(task, "pail", dataset)
        assert float(hp.beta) == beta
    assert BETA[("walker2d", "M")] == 7 and BETA[("halfcheetah", "H")] == 15
