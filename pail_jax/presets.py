"""Per-task presets: the paper's Tables 6-9 where the paper gives a value, ours elsewhere
(documented beside each value). ``PRESETS[task](method, dataset) -> (TrainConfig, Hyperparams)``;
``DATASETS[task]`` lists the task's datasets.
"""

import dataclasses
from collections.abc import Callable

from pail_jax.algorithms.methods import method_spec
from pail_jax.config import Hyperparams, TrainConfig
from pail_jax.tasks import DATASETS as DATASETS
from pail_jax.tasks import DMC_TASKS, MUJOCO_TASKS


def check_dataset(task: str, dataset: str) -> None:
    """``ValueError`` (one sentence naming the valid ones) unless ``task`` has ``dataset``."""
    if dataset not in DATASETS[task]:
        raise ValueError(
            f"unknown dataset {dataset!r} for {task}; valid datasets: {', '.join(DATASETS[task])}"
        )


def method_preset(cfg: TrainConfig, hp: Hyperparams) -> tuple[TrainConfig, Hyperparams]:
    """A task preset's values changed where ``cfg.method`` differs from PAIL, then the method's
    fixed hyperparameters (``MethodSpec.hyperparams``).

    AIRL (SSRR's first stage; SSRR runs it with TRPO, a 32x32 policy and 10 discriminator steps
    per 1e4 env steps): state-only g and h of the task's discriminator size, SAC and schedule as
    PAIL's but with the automatic temperature from alpha = 1 (AIRL's logit f - log pi: with
    GridWorld's fixed alpha = 0.01 the policy's entropy fell to -99 within 40 000 env steps,
    its log pi outgrew f and the discriminator's loss reached 5e6; automatic from 0.01 the
    entropy fell to -10 to -13 before the temperature caught up and the loss reached 200-24 000,
    where from 1 it stayed at its target of -2 and the loss at about 2, and the policy arrived
    at 66.6 % against 42.5 % over seeds 0-2: ``results/sweeps/gridworld-airl-alpha.jsonl``),
    demonstration transitions uniform over pairs. SSRR's last stage: three state-only
    2x256 ReLU reward nets (SSRR's), SAC as PAIL's for the same 1e6 env steps (SSRR's own runs
    are 1-2e6 steps with per-task alpha and gamma).

    SAIL-SAC (SAIL's code, ``yunke-wang/SAIL``): reward ``5 sigmoid(f)`` (no offset), gradient
    penalty 10, no weight decay, discriminator lr 3e-4, soft weights with the cubic threshold
    schedule from ``t0 = 0.1 T`` (SAIL's "10 % warm-up") over the run's ``T`` env steps. Ours:
    the task's discriminator size and batch (SAIL's is 2x100, batch 256).
    """
    if cfg.method == "sail_sac":
        cfg = dataclasses.replace(
            cfg, disc_output="sigmoid", reward_bound=5.0, reward_offset=0.0, disc_grad_penalty=10.0
        )
        T = float(cfg.total_env_steps)
        hp = hp.replace(disc_weight_decay=0.0, lr_disc=3e-4, sail_t0=0.1 * T, sail_horizon=T)
    if cfg.method in ("pebble", "bc_pebble"):
        cfg, hp = pebble_schedule(cfg, hp)
    if cfg.method == "ailp":
        cfg = ailp_schedule(cfg)
    if cfg.method == "airl":
        cfg = dataclasses.replace(
            cfg, disc_objective="airl", auto_alpha=True, disc_grad_penalty=0.0
        )
        hp = hp.replace(alpha=1.0)
    if cfg.method == "ssrr":
        cfg = dataclasses.replace(
            cfg,
            reward_state_only=True,
            reward_hidden=(256, 256),
            reward_hidden_activation="relu",
            reward_output_activation="linear",
            n_reward_members=3,
        )
    spec = method_spec(cfg.method)
    if not spec.discriminator:  # no discriminator phase: its penalty's field would mislead
        cfg = dataclasses.replace(cfg, disc_grad_penalty=0.0)
    return cfg, spec.hyperparams(hp)


def scale_queries(cfg: TrainConfig, queries: int) -> TrainConfig:
    """PAIL's query schedule of ``cfg`` scaled to a budget of ``queries`` (the paper's Table 3:
    1 400; Figure 5's query counts; the paper gives no schedule for them): each round after an
    augmentation asks the preset's share of the budget, rounded down (``queries_per_round *
    queries // total``), and the first round the rest, so the preset's own budget gives the
    preset back (locomotion: 60 = 15 + 9 x 5; 20 = 11 + 9 x 1; a budget under 12, such as 2 or
    5, is all asked in the first round, the rounds after asking none). The first round draws
    distinct trajectory pairs of the ``n_demos`` initial demonstrations, at most ``n_demos **
    2``; where the rest would pass that, the rounds after take more (1 400 with 10
    demonstrations: 95 + 9 x 145, where the shares would give 347 + 9 x 117). The baselines'
    schedules then split the same budget their way (a tenth a session, ``pebble_schedule``,
    ``ailp_schedule``). Raises ``ValueError`` for a budget under 1."""
    pail = dataclasses.replace(cfg, method="pail")
    rounds, total = pail.n_aug_rounds, pail.total_queries
    if queries < 1:
        raise ValueError(f"--queries must be at least 1, got {queries}")
    per_round = 0
    if rounds:
        share = cfg.queries_per_round * queries // total
        per_round = max(share, -(-(queries - cfg.n_demos**2) // rounds))
        per_round = min(per_round, (queries - 1) // rounds)  # the first round asks one at least
    return dataclasses.replace(
        cfg, queries_initial=queries - rounds * per_round, queries_per_round=per_round
    )


def ailp_schedule(cfg: TrainConfig) -> TrainConfig:
    """AILP (Taranovic et al., ICLR 2023; no public code, and PAIL says only that it ran its own
    implementation with AILP's appendix's values): SAC against a logistic discriminator whose
    logit phi is the policy's reward, its loss plus ``pref_weight`` (lambda_p, traced: 1) times
    the Bradley-Terry loss of the answered queries with phi summed over each segment.

    Ours, where AILP's values could not be read: PAIL's query budget in ten sessions of uniform
    pairs over the ring of the latest ``aug_recent`` episodes (there is no ensemble to rank
    candidates by), the first at the end of the warm-up, then one every tenth of the run
    (GridWorld: 50 at 2 000 env steps, then every 10 000; locomotion: 6 at 20 000, then every
    100 000, PAIL's augmentation period); answered pairs in each discriminator update's
    preference term: 32 on locomotion (6 400 segment steps beside the batch's 10 000 pairs), 8
    on GridWorld (its 100-step segments would otherwise cost 12x its 512-pair batch); the task's
    discriminator size, batch, learning rate and weight decay, and its reward offset (the logit
    plus 1 on locomotion, as PAIL's r_d). Sessions fall on chunk ends, so chunks are 2 000 env
    steps on GridWorld and 20 000 elsewhere, and the locomotion warm-up is 20 000 env steps
    (PAIL's 10 000 is not a whole number of 32-env chunks)."""
    budget = dataclasses.replace(cfg, method="pail").total_queries
    per_session = max(budget // 10, 1)
    chunk = 2_000 if cfg.task == "gridworld" else 20_000
    return dataclasses.replace(
        cfg,
        disc_objective="logistic",
        disc_output="linear",
        disc_grad_penalty=0.0,
        disc_pref_batch=8 if cfg.task == "gridworld" else 32,
        iterations_per_chunk=chunk // cfg.n_envs,
        warmup_env_steps=max(cfg.warmup_env_steps, chunk),
        query_every_env_steps=cfg.total_env_steps // 10,
        queries_initial=per_session,
        queries_per_round=per_session,
        query_budget=budget,
        query_sampler="uniform",
    )


def pebble_schedule(cfg: TrainConfig, hp: Hyperparams) -> tuple[TrainConfig, Hyperparams]:
    """PEBBLE as B-Pref runs it (``rll-research/BPref``): 1 000 random steps, then unsupervised
    k-NN (k = 5) exploration, then a first uniform session, the critic reset and 100 SAC
    updates; a disagreement session (of 10x uniform candidates, over the latest 100 episodes)
    every ``query_every_env_steps`` until the budget is asked. The reward model is 3 members
    of LeakyReLU layers with a tanh output, Adam 3e-4, batch 128, at most 200 epochs per fit;
    the layers are the task's (3x256 on locomotion, B-Pref's; 2x64 on GridWorld, PAIL's
    GridWorld model: with B-Pref's 3x256 one 5-seed GridWorld run spent 3-7 min per session on
    the 2-core CPU, over an hour in all).

    GridWorld (1e5 steps) takes config/train_PEBBLE.yaml's 5 000 unsupervised steps and a
    session every 5 000; the locomotion tasks take B-Pref's DMC scripts' 9 000 and 20 000 (the
    values SPEC recommends for a 60-query budget), with 40 envs per seed and 20 SAC updates
    per vectorised step (PAIL's 0.5 per env step; 32 envs do not divide the schedule).

    Ours: a tenth of PAIL's query budget per session (B-Pref's first session ignores the
    budget, so PAIL must have made sessions this small), chunks that end where sessions fall
    (1 000 env steps on GridWorld, 10 000 elsewhere), and the task's SAC (PAIL's, so that the
    two differ only in the reward). BC-PEBBLE (``bc_pebble``) takes the same schedule, 10 000
    behaviour-cloning steps of batch 256 at the actor's learning rate first, and a replay large
    enough for the demonstrations and the whole run."""
    budget = dataclasses.replace(cfg, method="pail").total_queries
    per_session = max(budget // 10, 1)
    if cfg.task == "gridworld":
        n_envs, updates, unsup, every, chunk = cfg.n_envs, cfg.n_policy_updates, 5_000, 5_000, 1_000
    else:
        n_envs, updates, unsup, every, chunk = 40, 20, 9_000, 20_000, 10_000
    cfg = dataclasses.replace(
        cfg,
        n_envs=n_envs,
        n_policy_updates=updates,
        iterations_per_chunk=chunk // n_envs,
        warmup_env_steps=1_000,
        unsup_env_steps=unsup,
        knn_k=5,
        query_every_env_steps=every,
        queries_initial=per_session,
        queries_per_round=per_session,
        query_budget=budget,
        query_sampler="disagreement",
        query_candidates=10,
        aug_recent=100,
        reset_updates=100,
        reward_hidden_activation="leaky_relu",
        reward_output_activation="tanh",
        n_reward_members=3,
        bt_batch=128,
        bt_max_epochs=200,
    )
    if cfg.method == "bc_pebble":
        # BC-PEBBLE: the demonstrations' transitions go into the replay first, so it holds
        # them and every env step without wrapping (B-Pref's buffer never wraps).
        episode = 100 if cfg.task == "gridworld" else 1_000
        cfg = dataclasses.replace(cfg, replay_capacity=cfg.total_env_steps + cfg.n_demos * episode)
    return cfg, hp.replace(lr_reward=3e-4)


def gridworld_preset(
    method: str = "pail", queries: int | None = None
) -> tuple[TrainConfig, Hyperparams]:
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
    cfg = cfg if queries is None else scale_queries(cfg, queries)
    return method_preset(cfg, Hyperparams(beta=5.0, alpha=0.01, lr_disc=3e-4, lr_reward=1e-3))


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

# DAC's gradient penalty on the discriminator (Kostrikov et al. 2019, weight 10), per task,
# where a controlled run (one change, the same seeds, 2026-12-23) showed it helps:
# halfcheetah M 0.97 +- 0.04 against 0.53 +- 0.25 (results/halfcheetah-M-gp10/ against
# halfcheetah-M-1to2/), walker2d M 0.91 +- 0.04 against 0.63 +- 0.16 (walker2d-M-gp10/ against
# walker2d-M/), hopper L 0.88 +- 0.08 against 0.77 +- 0.23 (hopper-L-gp10/ against hopper-L/),
# hopper M 0.97 +- 0.01 against 0.87 +- 0.09 (hopper-M-gp10/ against hopper-M/), and on
# cheetah_run M (2026-12-24) 0.75 +- 0.03 against 0.72 +- 0.05 (cheetah_run-M-gp10/ against
# cheetah_run-M/; within seed noise, taken for its higher mean and smaller spread: 3 of 5 seeds
# higher over the last 3 evaluations). Without it the
# tanh output sat at -0.9 to -1.0 on the agent's samples for the first 1e5 steps, so SAC's
# r_d + 1 was near 0 wherever the agent went. The task's other datasets take its value untested,
# except those in NO_GRAD_PENALTY; walker_walk and quadruped_walk, GridWorld (where it cost
# arrival, results/gridworld-gp*) and humanoid and ant have none.
GRAD_PENALTY = {"cheetah_run": 10.0, "halfcheetah": 10.0, "hopper": 10.0, "walker2d": 10.0}
# Cells where the controlled run showed the penalty hurts: hopper H 0.79 +- 0.25 with it against
# 0.93 +- 0.05 without (hopper-H-gp10/ against hopper-H/; two of five seeds fell in the last
# 3e5 steps, to 345 and 1 109, where without it no chunk-end evaluation after 5e5 steps was
# under 2 050).
NO_GRAD_PENALTY = {("hopper", "H")}


def grad_penalty(task: str, dataset: str) -> float:
    """The preset's discriminator gradient-penalty weight for a cell (``GRAD_PENALTY`` less
    ``NO_GRAD_PENALTY``)."""
    return 0.0 if (task, dataset) in NO_GRAD_PENALTY else GRAD_PENALTY.get(task, 0.0)


def locomotion_preset(
    task: str, method: str = "pail", dataset: str = "M", queries: int | None = None
) -> tuple[TrainConfig, Hyperparams]:
    """MuJoCo and DMC tasks: the paper's protocol (Section 5.3, Appendix D.5, Tables 6-9).

    10 initial demonstrations, 60 queries (15 uniform from D^d, then 5 by disagreement after
    each of the 9 augmentations), the 3 best ring trajectories by r^p every 1e5 env steps,
    1e6 env steps, 10 deterministic evaluation episodes every 2e4 env steps (the final number
    is the mean of the last 3 chunk-end evaluations, 1e5 apart), segments of 100 (MuJoCo) /
    50 (DMC), beta of Table 6; discriminator 2x128 (2x256 DMC), weight decay 1e-3, batch 5000,
    lr 1e-4 (Table 8); reward model 3 x 3x256 tanh, batch 128, lr 3e-4 (Table 7); SAC 2x128
    (2x1024 DMC), batch 256, lr 1e-3 (Table 9).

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
    (Appendix D.5): 8 discriminator updates per 16 SAC updates (``HALF_DISC``; methods without
    the discriminator keep 16, which they do not use). HalfCheetah's,
    hopper's, walker2d's and cheetah_run's discriminators take DAC's gradient penalty of
    weight 10 (``GRAD_PENALTY``), but hopper H (``NO_GRAD_PENALTY``), the other tasks none.
    """
    dmc = task in DMC_TASKS
    uses_disc = method_spec(method).discriminator
    cfg = TrainConfig(
        task=task,
        method=method,
        total_env_steps=1_000_000,
        n_envs=32,
        iterations_per_chunk=3125,  # 1e5 env steps: one eval per augmentation round
        warmup_env_steps=10_000,
        # The paper's n_disr = 1, n_policy = 2 for HalfCheetah M and H (Appendix D.5); a method
        # without the discriminator keeps 16, so that its L, M and H share one configuration
        # (one program: make table LANES=1, BC-PEBBLE)
        n_disc_updates=8 if (task, dataset) in HALF_DISC and uses_disc else 16,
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
        disc_grad_penalty=grad_penalty(task, dataset),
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
    cfg = cfg if queries is None else scale_queries(cfg, queries)
    cfg, hp = method_preset(cfg, hp)
    return dataclasses.replace(cfg, eval_points=eval_points_every(cfg, LOCOMOTION_EVAL_EVERY)), hp


# Locomotion evaluations every 2e4 env steps (a chunk's K points in one batched rollout at its
# end: on a GPU, where a step of 10 or 50 envs costs the same, K points cost one rollout).
LOCOMOTION_EVAL_EVERY = 20_000


def eval_points_every(cfg: TrainConfig, env_steps: int) -> int:
    """``eval_points`` that evaluate every ``env_steps`` env steps, where the chunk holds a
    whole number of such stretches of whole iterations; else 1 (one evaluation per chunk)."""
    chunk = cfg.n_envs * cfg.iterations_per_chunk
    k = chunk // env_steps
    if k > 1 and chunk % env_steps == 0 and cfg.iterations_per_chunk % k == 0:
        return k
    return 1


# ``PRESETS[task](method, dataset, queries=None)``: ``queries`` scales the preset's query budget
# (``scale_queries``; None: the preset's own).
PRESETS: dict[str, Callable[..., tuple[TrainConfig, Hyperparams]]] = {
    "gridworld": lambda method, dataset, queries=None: gridworld_preset(method, queries),
    **{
        t: (lambda m, dataset, queries=None, t=t: locomotion_preset(t, m, dataset, queries))
        for t in (*MUJOCO_TASKS, *DMC_TASKS)
    },
}


def check_queries(cfg: TrainConfig, queries: int | None, who: str) -> None:
    """``ValueError`` where ``cfg`` (a preset scaled to ``queries``, then overridden) no longer
    asks ``queries``: ``--steps`` or a ``--set`` of the schedule changed its rounds."""
    if queries is not None and cfg.total_queries != queries:
        raise ValueError(
            f"--queries {queries}: {who} would ask {cfg.total_queries} (the schedule is scaled "
            "on the preset's steps and rounds, which --steps or a --set of the schedule changed)"
        )


def preset(
    task: str, method: str, dataset: str = "M", queries: int | None = None
) -> tuple[TrainConfig, Hyperparams]:
    """``PRESETS[task](method, dataset, queries)``, refusing a query budget (``ValueError``) for
    a method that asks no preference queries."""
    if queries is not None and not method_spec(method).preferences:
        raise ValueError(f"--queries: method {method!r} asks no preference queries")
    return PRESETS[task](method, dataset, queries)
