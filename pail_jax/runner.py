"""The thin host loop: seeds vmapped in one compiled program, one call per chunk.

``run_seeds`` compiles ``vmap(init)`` and ``vmap(chunk)`` once (the state is donated), then
calls the chunk function ``n_chunks`` times. Between chunks it fetches the chunk's metrics to
the host, updates a progress bar (env steps/s and ETA) and hands them to ``on_chunk``.
"""

import dataclasses
import datetime
import json
import pathlib
import signal
import sys
import time
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec
from tqdm import tqdm

from pail_jax.buffers import TrajectoryBatch
from pail_jax.config import Hyperparams
from pail_jax.metrics import keep_rows, read_jsonl, resume_conflict
from pail_jax.train import Trainer, TrainState, eval_starts


def seed_keys(seeds: list[int]) -> jax.Array:
    """One independent PRNG key per seed, ``[S, 2]``."""
    return jnp.stack([jax.random.PRNGKey(s) for s in seeds])


def commit(state: TrainState, sharding=None) -> TrainState:
    """``state`` committed to the devices of ``sharding`` (default: the first local device).
    A fresh state, a restored one (which can hold uncommitted leaves: the stand-ins for
    zero-size arrays) and a chunk's outputs then all call one compiled chunk: an uncommitted
    state lowers without input shardings, another program (and persistent-cache key)."""
    return jax.device_put(state, sharding or jax.local_devices()[0])


def seed_sharding(n_seeds: int, devices: list | None = None):
    """A ``NamedSharding`` of the leading seed axis over the local devices (a ``Mesh`` with one
    axis, ``seed``), or ``None`` with one device or when the seeds do not split evenly."""
    devices = jax.local_devices() if devices is None else devices
    if len(devices) < 2 or n_seeds % len(devices):
        return None
    mesh = Mesh(np.array(devices), ("seed",))
    return NamedSharding(mesh, PartitionSpec("seed"))


def compile_fns(
    trainer: Trainer, sharding=None, hparams_per_seed: bool = False, demos_per_seed: bool = False
):
    """``(init, chunk)`` jitted over a leading seed axis; ``chunk`` donates the state.
    ``init(keys [S, 2], hp)`` takes one ``Hyperparams`` for every seed, or with
    ``hparams_per_seed`` one per seed (leaves ``[S]``: a sweep, ``experiments.sweep``); with
    ``demos_per_seed``, ``init(keys, hp, demos)`` also takes a D^d per seed (``demos``
    leaves ``[S, n_demos, ...]``: datasets as lanes).

    With ``sharding`` (``seed_sharding``), every output (the state and the metrics, all with a
    leading seed axis) is laid out over the devices along that axis; each device runs its
    seeds and no data crosses devices inside a chunk.
    """
    out = {} if sharding is None else {"out_shardings": sharding}
    hp_axis = 0 if hparams_per_seed else None
    axes = (0, hp_axis, 0) if demos_per_seed else (0, hp_axis)
    init = jax.jit(jax.vmap(trainer.init, in_axes=axes), **out)
    chunk = jax.jit(jax.vmap(trainer.chunk, in_axes=(0, None)), donate_argnums=0, **out)
    return init, chunk


class HostFns(NamedTuple):
    """The jitted, seed-vmapped pieces of a chunk whose query rounds are answered on the host
    (``TrainConfig.host_queries``; see ``Trainer``)."""

    chunk_steps: Callable
    chunk_finish: Callable
    propose_initial: Callable
    propose_augmentation: Callable
    incorporate: Callable
    scripted_labels: Callable


def compile_host_fns(trainer: Trainer, sharding=None) -> HostFns:
    """``HostFns`` of ``trainer``, vmapped over the leading seed axis like ``compile_fns``."""
    out = {} if sharding is None else {"out_shardings": sharding}
    vm = lambda f, axes=0, **kw: jax.jit(jax.vmap(f, in_axes=axes), **out, **kw)
    return HostFns(
        chunk_steps=vm(trainer.chunk_steps, (0, None), donate_argnums=0),
        chunk_finish=vm(trainer.chunk_finish),
        propose_initial=vm(trainer.propose_initial),
        propose_augmentation=vm(trainer.propose_augmentation),
        incorporate=vm(trainer.incorporate),
        scripted_labels=vm(trainer.scripted_labels),
    )


Labeller = Callable[[Any, TrainState], tuple[jax.Array, jax.Array]]


def scripted_labeller(fns: HostFns) -> Labeller:
    """The scripted teacher answering on the host: ``(label, answered)`` ``[S, n]`` for a
    seed-batched proposal, from the proposal's teacher keys and the state's teacher
    parameters (the in-step teacher's answers, key for key)."""
    return lambda proposal, state: fns.scripted_labels(proposal, state.hparams)


def restore_latest(
    trainer: Trainer,
    seeds: list[int],
    ckpt,
    hparams: Hyperparams | None = None,
    demos: TrajectoryBatch | None = None,
) -> tuple[int, TrainState] | None:
    """``(chunks done, state)`` from the newest readable checkpoint of ``ckpt`` (a
    ``pail_jax.checkpoint.Checkpointer``) of ``trainer`` run with ``seeds`` (and, for a sweep,
    the per-seed ``hparams`` and ``demos`` it ran with); ``None`` if none. The state's shapes
    come from ``jax.eval_shape`` of the init: nothing is compiled."""
    per_seed = hparams is not None
    init, _ = compile_fns(trainer, hparams_per_seed=per_seed, demos_per_seed=demos is not None)
    hp = hparams.as_arrays() if per_seed else trainer.default_hparams
    lanes = () if demos is None else (demos,)
    like = jax.eval_shape(init, seed_keys(seeds), hp, *lanes)
    # Earlier layouts: a checkpoint from before 2026-12-22 lacks ``eval_start``, one from before
    # 2026-12-24 the hyperparameter ``disc_grad_penalty_scale`` (then always 1); each alone or
    # both.
    older = []
    for no_start in (False, True) if like.eval_start is not None else (False,):
        for no_scale in (False, True):
            if no_start or no_scale:
                older.append(_older_layout(trainer, like, no_start, no_scale))
    return ckpt.restore_latest(like, older)


def _older_layout(trainer: Trainer, like: TrainState, no_start: bool, no_scale: bool):
    """``(like_then, upgrade)`` of the checkpoint layout without ``eval_start`` (``no_start``)
    and / or without ``Hyperparams.disc_grad_penalty_scale`` (``no_scale``), for
    ``Checkpointer.restore_latest``."""
    scale = "disc_grad_penalty_scale"
    then = {f.name: getattr(like, f.name) for f in dataclasses.fields(TrainState)}
    if no_start:
        del then["eval_start"]
    if no_scale:
        hp = like.hparams
        then["hparams"] = {f.name: getattr(hp, f.name) for f in dataclasses.fields(hp)}
        del then["hparams"][scale]

    def upgrade(old: dict) -> TrainState:
        old = dict(old)
        if no_scale:
            hp = old["hparams"]
            old["hparams"] = Hyperparams(**hp, **{scale: jnp.ones_like(hp["beta"])})
        if no_start:
            old["eval_start"] = jax.jit(jax.vmap(lambda k: eval_starts(trainer, k)))(
                old["eval_key"]
            )
        return TrainState(**old)

    return then, upgrade


def resume_state(
    trainer: Trainer,
    seeds: list[int],
    ckpt,
    metrics_path: pathlib.Path,
    mine: Callable[[dict], bool] = lambda r: True,
    hparams: Hyperparams | None = None,
    demos: TrajectoryBatch | None = None,
) -> tuple[int, TrainState | None]:
    """For ``--resume``: ``(chunks done, state)`` from ``restore_latest`` (``(0, None)`` when
    there is no checkpoint), with the rows of ``metrics_path`` that ``mine`` claims and that lie
    at or past the chunk restored dropped, since those chunks run again. Where rows are dropped
    with no checkpoint at all (the checkpoints stayed on a machine that is gone, or were
    deleted), stderr says so in one sentence: the run starts over rather than stopping."""
    restored = restore_latest(trainer, seeds, ckpt, hparams, demos)
    start, state = (0, None) if restored is None else restored
    again = lambda r: mine(r) and r["chunk"] >= start
    dropped = sum(1 for r in read_jsonl(metrics_path) if again(r))
    keep_rows(metrics_path, lambda r: not again(r))
    if restored is None and dropped:
        print(
            f"note: --resume found {dropped} rows in {metrics_path} but no checkpoint under "
            f"{ckpt.directory}: it starts again from step 0",
            file=sys.stderr,
            flush=True,
        )
    return start, state


class Interrupt:
    """A context in which SIGINT/SIGTERM only set a flag (``bool(interrupt)``, ``.signum``), so
    that a ``run_seeds(..., stop=...)`` loop ends at the next chunk boundary and its caller can
    still write what it has; the previous handlers come back on exit."""

    def __init__(self):
        self.signum = 0
        self._previous = {}

    def __enter__(self) -> "Interrupt":
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *_) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def _handle(self, signum, _frame):
        self.signum = signum

    def __bool__(self) -> bool:
        return self.signum != 0


def run_seeds(
    trainer: Trainer,
    seeds: list[int],
    hparams: Hyperparams | None = None,
    *,
    on_chunk: Callable[[int, TrainState, dict[str, np.ndarray]], None] | None = None,
    progress: bool = True,
    desc: str = "",
    state: TrainState | None = None,
    start_chunk: int = 0,
    stop: Callable[[], bool] | None = None,
    shard: bool = True,
    labeller: Labeller | None = None,
    on_labels: Callable[[Any, TrainState, jax.Array, jax.Array], None] | None = None,
    hparams_per_seed: bool = False,
    demos: TrajectoryBatch | None = None,
) -> tuple[TrainState, list[dict[str, np.ndarray]], dict[str, float]]:
    """Train ``len(seeds)`` seeds together; returns ``(state, metrics per chunk, timing)``.
    ``hparams``: one ``Hyperparams`` for every seed (default: the trainer's), or with
    ``hparams_per_seed`` leaves ``[S]``, one value per seed (a sweep's lanes; a seed number
    may then repeat). ``demos`` (leaves ``[S, n_demos, ...]``): each seed's own D^d in place
    of the trainer's, so that datasets of one shape (walker2d's L, M and H) run as lanes of one
    program (``Trainer.init``).

    Each metrics entry maps a name to a ``[S]`` array. ``timing`` holds ``compile_s`` (first
    init + chunk, compile included) and ``steady_env_steps_per_s`` (total over seeds, chunks
    after the first; ``None`` where this call ran only one chunk). ``state``/``start_chunk``
    continue a restored run; ``stop()`` is asked after every chunk (and its ``on_chunk``), and a
    true answer ends the loop there.
    With several local devices (and ``shard``), the seeds are sharded over them
    (``seed_sharding``); ``timing["devices"]`` says how many were used.

    With ``host_queries`` in the trainer's config, every query round is answered on the host
    between jitted calls: ``labeller(proposal, state) -> (label, answered)`` (default: the
    scripted teacher, ``scripted_labeller``), for the first round after init and for each
    augmentation round (``Trainer.round_due``) before the chunk's metrics;
    ``on_labels(proposal, state, label, answered)`` sees every round's answers (to keep them).
    """
    cfg = trainer.config
    hp = trainer.default_hparams if hparams is None else hparams.as_arrays()
    if hparams_per_seed and (hparams is None or cfg.host_queries):
        raise ValueError("hparams_per_seed needs per-seed hparams and the in-step teacher")
    sharding = seed_sharding(len(seeds)) if shard else None
    if demos is not None and cfg.host_queries:
        raise ValueError("demonstrations per seed need the in-step teacher (host_queries off)")
    init, chunk = compile_fns(trainer, sharding, hparams_per_seed, demos is not None)
    host_fns = compile_host_fns(trainer, sharding) if cfg.host_queries else None
    if host_fns is not None:
        ask = labeller or scripted_labeller(host_fns)

        def answer_round(state, proposal):
            label, answered = ask(proposal, state)
            if on_labels is not None:
                on_labels(proposal, state, label, answered)
            return host_fns.incorporate(state, proposal, label, answered)

        def chunk(state, c):  # the host-round chunk in place of the in-step one
            state, steps = host_fns.chunk_steps(state, c)
            if trainer.round_due(int(c)):
                state, proposal = host_fns.propose_augmentation(state, steps.round_key)
                state = answer_round(state, proposal)
            return state, host_fns.chunk_finish(state, steps)

    t0 = time.perf_counter()
    if state is None:
        keys = seed_keys(seeds)
        keys = keys if sharding is None else jax.device_put(keys, sharding)
        state = init(keys, hp) if demos is None else init(keys, hp, demos)
        if host_fns is not None:
            state = answer_round(state, host_fns.propose_initial(state, keys))
    state = commit(state, sharding)  # a restored state otherwise compiled the chunk twice
    history: list[dict[str, np.ndarray]] = []
    steps_per_chunk = cfg.iterations_per_chunk * cfg.n_envs * len(seeds)
    bar = tqdm(
        total=cfg.n_chunks * steps_per_chunk,
        initial=start_chunk * steps_per_chunk,
        unit="step",
        unit_scale=True,
        desc=desc or f"{cfg.task}/{cfg.method}",
        disable=not progress,
    )
    compile_s, steady_t0 = 0.0, None
    for c in range(start_chunk, cfg.n_chunks):
        state, metrics = chunk(state, jnp.int32(c))
        host = {k: np.asarray(v) for k, v in jax.device_get(metrics).items()}
        now = time.perf_counter()
        if steady_t0 is None:
            compile_s, steady_t0 = now - t0, now
        history.append(host)
        bar.update(steps_per_chunk)
        bar.set_postfix(
            {k.split("/")[-1]: f"{np.mean(host[k]):.3f}" for k in host if k.startswith("eval/")}
        )
        if on_chunk is not None:
            on_chunk(c, state, host)
        if stop is not None and stop():
            break
    bar.close()
    n_steady = len(history) - 1
    steady = (time.perf_counter() - steady_t0) if steady_t0 is not None else 0.0
    timing = {
        "compile_s": compile_s,
        # None, not 0: a call that ran one chunk (a resume's last) measured no steady state
        "steady_env_steps_per_s": (n_steady * steps_per_chunk / steady) if n_steady > 0 else None,
        "wall_s": time.perf_counter() - t0,
        "devices": 1 if sharding is None else len(sharding.mesh.devices),
    }
    return state, history, timing


def take_seed(tree: Any, i: int) -> Any:
    """Seed ``i`` of a vmapped pytree."""
    return jax.tree_util.tree_map(lambda x: x[i], tree)


# jax's monitoring events of the work a program's first call does once: lowering to MLIR and
# the backend compile (a persistent-cache read included). Tracing is left out: its event also
# fires for the jits nested in a trace, so summing it could count a second twice.
COMPILE_EVENTS = (
    "/jax/core/compile/jaxpr_to_mlir_module_duration",
    "/jax/core/compile/backend_compile_duration",
)
_compile_seconds = [0.0]  # summed by one listener over the process, from this module's import


def _on_duration(event: str, seconds: float, **_kw) -> None:
    if event in COMPILE_EVENTS:
        _compile_seconds[0] += seconds


jax.monitoring.register_event_duration_secs_listener(_on_duration)


def compile_seconds() -> float:
    """Seconds this process has spent lowering and compiling (``COMPILE_EVENTS``) since
    ``pail_jax.runner`` was imported."""
    return _compile_seconds[0]


class WallBudget:
    """The ``--max-wall`` rule of ``experiments.run``, ``sweep`` and ``experts``: ``check(last)``
    after each chunk; true (and true from then on) once the elapsed time plus that chunk's
    duration, less what it spent compiling (``compile_seconds``: a process's first chunk
    compiles its program, and the next chunk will not), passes ``limit`` seconds, unless it was
    a method's ``last`` chunk (nothing is left to stop); never with ``limit`` None. So the chunk
    in flight is never the one a hard time limit cuts off (``t_start`` from
    ``time.perf_counter()``)."""

    def __init__(self, limit: float | None, t_start: float):
        self.limit, self.t_start, self.previous, self.hit = limit, t_start, t_start, False
        self.compiled = compile_seconds()

    def check(self, last: bool) -> None:
        now, compiled = time.perf_counter(), compile_seconds()
        duration = now - self.previous - (compiled - self.compiled)
        self.previous, self.compiled = now, compiled
        over = self.limit is not None and now - self.t_start + duration > self.limit
        self.hit = self.hit or (over and not last)

    def __bool__(self) -> bool:
        return self.hit


EXIT_MAX_WALL = 75  # sysexits' EX_TEMPFAIL: stopped by --max-wall, checkpointed


def early_exit(interrupt: Interrupt, budget: WallBudget, checkpoint: str) -> int | None:
    """The exit status of a run that ``run_seeds`` stopped early, after saying on stderr where
    it was checkpointed and how to go on: 128 + the signal number after SIGINT/SIGTERM,
    ``EXIT_MAX_WALL`` after ``--max-wall``; ``None`` when it was not stopped. One rule for
    ``experiments.run`` and ``experiments.experts``."""
    if interrupt:
        name = signal.Signals(interrupt.signum).name
        print(
            f"{name}: checkpoint written to {checkpoint}; continue with the same command plus "
            "--resume (make ... RESUME=1)",
            file=sys.stderr,
        )
        return 128 + interrupt.signum
    if budget:
        print(
            f"--max-wall {budget.limit:g} s: checkpoint written to {checkpoint}; continue with "
            "the same command plus --resume",
            file=sys.stderr,
        )
        return EXIT_MAX_WALL
    return None


class ChunkStops:
    """When a run's host loop checkpoints and stops, one rule for ``experiments.run``, ``sweep``
    and ``experts``: call ``after_chunk(c, state)`` at the end of each chunk's ``on_chunk`` and
    pass the object as ``run_seeds(stop=...)``.

    After chunk ``c`` the state is saved to ``ckpt`` (a ``pail_jax.checkpoint.Checkpointer``)
    every ``every`` chunks, after the last of ``n_chunks``, and whenever the run is to stop: a
    SIGINT/SIGTERM caught by ``interrupt`` or ``budget`` (``--max-wall``) running out. The stop
    is decided there and then, so a run never stops past its last checkpoint (a signal that comes
    after a chunk's decision stops the run after the next chunk). ``exit_status()`` is then
    ``early_exit``'s (a signal during the last chunk too: the run is complete and checkpointed,
    but the caller asked it to stop)."""

    def __init__(self, ckpt, n_chunks: int, every: int, interrupt: Interrupt, budget: WallBudget):
        self.ckpt, self.n_chunks, self.every = ckpt, n_chunks, every
        self.interrupt, self.budget, self.stopping = interrupt, budget, False

    def after_chunk(self, c: int, state: TrainState) -> None:
        last = c + 1 == self.n_chunks
        self.budget.check(last)
        self.stopping = bool(self.interrupt) or bool(self.budget)
        if (c + 1) % self.every == 0 or last or self.stopping:
            self.ckpt.save(c + 1, state)

    def __call__(self) -> bool:
        return self.stopping

    def exit_status(self) -> int | None:
        """``None`` when the run went on to its last chunk and no signal came, else what
        ``early_exit`` says (a signal after the last chunk's decision, before this call, still
        stops a caller that has more to run: ``experiments.run``'s next method)."""
        if not (self.stopping or self.interrupt):
            return None
        return early_exit(
            self.interrupt, self.budget, str(self.ckpt.directory / str(self.ckpt.steps()[-1]))
        )


def claim_run_dir(
    out: pathlib.Path, markers: tuple[str, ...], *, overwrite: bool, cli: str
) -> pathlib.Path | None:
    """Make ``out`` ready for a fresh run (not a ``--resume``).

    A folder that holds another run (any of ``markers``, files or folders a run writes, exists
    in it) is refused with one sentence (``ValueError``): the two runs' files would mix, and
    ``--resume`` would restore the older checkpoints. With ``overwrite`` the old folder is moved
    aside to ``<out>.old-<date>-<time>`` (returned) and nothing of it is lost."""
    out = pathlib.Path(out)
    held = [m for m in markers if (out / m).exists()]
    moved = None
    if held:
        if not overwrite:
            raise ValueError(
                f"{out} holds another run ({', '.join(held)}): continue it with --resume, "
                f"pass --overwrite to move it aside, or choose another --out ({cli})"
            )
        stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
        moved = out.with_name(f"{out.name}.old-{stamp}")
        n = 1
        while moved.exists():
            moved, n = out.with_name(f"{out.name}.old-{stamp}-{n}"), n + 1
        out.rename(moved)
    out.mkdir(parents=True, exist_ok=True)
    return moved


def open_run_dir(
    out: pathlib.Path,
    record: dict,
    *,
    config: str,
    markers: tuple[str, ...],
    fresh: tuple[str, ...] = (),
    resume: bool,
    overwrite: bool,
    cli: str,
    what: str = "run",
    stored_as: Callable[[dict], dict] = lambda stored: stored,
) -> None:
    """Make ``out`` ready for the run ``record`` (JSON-like) describes; ``ValueError`` (one
    sentence) where it cannot be.

    With ``resume`` the folder must hold ``config`` (the record of the run there) and its record,
    passed through ``stored_as``, must equal ``record`` (``metrics.resume_conflict`` names every
    field that differs). Otherwise the folder is claimed for a fresh run (``claim_run_dir``:
    refused where any of ``markers`` exists, moved aside with ``overwrite``), ``record`` is
    written to ``config`` and every file of ``fresh`` (paths under ``out``) is created empty.
    """
    path = out / config
    if resume:
        if not path.exists():
            raise ValueError(f"--resume: no {what} to resume in {out} (no {config})")
        conflict = resume_conflict(out, stored_as(json.loads(path.read_text())), record)
        if conflict:
            raise ValueError(conflict)
        return
    moved = claim_run_dir(out, markers, overwrite=overwrite, cli=cli)
    if moved is not None:
        print(f"--overwrite: the earlier run in {out} moved to {moved}", file=sys.stderr)
    path.write_text(json.dumps(record, indent=2) + "\n")
    for name in fresh:
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        (out / name).write_text("")
