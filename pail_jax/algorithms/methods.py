"""A method is a choice of the train step's phases: which ones run and where the policy's reward
comes from. ``pail_jax.train.make_train`` wires the phases (``pail_jax.algorithms.phases``) that
the method's ``MethodSpec`` names; nothing else in the step depends on the method's name.
"""

import dataclasses
import math

REWARD_SOURCES = ("discriminator", "preference", "regression", "oracle")
DEMO_WEIGHTINGS = ("preference", "uniform", "length")
QUERY_SOURCES = ("demos", "ring", "demos+ring")
PREFERENCE_MODELS = ("ensemble", "discriminator")


@dataclasses.dataclass(frozen=True)
class MethodSpec:
    """Which phases a method runs (all static: they decide what is compiled).

    ``discriminator``: the MCE-IRL discriminator of Eq. 7 is trained from the replay buffer
    against the demonstrations. ``preferences``: Bradley-Terry ensemble, queries, teacher and the
    softmax reweighting of Eq. 6. ``augmentation``: Eq. 10 adds ring trajectories to D^d (then a
    query round). ``policy_reward``: what SAC maximises (``REWARD_SOURCES``; ``preference`` is the
    ensemble-mean r-hat of the Bradley-Terry model, relabelled at sample time; ``regression``
    the mean ``r(s')`` of reward nets fitted before the run and held fixed, SSRR's last stage).
    ``demo_weighting``: how the discriminator's demonstration batch is drawn: by rho of Eq. 6
    (``preference``), uniformly over trajectories (``uniform``: beta = inf) or uniformly over
    state-action pairs (``length``: rho proportional to the length). ``sail_selection``: SAIL's
    per-pair weights from the discriminator's own reward multiply the demonstration term.

    ``query_source``: where the query segments come from: D^d, in a first uniform round at
    init and a round after each augmentation (``demos``, PAIL), or the ring of the latest
    ``aug_recent`` training episodes, in sessions on PEBBLE's schedule (``ring``: the first,
    uniform, after ``warmup_env_steps + unsup_env_steps``, then one every
    ``query_every_env_steps`` by ``query_sampler`` until ``query_budget``). ``unsupervised``:
    SAC on PEBBLE's k-NN state-entropy reward between the warm-up and the first session.
    ``critic_reset``: at the first session the critic, its target and its optimizer are
    re-initialised and ``reset_updates`` SAC updates follow (PEBBLE, after the unsupervised
    phase). ``query_source="demos+ring"``: PEBBLE's sessions over the ring and D^d together, the
    demonstration slots kept for good (BC-PEBBLE). ``bc_pretrain``: the actor is first fitted to
    the demonstrations by behaviour cloning (``bc_steps`` steps of the tanh-Gaussian NLL).
    ``demos_in_replay``: every demonstration transition is written into the replay at init.
    ``preference_model``: what the answered queries train: the Bradley-Terry ensemble
    (``ensemble``), or the discriminator itself, through a preference term in its loss whose
    per-step reward is the discriminator's output (``discriminator``, AILP; no ensemble is fitted
    and nothing is reweighted).
    """

    name: str
    summary: str
    discriminator: bool
    preferences: bool
    augmentation: bool
    policy_reward: str
    demo_weighting: str = "preference"
    sail_selection: bool = False
    query_source: str = "demos"
    unsupervised: bool = False
    critic_reset: bool = False
    bc_pretrain: bool = False
    demos_in_replay: bool = False
    preference_model: str = "ensemble"
    label: str = ""  # the name in tables and figures (the paper's spelling)

    def __post_init__(self):
        if not self.label:
            object.__setattr__(self, "label", self.name)
        if self.policy_reward not in REWARD_SOURCES:
            raise ValueError(f"policy_reward must be one of {REWARD_SOURCES}")
        if self.preference_model not in PREFERENCE_MODELS:
            raise ValueError(f"preference_model must be one of {PREFERENCE_MODELS}")
        if self.preference_model == "discriminator" and not (
            self.discriminator and self.preferences
        ):
            raise ValueError(f"{self.name}: preferences in the discriminator need both phases")
        if self.policy_reward == "discriminator" and not self.discriminator:
            raise ValueError(f"{self.name}: a discriminator reward needs the discriminator phase")
        if self.augmentation and not self.fits_ensemble:
            raise ValueError(f"{self.name}: augmentation ranks the ring by the reward ensemble")
        if self.demo_weighting not in DEMO_WEIGHTINGS:
            raise ValueError(f"demo_weighting must be one of {DEMO_WEIGHTINGS}")
        if self.discriminator and (self.demo_weighting == "preference") != self.fits_ensemble:
            raise ValueError(f"{self.name}: preference weights need the reward ensemble")
        if not self.discriminator and self.demo_weighting == "preference":
            raise ValueError(f"{self.name}: preference weights weigh the discriminator's batch")
        if self.policy_reward == "preference" and not self.fits_ensemble:
            raise ValueError(f"{self.name}: a preference reward needs the reward ensemble")
        if self.query_source not in QUERY_SOURCES:
            raise ValueError(f"query_source must be one of {QUERY_SOURCES}")
        if self.query_source != "demos" and self.augmentation:
            raise ValueError(f"{self.name}: ring sessions and augmentation rounds both query")
        if (self.unsupervised or self.critic_reset) and self.query_source == "demos":
            raise ValueError(f"{self.name}: the unsupervised phase ends at the first session")
        if self.sail_selection and not self.discriminator:
            raise ValueError(f"{self.name}: SAIL's selection weighs the discriminator's loss")

    @property
    def fits_ensemble(self) -> bool:
        """Whether answered queries fit the Bradley-Terry ensemble (Eq. 3-4)."""
        return self.preferences and self.preference_model == "ensemble"

    @property
    def uses_reward_nets(self) -> bool:
        """Whether the run holds reward nets (``TrainState.pref.params``): the Bradley-Terry
        ensemble, or SSRR's regressed nets. Other methods carry an empty tree there."""
        return self.fits_ensemble or self.policy_reward == "regression"

    @property
    def discriminator_preferences(self) -> bool:
        """Whether the discriminator's loss has AILP's preference term."""
        return self.preferences and self.preference_model == "discriminator"

    @property
    def needs_demos(self) -> bool:
        uses_demos = self.discriminator or self.bc_pretrain or self.demos_in_replay
        return uses_demos or (self.preferences and "demos" in self.query_source)

    @property
    def keeps_ring(self) -> bool:
        """Whether finished training episodes go to the ring of recent trajectories."""
        return self.augmentation or self.query_source != "demos"

    @property
    def ring_sessions(self) -> bool:
        """Whether queries come in sessions over the ring (PEBBLE's schedule)."""
        return self.preferences and self.query_source != "demos"

    def hyperparams(self, hparams):
        """The method's fixed hyperparameters applied to ``hparams`` (a ``Hyperparams``)."""
        uniform = self.discriminator and self.demo_weighting == "uniform"
        return hparams.replace(beta=math.inf) if uniform else hparams


PEBBLE = MethodSpec(
    "pebble",
    "PEBBLE (Lee, Smith and Abbeel 2021, as B-Pref runs it): unsupervised k-NN "
    "state-entropy pre-training, then SAC on the Bradley-Terry ensemble's reward from "
    "queries over recent episodes; no demonstrations",
    discriminator=False,
    preferences=True,
    augmentation=False,
    policy_reward="preference",
    demo_weighting="uniform",
    query_source="ring",
    unsupervised=True,
    critic_reset=True,
    label="PEBBLE",
)
# BC-PEBBLE is PEBBLE with the demonstrations: cloned, in the replay, in every query pool.
BC_PEBBLE = dataclasses.replace(
    PEBBLE,
    name="bc_pebble",
    summary="BC-PEBBLE (the PAIL paper's baseline): PEBBLE after behaviour cloning of the actor "
    "on the demonstrations, which also go into the replay and stay in the query pool",
    demo_weighting="length",
    query_source="demos+ring",
    bc_pretrain=True,
    demos_in_replay=True,
    label="BC-PEBBLE",
)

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
            label="PAIL",
        ),
        MethodSpec(
            "mce_irl",
            "MCE-IRL: the discriminator on uniformly weighted demonstrations, no queries",
            discriminator=True,
            preferences=False,
            augmentation=False,
            policy_reward="discriminator",
            demo_weighting="uniform",
            label="MCE-IRL",
        ),
        MethodSpec(
            "sail_sac",
            "SAIL-SAC: the discriminator with SAIL's adaptively selected pair weights (Wang, Xu "
            "and Du 2021), uniform over pairs, gradient penalty, SAC",
            discriminator=True,
            preferences=False,
            augmentation=False,
            policy_reward="discriminator",
            demo_weighting="length",
            sail_selection=True,
            label="SAIL-SAC",
        ),
        MethodSpec(
            "ailp",
            "AILP (Taranovic, Kupcsik, Freymuth and Neumann 2023): adversarial imitation with a "
            "logistic discriminator whose loss also fits the answered queries, the "
            "discriminator's logit summed over each segment as its Bradley-Terry return; "
            "uniform queries over recent episodes, SAC on the logit",
            discriminator=True,
            preferences=True,
            augmentation=False,
            policy_reward="discriminator",
            demo_weighting="uniform",
            query_source="ring",
            preference_model="discriminator",
            label="AILP",
        ),
        MethodSpec(
            "airl",
            "AIRL (Fu, Luo and Levine 2018), state-only: g(s) + gamma h(s') - h(s) against log "
            "pi, SAC on it; SSRR's first stage",
            discriminator=True,
            preferences=False,
            augmentation=False,
            policy_reward="discriminator",
            demo_weighting="length",
            label="AIRL",
        ),
        MethodSpec(
            "ssrr",
            "SSRR (Chen, Paleja and Gombolay 2020): SAC on the reward regressed from AIRL's "
            "noise-injected rollouts; the last stage of experiments.ssrr",
            discriminator=False,
            preferences=False,
            augmentation=False,
            policy_reward="regression",
            demo_weighting="uniform",
            label="SSRR",
        ),
        PEBBLE,
        BC_PEBBLE,
        MethodSpec(
            "sac",
            "SAC on the oracle reward (trains the experts that make the datasets)",
            discriminator=False,
            preferences=False,
            augmentation=False,
            policy_reward="oracle",
            demo_weighting="uniform",
            label="SAC",
        ),
    )
}


def method_spec(name: str) -> MethodSpec:
    """The ``MethodSpec`` named ``name``; ``ValueError`` naming the valid ones otherwise."""
    if name not in METHOD_SPECS:
        raise ValueError(f"unknown method {name!r}; valid methods: {', '.join(METHOD_SPECS)}")
    return METHOD_SPECS[name]


# Methods that run as lanes of another method's program: the host and the hyperparameters that
# make its lane this method's run. MCE-IRL is PAIL at uniform weights (beta = inf) without
# augmentation: the lane still asks and fits PAIL's queries, which then change nothing (the
# weights ignore r^p and D^d never grows), and it keeps MCE-IRL's key stream, so it is the
# standalone run bit for bit on the CPU (tests/test_train.py). Its lanes cost what a lane of
# PAIL's program costs, and its records carry PAIL's preference metrics beside its own.
AS_LANE_OF: dict[str, tuple[str, dict[str, float]]] = {
    "mce_irl": ("pail", {"beta": math.inf, "augment": 0.0}),
}


def as_lane(hparams, method: str):
    """``hparams`` (the host's ``Hyperparams``) at the values that make a lane of the host's
    program ``method``'s run (``AS_LANE_OF``); unchanged for the host itself."""
    return hparams.replace(**AS_LANE_OF.get(method, (None, {}))[1])
