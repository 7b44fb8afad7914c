"""Typed, frozen configuration: static sizes and loop counts apart from traced hyperparameters.

``TrainConfig`` fields fix shapes and loop counts (changing one recompiles). ``Hyperparams``
fields are traced arrays inside ``train``, so ``jax.vmap`` sweeps them like seeds. The per-task
values (the paper's Tables 6-9, and ours where it gives none) are in ``pail_jax.presets``.
"""

import dataclasses
import functools
import json
from collections.abc import Callable
from typing import Any

import flax.struct
import jax
import jax.numpy as jnp

from pail_jax.algorithms.methods import METHOD_SPECS, method_spec
from pail_jax.networks import DISC_OUTPUTS
from pail_jax.teacher import TeacherParams

METHODS = tuple(METHOD_SPECS)
QUERY_SAMPLERS = ("uniform", "disagreement", "entropy")
QUERY_POOLS = ("all", "augmented")
REWARD_ACTIVATIONS = ("tanh", "relu", "leaky_relu", "linear")  # pail_jax.networks.ACTIVATIONS
DISC_OBJECTIVES = ("mce_irl", "logistic", "airl")


# Sizes and counts that must be at least 1 (every other integer field is a count that may be 0,
# and is refused below 0); a nonsense size otherwise fails in the compile or gives NaN metrics.
POSITIVE_COUNTS = (
    "total_env_steps", "n_envs", "iterations_per_chunk", "sac_batch", "replay_capacity",
    "disc_batch", "n_reward_members", "bt_batch", "bt_max_epochs", "segment_length",
    "query_candidates", "aug_every_env_steps", "knn_k", "bc_batch", "n_eval_envs", "sail_sample",
)  # fmt: skip


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Static configuration of one training run (shapes, loop counts, switches)."""

    task: str = "gridworld"
    method: str = "pail"
    # Schedule. One iteration = one vectorised env step of n_envs envs, then the updates.
    total_env_steps: int = 100_000
    n_envs: int = 10
    iterations_per_chunk: int = 500  # host loop boundary: eval, logging, checkpoints
    warmup_env_steps: int = 2_000  # uniform random actions, no updates, before this
    n_disc_updates: int = 1  # n^disr of Algorithm 1
    n_policy_updates: int = 1  # n^policy of Algorithm 1
    scan_updates: bool = False  # lax.scan over the updates (compiles one of each) or unroll
    # Draw every minibatch of an iteration's updates before them, one gather per buffer instead
    # of one per update (the same rows: the same run bit for bit); a speed lever.
    presample_batches: bool = False
    # Critic and actor gradients of each SAC update from one backward pass at its starting
    # parameters, the actor's loss on the critic before the update (brax's order; BPref's actor
    # sees the updated critic); a speed lever (``updates.sac_update``'s ``fused``).
    sac_fused: bool = False
    # The twin critics as one MLP vmapped over the pair (params stacked [2, ...]): each layer of
    # both one batched matrix product; the same function, another draw at init (a speed lever,
    # ``networks.make_critic``'s ``vmapped``).
    critic_vmap: bool = False
    # The discriminator applied once to the agent's and the demonstrations' batches together,
    # so that each layer's weight gradient is one matrix product, not two; the same loss, the
    # gradients summed in another order (a speed lever, ``updates.disc_update``'s ``one_pass``;
    # 1.033x a hopper chunk at 5 seeds on an H200, docs/benchmarks.md; off: a new sample).
    disc_one_pass: bool = False
    # Envs (of n_envs, the first ones) that act by tanh of the mean after warmup, so that the
    # replay also holds states where the evaluation policy stalls (ours; the paper samples).
    mean_action_envs: int = 0
    # Actor and critic see observations normalised by running statistics of every observation
    # collected (their params carry the statistics, so an actor's snapshot does too); off in
    # the paper's setting. BC-PEBBLE's statistics start from the demonstrations.
    obs_norm: bool = False
    # SAC (Table 9).
    actor_hidden: tuple[int, ...] = (128, 128)
    critic_hidden: tuple[int, ...] = (128, 128)
    sac_batch: int = 256
    auto_alpha: bool = False
    # auto_alpha's target entropy is this times the action size A (SAC's usual -A at -1.0;
    # nearer 0 keeps more exploration)
    target_entropy_per_dim: float = -1.0
    discount: float = 0.99
    replay_capacity: int = 100_000
    # Discriminator reward (Table 8).
    disc_hidden: tuple[int, ...] = (128, 128)
    disc_batch: int = 512
    disc_state_only: bool = False  # AIRL-style r(s): used for GridWorld's heat maps (Sec. 5.2)
    reward_bound: float = 1.0  # |r_d| < reward_bound: the bounded part of psi
    disc_grad_penalty: float = 0.0  # DAC's gradient-penalty weight; 0 skips computing it
    # The discriminator's output: reward_bound * tanh(f) (ours), reward_bound * sigmoid(f)
    # (SAIL's 5 sigmoid(f) at reward_bound = 5), the logit f ("linear", AILP's), or the logit
    # clipped to +-reward_bound ("clip", f-IRL's reward net, clamp 10, PAIL's authors' base).
    disc_output: str = "tanh"
    # Its objective: Eq. 7's linear MCE-IRL loss ("mce_irl"), the logistic loss of adversarial
    # imitation on the logits ("logistic", GAIL's; AILP's density-ratio view), or AIRL's
    # state-only g(s) + gamma h(s') - h(s) against log pi ("airl", SSRR's first stage: two
    # disc_hidden ReLU nets, disc_output and disc_state_only unused).
    disc_objective: str = "mce_irl"
    # AILP: answered query pairs in the preference term of each discriminator update.
    disc_pref_batch: int = 32
    sail_weights: str = "soft"  # SAIL's "soft" or "hard" selection (method sail_sac)
    # Demonstration pairs scored for SAIL's threshold at each update (0: all of D^d; see
    # phases.sail_demo_weights).
    sail_sample: int = 4096
    reward_offset: float = 0.0  # added to r_d for SAC (Eq. 7 is shift-invariant)
    # Preference reward (Table 7).
    reward_hidden: tuple[int, ...] = (256, 256, 256)
    # Between the layers and on the output (networks.ACTIVATIONS). BPref's model, the paper's
    # reward code: leaky_relu and tanh (a per-step reward in (-1, 1)).
    reward_hidden_activation: str = "tanh"
    reward_output_activation: str = "linear"
    n_reward_members: int = 3
    reward_state_only: bool = False  # each member scores r(s) alone (SSRR's reward nets)
    bt_batch: int = 128
    bt_max_epochs: int = 100
    bt_target_accuracy: float = 0.97  # early stop, as in B-Pref
    # Minibatch steps per BT epoch: ceil(answered queries / bt_batch) as in B-Pref ("labelled"),
    # or ceil(total_queries / bt_batch) ("capacity", the step until 2026-12-16). Equal while
    # the whole budget fits one batch (the locomotion presets: 60 queries, batch 128).
    bt_epoch_steps: str = "labelled"
    segment_length: int = 100
    queries_initial: int = 10  # uniform from D^d before training
    queries_per_round: int = 5  # by query_sampler after each augmentation
    query_sampler: str = "disagreement"
    query_candidates: int = 10  # candidates per query for disagreement / entropy
    # Where the first segment of each pair after an augmentation comes from: "all" of D^d (the
    # paper's D^d + D^aug), or "augmented": the augmented trajectories only (ours; the second
    # segment still comes from all of D^d).
    query_pool: str = "all"
    # Query rounds answered on the host, between jitted calls (``Trainer.propose_*`` and
    # ``Trainer.incorporate``: a person, or the scripted teacher there), not inside the step.
    host_queries: bool = False
    # Demonstration augmentation (Section 4.3, Appendix D.5).
    aug_every_env_steps: int = 100_000
    aug_m: int = 3
    aug_recent: int = 50  # M: the latest M finished trajectories
    n_demos: int = 10
    # PEBBLE's schedule (methods whose queries come from the ring, ``MethodSpec.query_source``;
    # B-Pref's num_unsup_steps, num_interact, max_feedback, reset_update and topK).
    unsup_env_steps: int = 0  # k-NN state-entropy SAC after the warm-up, before the first session
    query_every_env_steps: int = 0  # a session every this many env steps after the first
    query_budget: int = 0  # sessions stop once this many queries are asked (0: no cap)
    reset_updates: int = 100  # SAC updates right after the critic reset
    knn_k: int = 5  # the intrinsic reward is the distance to the k-th nearest neighbour
    # BC-PEBBLE's behaviour cloning of the actor before training (PAIL gives no values; ours).
    bc_steps: int = 10_000
    bc_batch: int = 256
    # Evaluation and logging.
    n_eval_envs: int = 100
    # Evaluations per chunk, at evenly spaced iterations (the last at the chunk's end): the
    # actor is kept at each point and all are evaluated at the chunk's end in one batched
    # rollout, so K points cost one rollout's sequential steps (``evalpoints/*`` metrics).
    # 0: none (benchmarks timing the training alone; the CLIs' ``--set`` refuses it).
    eval_points: int = 1
    log_episodes: bool = False  # chunk metrics also carry every training episode's return

    @property
    def n_iterations(self) -> int:
        return self.total_env_steps // self.n_envs

    @property
    def n_chunks(self) -> int:
        return self.n_iterations // self.iterations_per_chunk

    @property
    def aug_every_iterations(self) -> int:
        return self.aug_every_env_steps // self.n_envs

    @property
    def n_aug_rounds(self) -> int:
        """Augmentation rounds strictly inside training (none after the last iteration)."""
        if not method_spec(self.method).augmentation:
            return 0
        return (self.n_iterations - 1) // self.aug_every_iterations

    @property
    def first_session_env_steps(self) -> int:
        """When a ring-sourced method asks its first (uniform) queries: after the warm-up and
        the unsupervised phase."""
        return self.warmup_env_steps + self.unsup_env_steps

    @property
    def n_query_rounds(self) -> int:
        """Query rounds after the first one: one per augmentation (PAIL), or PEBBLE's sessions
        strictly inside training, at most ``query_budget`` queries in all."""
        method = method_spec(self.method)
        if not method.ring_sessions:
            return self.n_aug_rounds
        if self.query_every_env_steps <= 0:
            return 0
        first, every = self.first_session_env_steps // self.n_envs, self.query_every_iterations
        rounds = max(self.n_iterations - 1 - first, 0) // every
        if self.query_budget:
            rounds = min(
                rounds,
                max(self.query_budget - self.queries_initial, 0) // max(self.queries_per_round, 1),
            )
        return rounds

    @property
    def query_every_iterations(self) -> int:
        return self.query_every_env_steps // self.n_envs

    @property
    def total_queries(self) -> int:
        if not method_spec(self.method).preferences:
            return 0
        return self.queries_initial + self.n_query_rounds * self.queries_per_round

    @property
    def demo_capacity(self) -> int:
        return self.n_demos + self.n_aug_rounds * self.aug_m

    def _chunk_hint(self) -> str:
        """A chunk that fits: the largest divisor of the iterations up to the given chunk that
        the augmentation interval and the evaluation points also take (``--steps`` on a small
        run otherwise meets the preset's 1e5-step chunk)."""
        for d in range(min(self.iterations_per_chunk, self.n_iterations), 0, -1):
            if (
                self.n_iterations % d == 0
                and self.aug_every_env_steps % (self.n_envs * d) == 0
                and d % max(self.eval_points, 1) == 0
            ):
                chunks = self.n_iterations // d
                return f": e.g. --set iterations_per_chunk={d} ({chunks} chunk{'s' * (chunks > 1)})"
        return ""

    def validate(self) -> None:
        """Raise ``ValueError`` naming the field and the expected value; called before compiling."""
        method = method_spec(self.method)  # raises for an unknown method
        for name in POSITIVE_COUNTS:
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)}")
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name in POSITIVE_COUNTS or isinstance(value, bool):
                continue
            if isinstance(value, int) and value < 0:
                raise ValueError(f"{f.name} must be >= 0, got {value}")
            if f.name.endswith("_hidden") and any(width < 1 for width in value):
                raise ValueError(f"{f.name}: every layer needs a width >= 1, got {value}")
        if self.query_pool not in QUERY_POOLS:
            raise ValueError(
                f"unknown query_pool {self.query_pool!r}; valid pools: {', '.join(QUERY_POOLS)}"
            )
        for name in ("reward_hidden_activation", "reward_output_activation"):
            value = getattr(self, name)
            if value not in REWARD_ACTIVATIONS:
                valid = ", ".join(REWARD_ACTIVATIONS)
                raise ValueError(f"unknown {name} {value!r}; valid: {valid}")
        if self.disc_output not in DISC_OUTPUTS:
            raise ValueError(f"disc_output must be one of {DISC_OUTPUTS}, got {self.disc_output!r}")
        if self.disc_objective not in DISC_OBJECTIVES:
            raise ValueError(
                f"disc_objective must be one of {DISC_OBJECTIVES}, got {self.disc_objective!r}"
            )
        if not self.disc_grad_penalty >= 0:
            raise ValueError(f"disc_grad_penalty must be >= 0, got {self.disc_grad_penalty}")
        if not 0 < self.bt_target_accuracy <= 1:
            raise ValueError(
                f"bt_target_accuracy must be in (0, 1] (1: every epoch up to bt_max_epochs), "
                f"got {self.bt_target_accuracy}"
            )
        if self.disc_output != "linear" and not self.reward_bound > 0:
            raise ValueError(
                f"reward_bound must be > 0 for disc_output={self.disc_output!r}, got "
                f"{self.reward_bound}"
            )
        if self.disc_objective == "mce_irl" and self.disc_output == "linear":
            raise ValueError(
                "disc_output='linear' needs disc_objective='logistic': Eq. 7 is linear in r_d "
                "and diverges without the bounded output"
            )
        if self.disc_objective != "mce_irl" and method.sail_selection:
            raise ValueError("SAIL's selection weighs Eq. 7 (disc_objective='mce_irl') only")
        if self.disc_objective == "airl" and method.discriminator_preferences:
            raise ValueError("disc_objective='airl' has no preference term (AILP's is logistic)")
        if method.preference_model == "discriminator":
            if self.query_sampler != "uniform":
                raise ValueError(
                    f"query_sampler={self.query_sampler!r}: method {self.method!r} has no "
                    "reward ensemble to rank candidates by; use 'uniform'"
                )
            if self.disc_pref_batch < 1:
                raise ValueError(f"disc_pref_batch={self.disc_pref_batch} must be >= 1")
        if self.sail_weights not in ("soft", "hard"):
            raise ValueError(f"sail_weights must be 'soft' or 'hard', got {self.sail_weights!r}")
        if self.bt_epoch_steps not in ("labelled", "capacity"):
            raise ValueError(
                f"bt_epoch_steps must be 'labelled' or 'capacity', got {self.bt_epoch_steps!r}"
            )
        if self.query_sampler not in QUERY_SAMPLERS:
            raise ValueError(
                f"unknown query_sampler {self.query_sampler!r}; "
                f"valid samplers: {', '.join(QUERY_SAMPLERS)}"
            )
        if self.total_env_steps % self.n_envs:  # both >= 1 (POSITIVE_COUNTS)
            raise ValueError(
                f"n_envs={self.n_envs} must be positive and divide "
                f"total_env_steps={self.total_env_steps}"
            )
        if self.n_iterations % self.iterations_per_chunk:
            raise ValueError(
                f"iterations_per_chunk={self.iterations_per_chunk} must divide the "
                f"{self.n_iterations} iterations (total_env_steps / n_envs){self._chunk_hint()}"
            )
        if self.eval_points < 0 or self.iterations_per_chunk % max(self.eval_points, 1):
            raise ValueError(
                f"eval_points={self.eval_points} must be 0 or divide "
                f"iterations_per_chunk={self.iterations_per_chunk}"
            )
        if self.aug_every_env_steps % (self.n_envs * self.iterations_per_chunk):
            raise ValueError(
                f"aug_every_env_steps={self.aug_every_env_steps} must be a multiple of one chunk, "
                f"n_envs * iterations_per_chunk = {self.n_envs * self.iterations_per_chunk}"
            )
        if not 0 <= self.mean_action_envs <= self.n_envs:
            raise ValueError(
                f"mean_action_envs={self.mean_action_envs} must be in [0, n_envs={self.n_envs}]"
            )
        if self.replay_capacity < self.n_envs:
            raise ValueError(f"replay_capacity={self.replay_capacity} must be >= n_envs")
        batches = (self.sac_batch, self.disc_batch) if method.discriminator else (self.sac_batch,)
        if self.warmup_env_steps < max(batches):
            raise ValueError(
                f"warmup_env_steps={self.warmup_env_steps} must be >= the SAC and discriminator "
                f"batch sizes {batches}"
            )
        if method.ring_sessions:
            chunk = self.n_envs * self.iterations_per_chunk
            first = self.first_session_env_steps
            if first % chunk or first >= self.total_env_steps:
                raise ValueError(
                    f"warmup_env_steps + unsup_env_steps = {first} (the first query session) "
                    f"must be a multiple of one chunk ({chunk} env steps) inside training"
                )
            if self.query_every_env_steps < 0 or self.query_every_env_steps % chunk:
                raise ValueError(
                    f"query_every_env_steps={self.query_every_env_steps} must be a multiple of "
                    f"one chunk ({chunk} env steps)"
                )
            if self.query_budget and self.query_budget < self.queries_initial:
                raise ValueError(
                    f"query_budget={self.query_budget} is below queries_initial="
                    f"{self.queries_initial}"
                )
        elif self.unsup_env_steps:
            raise ValueError(f"unsup_env_steps is PEBBLE's; method {self.method!r} has no use")
        if self.host_queries and method.ring_sessions:
            raise ValueError(
                f"host_queries: method {self.method!r} asks its queries in PEBBLE's sessions, "
                "which run inside the step only"
            )
        if method.augmentation and self.aug_recent < self.aug_m:
            raise ValueError(f"aug_recent={self.aug_recent} must be >= aug_m={self.aug_m}")


@flax.struct.dataclass
class Hyperparams:
    """Traced hyperparameters (vmappable). ``beta = inf`` means uniform weights (MCE-IRL)."""

    beta: jnp.ndarray | float = 50.0  # Eq. 6 entropy coefficient (Table 6)
    beta_aug: jnp.ndarray | float = 0.0  # Eq. 10; 0 = top-m (Appendix D.5)
    pref_discount: jnp.ndarray | float = 0.99  # gamma of the preference return r^p(tau)
    alpha: jnp.ndarray | float = 0.2  # SAC temperature (initial value if auto_alpha)
    lr_actor: jnp.ndarray | float = 1e-3  # Table 9
    lr_critic: jnp.ndarray | float = 1e-3  # Table 9
    lr_alpha: jnp.ndarray | float = 3e-4
    lr_disc: jnp.ndarray | float = 1e-4  # Table 8
    lr_reward: jnp.ndarray | float = 3e-4  # Table 7
    disc_weight_decay: jnp.ndarray | float = 1e-3  # Table 8
    tau: jnp.ndarray | float = 0.005  # target-critic Polyak rate
    # SAIL's selection schedule (method sail_sac): weights are 1 before sail_t0 env steps, then
    # the threshold falls from the median to the minimum as ((t - t0) / horizon)^power.
    sail_t0: jnp.ndarray | float = 1e5
    sail_horizon: jnp.ndarray | float = 1e6
    sail_power: jnp.ndarray | float = 3.0
    sail_alpha: jnp.ndarray | float = 2.718281828459045  # soft weights 1 / (1 + alpha^(k - r))
    # AILP's lambda_p: the weight of the preference term in the discriminator's loss.
    pref_weight: jnp.ndarray | float = 1.0
    # A traced factor on the static ``TrainConfig.disc_grad_penalty`` (DAC's weight): lanes of one
    # program may weigh the penalty differently, 0 to switch it off in a lane. Where the static
    # weight is 0 the penalty is not computed, and the factor must stay 1.
    disc_grad_penalty_scale: jnp.ndarray | float = 1.0
    # 1: each round adds Eq. 10's trajectories to D^d; 0: the round leaves D^d and the ring as
    # they are and draws its key outside the run's stream, so that a lane of PAIL's program at
    # beta = inf and augment = 0 is MCE-IRL's run, bit for bit on the CPU (``methods.AS_LANE_OF``).
    augment: jnp.ndarray | float = 1.0
    teacher: TeacherParams = dataclasses.field(default_factory=TeacherParams)

    def validate(self) -> None:
        """Raise ``ValueError`` for values no run can use (scalar hyperparameters only)."""
        if not float(self.beta) > 0:
            raise ValueError(f"beta must be > 0 (inf means uniform weights), got {self.beta}")
        if not float(self.beta_aug) >= 0:
            raise ValueError(f"beta_aug must be >= 0 (0 means top-m), got {self.beta_aug}")
        for name in ("lr_actor", "lr_critic", "lr_alpha", "lr_disc", "lr_reward", "alpha"):
            if not float(getattr(self, name)) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if not float(self.disc_grad_penalty_scale) >= 0:
            raise ValueError(
                f"disc_grad_penalty_scale must be >= 0, got {self.disc_grad_penalty_scale}"
            )
        if float(self.augment) not in (0.0, 1.0):
            raise ValueError(f"augment must be 0 or 1, got {self.augment}")
        for name in ("pref_discount", "tau"):  # a discount and a Polyak rate
            if not 0 < float(getattr(self, name)) <= 1:
                raise ValueError(f"{name} must be in (0, 1], got {getattr(self, name)}")
        for name in ("disc_weight_decay", "pref_weight", "sail_t0"):
            if not float(getattr(self, name)) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        for name in ("sail_horizon", "sail_power", "sail_alpha"):
            if not float(getattr(self, name)) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        t = self.teacher
        if not 0 <= float(t.mistake_prob) <= 1:
            raise ValueError(f"teacher.mistake_prob must be in [0, 1], got {t.mistake_prob}")
        if not 0 < float(t.myopic_gamma) <= 1:
            raise ValueError(f"teacher.myopic_gamma must be in (0, 1], got {t.myopic_gamma}")
        if not float(t.equal_threshold) >= 0:
            raise ValueError(f"teacher.equal_threshold must be >= 0, got {t.equal_threshold}")

    def as_arrays(self) -> "Hyperparams":
        """Every leaf as a float32 array (so traced sweeps and defaults compile alike)."""
        import jax

        return jax.tree_util.tree_map(lambda x: jnp.asarray(x, jnp.float32), self)


_BOOLS = {"true": True, "1": True, "yes": True, "false": False, "0": False, "no": False}


def _bool(value: str) -> bool:
    if value.lower() not in _BOOLS:
        raise ValueError(value)
    return _BOOLS[value.lower()]


def _cast(item: str, value: str, cast, kind: str):
    """``cast(value)`` for the override ``item``; a one-sentence error if it does not parse."""
    try:
        return cast(value)
    except ValueError:
        raise ValueError(f"--set {item!r}: {value!r} is not a {kind}") from None


def _caster(current) -> Callable[[str], Any]:
    """The parser of an override for a field whose value is ``current``: ``true``/``false``
    for a switch, ``A,B,...`` for a tuple (of floats when ``current`` holds one, else of ints:
    layer sizes), else the value's own type."""
    kind = type(current)
    if kind is bool:
        return _bool
    if kind is tuple:
        elem = float if any(isinstance(x, float) for x in current) else int
        return lambda v: tuple(elem(x) for x in v.split(","))
    return kind


def apply_section_overrides(obj: Any, section: str, items: list[str]) -> tuple[Any, list[str]]:
    """Apply the overrides named ``<section>.<field>=VALUE`` (e.g. ``ssrr.n_snippets=1000``) to
    the frozen dataclass ``obj``, each value parsed by its field's type as in
    ``apply_overrides``.

    Returns ``(obj, the other items)``; raises ``ValueError`` with one sentence for a field
    ``obj`` lacks or a value that does not parse."""
    fields = {f.name for f in dataclasses.fields(obj)}
    rest = []
    for item in items:
        name, sep, value = item.partition("=")
        if not name.startswith(section + "."):
            rest.append(item)
            continue
        field = name.removeprefix(section + ".")
        if field not in fields:
            valid = ", ".join(f"{section}.{f.name}" for f in dataclasses.fields(obj))
            raise ValueError(f"--set: unknown field {name!r}; valid {section} fields: {valid}")
        if not sep:
            raise ValueError(f"--set {item!r} must look like FIELD=VALUE")
        current = getattr(obj, field)
        cast = _cast(item, value, _caster(current), type(current).__name__)
        obj = dataclasses.replace(obj, **{field: cast})
    return obj, rest


def run_record(cfg: "TrainConfig", hp: "Hyperparams") -> dict[str, dict]:
    """A method's ``{"config": ..., "hparams": ...}`` as ``run_config.json`` keeps it: JSON
    types only (tuples as lists, every hyperparameter a float)."""
    hparams = jax.tree_util.tree_map(float, dataclasses.asdict(hp))
    return json.loads(json.dumps({"config": dataclasses.asdict(cfg), "hparams": hparams}))


def override_fields(cfg: "TrainConfig", hp: "Hyperparams") -> list[str]:
    """Every name ``--set`` takes: config fields, hyperparameters, and ``teacher.<field>``."""
    teacher = [f"teacher.{f.name}" for f in dataclasses.fields(hp.teacher)]
    hp_fields = [f.name for f in dataclasses.fields(hp) if f.name != "teacher"]
    return sorted(f.name for f in dataclasses.fields(cfg)) + sorted(hp_fields) + teacher


def apply_overrides(
    cfg: TrainConfig, hp: Hyperparams, items: list[str]
) -> tuple[TrainConfig, Hyperparams]:
    """Apply ``FIELD=VALUE`` overrides (the CLIs' ``--set``) to the config, the hyperparameters
    or the teacher's parameters (``teacher.mistake_prob=0.1``), each value parsed by its
    field's type (``128,128`` for layer sizes; ``true``/``false``, ``1``/``0`` or ``yes``/``no``
    for switches; ``inf`` for floats).

    Returns ``(cfg, hp)``; raises ``ValueError`` with one sentence for a malformed item, an
    unknown field or a value of the wrong type."""
    cfg_fields = {f.name for f in dataclasses.fields(cfg)}
    hp_fields = {f.name for f in dataclasses.fields(hp)} - {"teacher"}
    teacher_fields = {f.name for f in dataclasses.fields(hp.teacher)}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--set {item!r} must look like FIELD=VALUE")
        if name in cfg_fields:
            current = getattr(cfg, name)  # layer sizes: --set disc_hidden=128,128
            value = _cast(item, value, _caster(current), type(current).__name__)
            if name == "eval_points" and value == 0:
                raise ValueError("--set eval_points=0 (no evaluation) is for benchmarks only")
            cfg = dataclasses.replace(cfg, **{name: value})
        elif name in hp_fields:
            hp = hp.replace(**{name: _cast(item, value, float, "float")})
        elif name.startswith("teacher.") and name.removeprefix("teacher.") in teacher_fields:
            field = name.removeprefix("teacher.")
            teacher = hp.teacher.replace(**{field: _cast(item, value, float, "float")})
            hp = hp.replace(teacher=teacher)
        else:
            valid = ", ".join(override_fields(cfg, hp))
            raise ValueError(f"--set: unknown field {name!r}; valid fields: {valid}")
    return cfg, hp


def check_grad_penalty_scale(config: TrainConfig, scales) -> None:
    """Raise ``ValueError`` where ``scales`` (values of ``Hyperparams.disc_grad_penalty_scale``)
    would scale a penalty that ``config`` does not compute (``disc_grad_penalty`` 0)."""
    if config.disc_grad_penalty == 0 and any(float(v) != 1.0 for v in scales):
        raise ValueError(
            "disc_grad_penalty_scale multiplies disc_grad_penalty, which is 0 here, so the "
            "penalty is not computed: set disc_grad_penalty to the weight it scales"
        )


# Fields that a record written before they existed lacks, with the value that reproduces the
# code it ran, where that is not today's default (every other field was added with its old
# behaviour as its default).
LEGACY_VALUES = {"bt_epoch_steps": "capacity"}
NO_FIELD = object()  # a field no config dataclass has: equals nothing


def legacy_value(part: str, field: str):
    """The value a run recorded before ``field`` of ``part`` (``"config"`` or ``"hparams"``)
    existed ran with; a sentinel that equals nothing for a field no dataclass has."""
    if field in LEGACY_VALUES:
        return LEGACY_VALUES[field]
    return default_record()[part].get(field, NO_FIELD)


@functools.cache
def default_record() -> dict[str, dict]:
    """``run_record`` of today's default config and hyperparameters."""
    return run_record(TrainConfig(), Hyperparams())


def with_legacy_fields(stored: Any, given: Any) -> Any:
    """``stored`` (a run record, as ``run_config.json`` holds it), with each ``config`` or
    ``hparams`` field (also of a sweep's ``hparams_per_dataset``) that it lacks and ``given``
    holds at the value the older code ran with (``legacy_value``) taken from ``given``, at any
    depth: ``--resume`` of a run begun before a field was added compares equal where the field
    keeps the old behaviour."""
    if not (isinstance(stored, dict) and isinstance(given, dict)):
        return stored
    out = dict(stored)
    for key, value in given.items():
        if key not in out or not isinstance(out[key], dict) or not isinstance(value, dict):
            continue
        if key in ("config", "hparams"):
            out[key] = _filled(key, out[key], value)
        elif key == "hparams_per_dataset":
            out[key] = {d: _filled("hparams", h, value.get(d, {})) for d, h in out[key].items()}
        else:
            out[key] = with_legacy_fields(out[key], value)
    return out


def _filled(part: str, stored: dict, given: dict) -> dict:
    """``stored`` with each field of ``given`` that it lacks, where ``given`` has the value the
    older code ran with."""
    missing = {k: v for k, v in given.items() if k not in stored and v == legacy_value(part, k)}
    return {**stored, **missing}
