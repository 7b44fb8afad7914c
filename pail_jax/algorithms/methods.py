"""A method is a choice of the train step's phases: which ones run and where the policy's reward
comes from. ``pail_jax.train.make_train`` wires the phases (``pail_jax.algorithms.phases``) that
the method's ``MethodSpec`` names; nothing else in the step depends on the method's name.
"""

import dataclasses
import math

REWARD_SOURCES = ("discriminator", "oracle")


@dataclasses.dataclass(frozen=True)
class MethodSpec:
    """Which phases a method runs (all static: they decide what is compiled).

    ``discriminator``: the MCE-IRL discriminator of Eq. 7 is trained from the replay buffer
    against the demonstrations. ``preferences``: Bradley-Terry ensemble, queries, teacher and the
    softmax reweighting of Eq. 6. ``augmentation``: Eq. 10 adds ring trajectories to D^d (then a
    query round). ``policy_reward``: what SAC maximises (``REWARD_SOURCES``). ``uniform_weights``:
    rho is uniform over the demonstrations (beta = inf).
    """

    name: str
    summary: str
    discriminator: bool
    preferences: bool
    augmentation: bool
    policy_reward: str
    uniform_weights: bool = False

    def __post_init__(self):
        if self.policy_reward not in REWARD_SOURCES:
            raise ValueError(f"policy_reward must be one of {REWARD_SOURCES}")
        if self.policy_reward == "discriminator" and not self.discriminator:
            raise ValueError(f"{self.name}: a discriminator reward needs the discriminator phase")
        if self.augmentation and not self.preferences:
            raise ValueError(f"{self.name}: augmentation ranks the ring by the preference model")

    @property
    def needs_demos(self) -> bool:
        return self.discriminator

    @property
    def keeps_ring(self) -> bool:
        """Whether finished training episodes go to the ring of recent trajectories."""
        return self.augmentation

    def hyperparams(self, hparams):
        """The method's fixed hyperparameters applied to ``hparams`` (a ``Hyperparams``)."""
        return hparams.replace(beta=math.inf) if self.uniform_weights else hparams


METHOD_SPECS: dict[str, MethodSpec] = {
    m.name: m
    for m in (
        MethodSpec(
            "pail",
            "PAIL: discriminator on preference-reweighted, augmented demonstrations",
            discriminator=True,
            preferences=True,
            augmentation=True,
            policy_reward="discriminator",
        ),
        MethodSpec(
            "mce_irl",
            "MCE-IRL: the discriminator on uniformly weighted demonstrations, no queries",
            discriminator=True,
            preferences=False,
            augmentation=False,
            policy_reward="discriminator",
            uniform_weights=True,
        ),
        MethodSpec(
            "sac",
            "SAC on the oracle reward (trains the experts that make the datasets)",
            discriminator=False,
            preferences=False,
            augmentation=False,
            policy_reward="oracle",
        ),
    )
}


def method_spec(name: str) -> MethodSpec:
    """The ``MethodSpec`` named ``name``; ``ValueError`` naming the valid ones otherwise."""
    if name not in METHOD_SPECS:
        raise ValueError(f"unknown method {name!r}; valid methods: {', '.join(METHOD_SPECS)}")
    return METHOD_SPECS[name]
