"""Typed, frozen configuration: static sizes and loop counts apart from traced hyperparameters.

``TrainConfig`` fields fix shapes and loop counts (changing one recompiles). ``Hyperparams``
fields are traced arrays inside ``train``, so ``jax.vmap`` sweeps them like seeds.
Presets follow the paper's Tables 6-9 where the paper gives a value; GridWorld values are ours
(the paper gives none) and are documented beside each field.
"""

import dataclasses
import math

import flax.struct
import jax.numpy as jnp

from envs import DMC_TASKS
from pail_jax.teacher import TeacherParams

METHODS = ("pail", "mce_irl", "sac")
QUERY_SAMPLERS = ("uniform", "disagreement", "entropy")
QUERY_POOLS = ("all", "augmented")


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
    # Envs (of n_envs, the first ones) that act by tanh of the mean after warmup, so that the
    # replay also holds states where the evaluation policy stalls (ours; the paper samples).
    mean_action_envs: int = 0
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
    reward_offset: float = 0.0  # added to r_d for SAC (Eq. 7 is shift-invariant)
    # Preference reward (Table 7).
    reward_hidden: tuple[int, ...] = (256, 256, 256)
    n_reward_members: int = 3
    bt_batch: int = 128
    bt_max_epochs: int = 100
    bt_target_accuracy: float = 0.97  # early stop, as in B-Pref
    segment_length: int = 100
    queries_initial: int = 10  # uniform from D^d before training
    queries_per_round: int = 5  # by query_sampler after each augmentation
    query_sampler: str = "disagreement"
    query_candidates: int = 10  # candidates per query for disagreement / entropy
    # Where the first segment of each pair after an augmentation comes from: "all" of D^d (the
    # paper's D^d + D^aug), or "augmented": the augmented trajectories only (ours; the second
    # segment still comes from all of D^d).
    query_pool: str = "all"
    # Demonstration augmentation (Section 4.3, Appendix D.5).
    aug_every_env_steps: int = 100_000
    aug_m: int = 3
    aug_recent: int = 50  # M: the latest M finished trajectories
    n_demos: int = 10
    # Evaluation and logging.
    n_eval_envs: int = 100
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
        if self.method != "pail":
            return 0
        return (self.n_iterations - 1) // self.aug_every_iterations

    @property
    def total_queries(self) -> int:
        if self.method != "pail":
            return 0
        return self.queries_initial + self.n_aug_rounds * self.queries_per_round

    @property
    def demo_capacity(self) -> int:
        return self.n_demos + self.n_aug_rounds * self.aug_m

    def validate(self) -> None:
        """Raise ``ValueError`` naming the field and the expected value; called before compiling."""
        if self.method not in METHODS:
            raise ValueError(f"unknown method {self.method!r}; valid methods: {', '.join(METHODS)}")
        if self.query_pool not in QUERY_POOLS:
            raise ValueError(
                f"unknown query_pool {self.query_pool!r}; valid pools: {', '.join(QUERY_POOLS)}"
            )
        if self.query_sampler not in QUERY_SAMPLERS:
            raise ValueError(
                f"unknown query_sampler {self.query_sampler!r}; "
                f"valid samplers: {', '.join(QUERY_SAMPLERS)}"
            )
        if self.n_envs <= 0 or self.total_env_steps % self.n_envs:
            raise ValueError(
                f"n_envs={self.n_envs} must be positive and divide "
                f"total_env_steps={self.total_env_steps}"
            )
        if self.n_iterations % self.iterations_per_chunk:
            raise ValueError(
                f"iterations_per_chunk={self.iterations_per_chunk} must divide the "
                f"{self.n_iterations} iterations (total_env_steps / n_envs)"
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
        if self.warmup_env_steps < max(self.sac_batch, self.disc_batch):
            raise ValueError(
                f"warmup_env_steps={self.warmup_env_steps} must be >= the SAC and discriminator "
                f"batch sizes ({self.sac_batch}, {self.disc_batch})"
            )
        if self.method == "pail" and self.aug_recent < self.aug_m:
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

    def as_arrays(self) -> "Hyperparams":
        """Every leaf as a float32 array (so traced sweeps and defaults compile alike)."""
        import jax

        return jax.tree_util.tree_map(lambda x: jnp.asarray(x, jnp.float32), self)


def method_hyperparams(method: str, hparams: Hyperparams) -> Hyperparams:
    """MCE-IRL is PAIL with ``beta = inf`` (uniform rho), no queries and no augmentation."""
    if method == "mce_irl":
        return hparams.replace(beta=math.inf)
    return hparams


def gridworld_preset(method: str = "pail") -> tuple[TrainConfig, Hyperparams]:
    """GridWorld (Appendix D.1): 1e5 env steps, 500 queries, state-only discriminator.

    Our choices, where the paper is silent (GridWorld has no table): 10 envs per seed, 2
    discriminator and 5 SAC updates per iteration (2e4 and 5e4 in all; with 1 discriminator
    update the out rate was 6.6-8.7 %, README), discount 0.95 (100-step
    episodes, targets at most ~25 steps away), augmentation every 1e4 env steps (9 rounds inside
    training), 140 initial + 9 x 40 = 500 queries, 2x128 actor and critic (Table 9's MuJoCo
    size; over 10 seeds 3.20 % out against 5.65 % with 2x64, at the same arrival rate, README),
    a 64-unit reward network (4-d observations), a 2x128 discriminator (Table 8's size; over
    10 seeds it left the boundary less than 2x64 at the same arrival rate: 5.65 % out against
    7.20 %, README),
    fixed alpha 0.01, discriminator lr 3e-4, reward-model lr 1e-3, and beta = 5 on GridWorld's
    preference returns (``experiments.sweep`` over beta: lower beta arrives more often and
    leaves the boundary more often; README).
    """
    cfg = TrainConfig(
        task="gridworld",
        method=method,
        total_env_steps=100_000,
        n_envs=10,
        iterations_per_chunk=500,
        warmup_env_steps=2_000,
        n_disc_updates=2,
        n_policy_updates=5,
        discount=0.95,
        actor_hidden=(128, 128),
        critic_hidden=(128, 128),
        sac_batch=256,
        disc_hidden=(128, 128),
        disc_batch=256,
        disc_state_only=True,
        reward_bound=1.0,
        reward_hidden=(64, 64),
        bt_batch=64,
        bt_max_epochs=25,
        segment_length=100,
        queries_initial=140,
        queries_per_round=40,
        aug_every_env_steps=10_000,
        aug_m=3,
        aug_recent=50,
        n_demos=600,
        n_eval_envs=200,
    )
    hp = method_hyperparams(method, Hyperparams(beta=5.0, alpha=0.01, lr_disc=3e-4, lr_reward=1e-3))
    return cfg, hp


def expert_preset(task: str) -> tuple[TrainConfig, Hyperparams]:
    """SAC on the oracle reward, for the experts whose snapshots make the L/M/H datasets.

    Ours (the paper's experts come from its codebases): 2x256 networks, lr 3e-4, batch 256,
    automatic temperature from alpha 1, 32 envs with 16 updates per vectorised step (0.5 updates
    per env step), 1.5e6 env steps in 25 chunks (one policy snapshot per chunk), 1e6 replay.
    """
    cfg = TrainConfig(
        task=task,
        method="sac",
        total_env_steps=1_500_000,
        n_envs=32,
        iterations_per_chunk=1875,
        warmup_env_steps=10_000,
        n_policy_updates=16,
        scan_updates=True,
        actor_hidden=(256, 256),
        critic_hidden=(256, 256),
        sac_batch=256,
        auto_alpha=True,
        discount=0.99,
        replay_capacity=1_000_000,
        disc_batch=256,
        aug_every_env_steps=1_500_000,
        n_demos=0,
        n_eval_envs=10,
        log_episodes=True,
    )
    hp = Hyperparams(alpha=1.0, lr_actor=3e-4, lr_critic=3e-4, lr_alpha=3e-4)
    return cfg, hp


# Table 6: entropy coefficient beta per task and dataset.
BETA = {
    ("ant", "L"): 50, ("ant", "M"): 50, ("ant", "H"): 50,
    ("halfcheetah", "L"): 50, ("halfcheetah", "M"): 20, ("halfcheetah", "H"): 15,
    ("hopper", "L"): 50, ("hopper", "M"): 50, ("hopper", "H"): 45,
    ("humanoid", "L"): 50, ("humanoid", "M"): 50, ("humanoid", "H"): 50,
    ("walker2d", "L"): 45, ("walker2d", "M"): 7, ("walker2d", "H"): 50,
    ("cheetah_run", "M"): 50, ("quadruped_walk", "M"): 25, ("walker_walk", "M"): 50,
}  # fmt: skip


HALF_DISC = {("halfcheetah", "M"), ("halfcheetah", "H")}


def locomotion_preset(
    task: str, method: str = "pail", dataset: str = "M"
) -> tuple[TrainConfig, Hyperparams]:
    """MuJoCo and DMC tasks: the paper's protocol (Section 5.3, Appendix D.5, Tables 6-9).

    10 initial demonstrations, 60 queries (15 uniform from D^d, then 5 by disagreement after
    each of the 9 augmentations), the 3 best ring trajectories by r^p every 1e5 env steps,
    1e6 env steps, segments of 100 (MuJoCo) / 50 (DMC), beta of Table 6; discriminator 2x128
    (2x256 DMC), weight decay 1e-3, batch 5000, lr 1e-4 (Table 8); reward model 3 x 3x256 tanh,
    batch 128, lr 3e-4 (Table 7); SAC 2x128 (2x1024 DMC), batch 256, lr 1e-3 (Table 9).

    Ours, where the paper is silent or where GPU speed asks: 32 envs per seed with 16
    discriminator and 16 SAC updates per vectorised step (the paper's n_disr = n_policy = 1 at
    0.5 updates per env step), automatic SAC temperature (the paper's fixed alpha has no value),
    and r_d + 1 as the SAC reward (r_d in (-1, 1); Eq. 7 is shift-invariant, and a positive
    reward keeps the policy from learning to end episodes early). The preference return of Eq. 5
    is undiscounted (gamma = 1; the paper gives no value): at 0.99 every trajectory longer than
    ~300 steps has nearly the same r^p(tau), so a demonstration that falls at step 450 weighs as
    much as one that runs 1000 steps (measured on hopper M, 2026-12-13: weight entropy ln(37),
    i.e. uniform rho, and Pearson(r^p, oracle return) = -0.09 over the 37 demonstrations).
    HalfCheetah M and H keep the paper's 1 : 2 ratio of discriminator to SAC updates
    (Appendix D.5): 8 discriminator updates per 16 SAC updates (``HALF_DISC``).
    """
    dmc = task in DMC_TASKS
    cfg = TrainConfig(
        task=task,
        method=method,
        total_env_steps=1_000_000,
        n_envs=32,
        iterations_per_chunk=3125,  # 1e5 env steps: one eval per augmentation round
        warmup_env_steps=10_000,
        # The paper's n_disr = 1, n_policy = 2 for HalfCheetah M and H (Appendix D.5).
        n_disc_updates=8 if (task, dataset) in HALF_DISC else 16,
        n_policy_updates=16,
        scan_updates=True,
        actor_hidden=(1024, 1024) if dmc else (128, 128),
        critic_hidden=(1024, 1024) if dmc else (128, 128),
        sac_batch=256,
        auto_alpha=True,
        discount=0.99,
        replay_capacity=1_000_000,
        disc_hidden=(256, 256) if dmc else (128, 128),
        disc_batch=5000,
        reward_bound=1.0,
        reward_offset=1.0,
        reward_hidden=(256, 256, 256),
        n_reward_members=3,
        bt_batch=128,
        segment_length=50 if dmc else 100,
        queries_initial=15,
        queries_per_round=5,
        aug_every_env_steps=100_000,
        aug_m=3,
        aug_recent=50,
        n_demos=10,
        n_eval_envs=10,
    )
    hp = Hyperparams(
        beta=float(BETA.get((task, dataset), 50)),
        pref_discount=1.0,
        alpha=0.2,
        lr_actor=1e-3,
        lr_critic=1e-3,
        lr_disc=1e-4,
        lr_reward=3e-4,
    )
    return cfg, method_hyperparams(method, hp)


def _cast(item: str, value: str, cast, kind: str):
    """``cast(value)`` for the override ``item``; a one-sentence error if it does not parse."""
    try:
        return cast(value)
    except ValueError:
        raise ValueError(f"--set {item!r}: {value!r} is not a {kind}") from None


def apply_overrides(
    cfg: TrainConfig, hp: Hyperparams, items: list[str]
) -> tuple[TrainConfig, Hyperparams]:
    """Apply ``FIELD=VALUE`` overrides (the CLIs' ``--set``) to the config or the
    hyperparameters, each value parsed by its field's type (``128,128`` for layer sizes).

    Returns ``(cfg, hp)``; raises ``ValueError`` with one sentence for a malformed item, an
    unknown field or a value of the wrong type."""
    cfg_fields = {f.name for f in dataclasses.fields(cfg)}
    hp_fields = {f.name for f in dataclasses.fields(hp)} - {"teacher"}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--set {item!r} must look like FIELD=VALUE")
        if name in cfg_fields:
            kind = type(getattr(cfg, name))
            if kind is bool:
                cast = lambda v: v.lower() in ("1", "true", "yes")
            elif kind is tuple:  # layer sizes: --set disc_hidden=128,128
                cast = lambda v: tuple(int(x) for x in v.split(","))
            else:
                cast = kind
            cfg = dataclasses.replace(cfg, **{name: _cast(item, value, cast, kind.__name__)})
        elif name in hp_fields:
            hp = hp.replace(**{name: _cast(item, value, float, "float")})
        else:
            valid = sorted(cfg_fields) + sorted(hp_fields)
            raise ValueError(f"--set: unknown field {name!r}; valid fields: {', '.join(valid)}")
    return cfg, hp
