"""Shared fixtures: one tiny GridWorld run configuration whose compiled functions every
train-step test reuses (CPU compiles are slow on the 2-core CI machine)."""

import dataclasses
import os
import pathlib
import tempfile
from collections.abc import Callable

# One persistent XLA compilation cache for the whole test run, shared by the pytest-xdist
# workers (one id per run) and inherited by the subprocess tests (test_resume, test_train,
# test_labelling), which compile the same GridWorld programs again.
os.environ.setdefault(
    "JAX_COMPILATION_CACHE_DIR",
    os.path.join(tempfile.gettempdir(), "pail-jax-xla-" + os.environ["PYTEST_XDIST_TESTRUNUID"])
    if "PYTEST_XDIST_TESTRUNUID" in os.environ
    else tempfile.mkdtemp(prefix="pail-jax-xla-"),
)
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "0")
# XLA:CPU compiles the suite's programs with LLVM optimisation level 1 and the fusion emitters
# off: a tiny hopper expert's init compiled in 16 s instead of 26-29 and its chunk in 25 s
# instead of 41-46, the tiny GridWorld init in 6 s instead of 18 and its chunk in 15 instead of
# 20, each running as fast (2-core CPU, 2026-12-17, docs/testing.md). Test programs only: runs
# keep XLA's defaults. Set before jax starts, so the workers and the subprocess tests (which
# inherit the environment) compile alike.
os.environ["XLA_FLAGS"] = " ".join(
    [os.environ.get("XLA_FLAGS", ""), "--xla_backend_optimization_level=1",
     "--xla_cpu_use_fusion_emitters=false"]
).strip()  # fmt: skip

import jax
import jax.numpy as jnp
import pytest

from envs.gridworld import GridWorld, GridWorldConfig
from pail_jax.config import Hyperparams, TrainConfig
from pail_jax.rollout import rollout

TINY_ENV = GridWorldConfig(episode_length=20)

# Worker-seconds per test file in a full run (``--durations=0``, summed per file; 2-core CPU,
# 2026-12-17, docs/testing.md). ``make test`` hands whole files to its two workers
# (``--dist loadfile``) in collection order (``--no-loadscope-reorder``), so the dearest go
# first and the cheap ones fill in at the end: the longest-first rule. xdist's own order (most
# tests first) left test_expert_resume's one 210 s test for last, ~90 s after the other worker
# had finished. A file not listed counts 0 (it goes after these, in pytest's order).
FILE_SECONDS = {
    "test_envs.py": 484,
    "test_train.py": 223,
    "test_expert_resume.py": 208,
    "test_resume.py": 172,
    "test_labelling.py": 118,
    "test_hopper.py": 114,
    "test_pebble.py": 101,
    "test_ssrr.py": 95,
    "test_learning.py": 74,
    "test_dmc_equivalence.py": 42,
    "test_ailp.py": 33,
    "test_phases.py": 28,
    "test_queries.py": 19,
    "test_poses.py": 19,
    "test_buffers.py": 12,
    "test_docs.py": 8,
    "test_teacher.py": 7,
}


# ``PAIL_JAX_COMPILE_REPORT=DIR``: each pytest process appends, per test, the seconds jax spent
# tracing, lowering and compiling in that process and its persistent-cache hits and misses to
# ``DIR/<pid>.jsonl`` (docs/testing.md: where the suite's time goes). Subprocess runs are not
# counted: their time is their test's wall time less these.
_COMPILE_EVENTS = {
    "/jax/core/compile/jaxpr_trace_duration": "trace_s",
    "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower_s",
    "/jax/core/compile/backend_compile_duration": "compile_s",
}
_compile_report: dict[str, dict[str, float]] = {}


def _current_test() -> str:
    return os.environ.get("PYTEST_CURRENT_TEST", "(collection)").rsplit(" ", 1)[0]


def pytest_configure(config: pytest.Config) -> None:
    if not os.environ.get("PAIL_JAX_COMPILE_REPORT"):
        return
    from jax import monitoring

    def add(name: str, value: float) -> None:
        row = _compile_report.setdefault(_current_test(), {})
        row[name] = row.get(name, 0.0) + value

    def on_duration(event: str, duration: float, **_kw) -> None:
        if event in _COMPILE_EVENTS:
            add(_COMPILE_EVENTS[event], duration)
            if _COMPILE_EVENTS[event] == "compile_s":
                add("programs", 1.0)

    def on_event(event: str, **_kw) -> None:
        if event.startswith("/jax/compilation_cache/cache_"):
            add(event.rsplit("_", 1)[-1], 1.0)  # hits, misses

    monitoring.register_event_duration_secs_listener(on_duration)
    monitoring.register_event_listener(on_event)


def pytest_unconfigure(config: pytest.Config) -> None:
    folder = os.environ.get("PAIL_JAX_COMPILE_REPORT")
    if not folder or not _compile_report:
        return
    import json

    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, f"{os.getpid()}.jsonl"), "a") as f:
        for test, row in _compile_report.items():
            f.write(json.dumps({"test": test, **row}) + "\n")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Order the files by ``FILE_SECONDS``, dearest first (a stable sort: each file's tests keep
    their order)."""
    items.sort(key=lambda item: -FILE_SECONDS.get(item.path.name, 0))


def tiny_config(**overrides) -> TrainConfig:
    """60 iterations of 4 envs, 3 chunks, 2 augmentation rounds inside training."""
    cfg = TrainConfig(
        task="gridworld",
        method="pail",
        total_env_steps=240,
        n_envs=4,
        iterations_per_chunk=20,
        warmup_env_steps=40,
        n_policy_updates=2,
        scan_updates=True,  # one traced update of each: the tiny chunk compiled in 12 s, not 16
        actor_hidden=(16, 16),
        critic_hidden=(16, 16),
        sac_batch=32,
        disc_hidden=(16, 16),
        disc_batch=32,
        replay_capacity=200,
        reward_hidden=(16, 16),
        bt_batch=8,
        bt_max_epochs=3,
        segment_length=10,
        queries_initial=6,
        queries_per_round=4,
        query_candidates=3,
        aug_every_env_steps=80,
        aug_m=2,
        aug_recent=6,
        n_demos=8,
        n_eval_envs=8,
    )
    return dataclasses.replace(cfg, **overrides)


@pytest.fixture(scope="session")
def tiny_env() -> GridWorld:
    return GridWorld(TINY_ENV)


@pytest.fixture(scope="session")
def tiny_demos(tiny_env):
    """8 random-policy episodes of the tiny GridWorld as a padded demonstration batch."""
    act = lambda obs, k: jax.random.uniform(k, (obs.shape[0], 2), minval=-1, maxval=1)
    trajs, _ = rollout(tiny_env, act, jax.random.PRNGKey(123), 8)
    return trajs


@pytest.fixture(scope="session")
def tiny_hparams() -> Hyperparams:
    return Hyperparams(beta=1.0, alpha=0.05, lr_reward=1e-3)


@pytest.fixture(scope="session")
def tiny_trainer(tiny_env, tiny_demos, tiny_hparams):
    from pail_jax.train import make_train

    return make_train(tiny_config(), tiny_env, tiny_demos, tiny_hparams)


@pytest.fixture(scope="session")
def tiny_vmapped(tiny_trainer):
    """Compiled ``(init, chunk)`` over a seed axis, shared by every test that needs them."""
    from pail_jax.runner import compile_fns

    return compile_fns(tiny_trainer)


@pytest.fixture(scope="session")
def tiny_two_seed_run(tiny_trainer, tiny_vmapped):
    """Host-loop run of seeds [0, 1]: ``(final state, stacked metrics [n_chunks, 2])``."""
    from pail_jax.runner import commit

    init, chunk = tiny_vmapped
    state = init(
        jnp.stack([jax.random.PRNGKey(0), jax.random.PRNGKey(1)]), tiny_trainer.default_hparams
    )
    # committed as ``run_seeds`` commits its state: the chunk's program and persistent-cache
    # key are then those of the tests' runs through ``run_seeds``, which load it (15 s each)
    state = commit(state)
    history = []
    for c in range(tiny_trainer.config.n_chunks):
        state, m = chunk(state, jnp.int32(c))
        history.append(m)
    stacked = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *history)
    return state, stacked


def share_compiles(
    monkeypatch, module, program: Callable[[TrainConfig], TrainConfig] = lambda cfg: cfg
) -> tuple[dict, dict, dict]:
    """Let the CLI runs a test makes in one process share what a long-lived process would:
    ``envs.make`` one env per (task, solver), ``module.make_train`` one trainer per (config,
    hyperparameters) and ``runner.compile_fns`` one set of jitted functions per program,
    ``program(trainer.config)`` (CI time: building the env, tracing and loading the programs
    took 5-40 s a run). Returns the caches ``(envs, trainers, jitted)`` to inspect."""
    import envs
    from pail_jax import runner

    made, trainers, jitted = {}, {}, {}
    make_env, make_train, compile_fns = envs.make, module.make_train, runner.compile_fns

    def shared_env(name, solver=None):
        if (name, solver) not in made:
            made[name, solver] = make_env(name, solver)
        return made[name, solver]

    def shared_train(cfg, env, demos, hp):
        key = (cfg, repr(hp))
        if key not in trainers:
            trainers[key] = make_train(cfg, env, demos, hp)
        return trainers[key]

    def shared_fns(trainer, sharding=None, hparams_per_seed=False, demos_per_seed=False):
        key = (program(trainer.config), sharding, hparams_per_seed, demos_per_seed)
        if key not in jitted:
            jitted[key] = compile_fns(trainer, sharding, hparams_per_seed, demos_per_seed)
        return jitted[key]

    monkeypatch.setattr(envs, "make", shared_env)
    monkeypatch.setattr(module, "make_train", shared_train)
    monkeypatch.setattr(runner, "compile_fns", shared_fns)
    return made, trainers, jitted


def tensorboard_scalars(folder: pathlib.Path) -> dict[str, list[tuple[int, float]]]:
    """Every scalar of the TensorBoard event files in ``folder``, read back from the records
    (length, crc, Event proto, crc)."""
    from tensorboardX.proto import event_pb2

    out: dict[str, list[tuple[int, float]]] = {}
    for path in sorted(folder.glob("events.out.tfevents.*")):
        data, at = path.read_bytes(), 0
        while at < len(data):
            n = int.from_bytes(data[at : at + 8], "little")
            event = event_pb2.Event.FromString(data[at + 12 : at + 12 + n])
            at += 12 + n + 4
            for v in event.summary.value:
                out.setdefault(v.tag, []).append((event.step, v.simple_value))
    return out
