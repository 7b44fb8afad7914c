"""Pure, jittable loss functions used by PAIL and its baselines.

Each loss takes arrays (not modules), keeps options keyword-only, and documents shapes and the
paper equation it implements. Callers reduce per-element values where a loss returns them.
"""

from pail_jax.losses.adversarial import (
    airl_discriminator_loss,
    airl_shaped_reward,
    gail_discriminator_loss,
    gradient_penalty,
    l2_penalty,
    mce_irl_discriminator_loss,
    sail_threshold,
    sail_weights,
)
from pail_jax.losses.bc import bc_loss, tanh_gaussian_log_prob
from pail_jax.losses.exploration import (
    RunningMoments,
    knn_state_entropy,
    running_moments,
)
from pail_jax.losses.preference import (
    bt_loss,
    bt_probability,
    discriminator_preference_loss,
    ensemble_disagreement,
    segment_return,
)
from pail_jax.losses.sac import sac_actor_loss, sac_alpha_loss, sac_critic_loss, sac_target
from pail_jax.losses.ssrr import noise_sigmoid, snippet_regression_loss, snippet_target

__all__ = [
    "RunningMoments",
    "airl_discriminator_loss",
    "airl_shaped_reward",
    "bc_loss",
    "bt_loss",
    "bt_probability",
    "discriminator_preference_loss",
    "ensemble_disagreement",
    "gail_discriminator_loss",
    "gradient_penalty",
    "knn_state_entropy",
    "l2_penalty",
    "mce_irl_discriminator_loss",
    "noise_sigmoid",
    "running_moments",
    "sac_actor_loss",
    "sac_alpha_loss",
    "sac_critic_loss",
    "sac_target",
    "sail_threshold",
    "sail_weights",
    "segment_return",
    "snippet_regression_loss",
    "snippet_target",
    "tanh_gaussian_log_prob",
]
