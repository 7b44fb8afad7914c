"""``python -m experiments.run --task gridworld``: PAIL and its baselines, seeds vmapped.

For each method, all seeds train in one compiled program (``pail_jax.runner``). Writes
``results/<task>/``: ``run_config.json`` (what was asked, ``outputs`` among it: what the run
saves beside its records, which ``--resume`` must repeat), ``metrics.jsonl`` (every chunk and
seed), ``tensorboard/<method>/seed<s>/`` (the same scalars as TensorBoard event files; with
``--wandb PROJECT`` also a Weights & Biases run per method), ``checkpoints/<method>/`` (orbax,
the whole train state), ``summary.json`` (final table, timing, hardware, command) and, for
GridWorld, ``table.md`` and ``reward_maps.png``. With
``--save-actors`` also ``actors/<method>/<env_steps>/`` after every chunk (every seed's actor,
for ``experiments.eval_actor``). ``timing.jsonl`` gets one line per chunk as it finishes
(invocation number, command, hardware, wall seconds since that invocation started), so the time
of a run that was killed, or finished over several ``--resume`` calls, is not lost; the summary
lists every invocation.

Exit status: 0 done; 2 bad input (one sentence on stderr, nothing compiled); 3 a non-finite
loss or parameter (the last good checkpoint is kept); 128 + signal number after SIGINT/SIGTERM
(a checkpoint was written at the chunk boundary; rerun with ``--resume``); 75 stopped by
``--max-wall`` (likewise checkpointed; rerun with ``--resume``); 4 the run is complete but its
``metrics.jsonl`` lacks the last chunk's rows, so no summary can be written (rerun it).

``--max-wall S`` is for calls with a hard time limit (one device call): after each chunk the run
stops, checkpointed, if the elapsed time plus that chunk's duration would pass ``S`` seconds,
so that the chunk in flight is never the one cut off. The last chunk is always followed by the
summary, which needs some seconds more: leave a margin below the hard limit.
"""

import contextlib
import dataclasses
import datetime
import importlib.util
import json
import pathlib
import signal
import sys
import time
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

import envs
from experiments.demos import (
    DemoFileError,
    dataset_path,
    dataset_sha256,
    load_env_demos,
    missing_dataset_message,
    with_later_keys,
)
from experiments.experts import save_actor
from experiments.sweep_report import is_run_record
from pail_jax import ssrr
from pail_jax.algorithms.methods import method_spec
from pail_jax.checkpoint import Checkpointer
from pail_jax.cli import RunArgs, module_main
from pail_jax.config import (
    apply_overrides,
    apply_section_overrides,
    run_record,
    with_legacy_fields,
)
from pail_jax.labelling import FileLabeller, HumanLabeller, LabelServer, LabelStore
from pail_jax.labelling.labellers import (
    LabelsMissing,
    RoundInterrupted,
    check_demo_poses,
    check_drawable,
    make_drawer,
    record_round,
)
from pail_jax.labelling.server import PortTaken, check_port
from pail_jax.metrics import (
    WANDB_MISSING,
    JsonlWriter,
    TensorBoardWriter,
    WandbWriter,
    command_line,
    hardware,
    invocation_stamp,
    invocations,
    read_jsonl,
    versions,
)
from pail_jax.presets import PRESETS, check_dataset, check_queries, preset
from pail_jax.runner import (
    ChunkStops,
    Interrupt,
    WallBudget,
    open_run_dir,
    resume_state,
    run_seeds,
    seed_keys,
    take_seed,
)
from pail_jax.ssrr import SSRRConfig
from pail_jax.teacher import bpref_teacher, segment_margin
from pail_jax.train import make_train

LABELS = "labels.jsonl"  # every host-side round's answers: a person's, a file's, the teacher's
# What a run writes into its folder: any of them there means the folder holds a run.
RUN_FILES = (
    "run_config.json",
    "metrics.jsonl",
    "timing.jsonl",
    "summary.json",
    "checkpoints",
    LABELS,
)


class NumericalFault(RuntimeError):
    """A loss or parameter became non-finite."""


class MissingRows(RuntimeError):
    """``metrics.jsonl`` lacks the last chunk of a method whose checkpoint is complete."""


def build(args) -> tuple[dict, dict]:
    """Check every input and build the trainers; raises ``ValueError`` before any compile."""
    if args.task not in PRESETS:
        raise ValueError(
            f"unknown task {args.task!r} for experiments; valid tasks: {', '.join(PRESETS)}"
        )
    check_dataset(args.task, args.dataset)
    methods = list(args.methods) or (["pail", "mce_irl"] if args.task == "gridworld" else ["pail"])
    if "ssrr" in methods and "airl" not in methods[: methods.index("ssrr")]:
        # SSRR's reward comes from the AIRL run before it (pail_jax.ssrr)
        methods.insert(methods.index("ssrr"), "airl")
    if args.seeds < 1:
        raise ValueError(f"--seeds must be at least 1, got {args.seeds}")
    if args.steps is not None and args.steps < 1:
        raise ValueError(f"--steps must be at least 1, got {args.steps}")
    if args.replay_sample < 0:
        raise ValueError(f"--replay-sample must be >= 0, got {args.replay_sample}")
    args.control.validate(args.keep)
    if args.wandb and importlib.util.find_spec("wandb") is None:
        raise ValueError(WANDB_MISSING)
    if args.labels and args.labeller != "step":
        raise ValueError("--labels answers the queries itself: leave --labeller out")
    if args.labels and not pathlib.Path(args.labels).is_file():
        raise ValueError(f"--labels {args.labels}: no such file")
    if args.teacher and any(item.startswith("teacher.") for item in args.set):
        raise ValueError("--teacher sets every teacher field: leave --set teacher.* out")
    if args.teacher and (args.labels or args.labeller == "human"):
        raise ValueError("--teacher is a scripted teacher: a person or --labels answers instead")
    env = envs.make(args.task, args.solver)
    scfg, overrides = ssrr_settings(args)
    if scfg != SSRRConfig() and "ssrr" not in methods:
        raise ValueError("--set ssrr.<field> sets SSRR's stages 2-4: add --methods ssrr")
    scfg.validate(env.episode_length)
    if args.labeller == "human":
        check_drawable(env)
        check_port(args.port)
    asking = [m for m in methods if method_spec(m).preferences]
    if args.queries is not None and not asking:
        raise ValueError(f"--queries: none of {', '.join(methods)} asks preference queries")
    trainers, record, digest = {}, {}, None
    for method in methods:
        queries = args.queries if method in asking else None
        cfg, hp = preset(args.task, method, args.dataset, queries)
        if args.steps is not None:
            cfg = dataclasses.replace(cfg, total_env_steps=args.steps)
        cfg, hp = apply_overrides(cfg, hp, overrides)
        check_queries(cfg, queries, method)
        if (args.labeller != "step" or args.labels) and method_spec(method).preferences:
            cfg = dataclasses.replace(cfg, host_queries=True)
        demos = None
        if method_spec(method).needs_demos:
            path = args.demos or dataset_path(args.task, args.dataset)
            if args.demos is None and not path.exists():
                raise DemoFileError(missing_dataset_message(args.task, args.dataset))
            demos = load_env_demos(env, path, cfg.n_demos)
            digest = digest or dataset_sha256(path)
            if args.labeller == "human":
                check_demo_poses(env, demos, path)
        if args.teacher and method_spec(method).preferences:
            # B-Pref's thresholds relative to the dataset's demonstrations (the run's D^d)
            ref = demos
            if ref is None:  # the thresholds still come from the dataset
                ref_path = dataset_path(args.task, args.dataset)
                ref = load_env_demos(env, ref_path, cfg.n_demos)
                digest = digest or dataset_sha256(ref_path)
            margin = segment_margin(ref, cfg.segment_length)
            hp = hp.replace(teacher=bpref_teacher(args.teacher, float(margin)))
        trainer = make_train(cfg, env, demos, hp)
        trainers[method] = trainer
        record[method] = run_record(cfg, trainer.default_hparams)
    if "ssrr" in record:  # stages 2-4's settings, so that --resume refuses other ones
        record["ssrr"]["stages"] = json.loads(json.dumps(dataclasses.asdict(scfg)))
    run = {"task": args.task, "dataset": args.dataset, "seeds": args.seeds, "methods": record}
    if digest is not None:  # which build of the dataset (its card's arrays_sha256)
        run["demos_sha256"] = digest
    if hasattr(env, "solver"):
        run["solver"] = dataclasses.asdict(env.solver)
    # what the run saves besides its records: a --resume without one would leave the later
    # chunks without it, so it is refused
    run["outputs"] = {
        "save_actors": args.save_actors,
        "save_rewards": args.save_rewards,
        "replay_sample": args.replay_sample,
    }
    return trainers, run


def ssrr_settings(args) -> tuple[SSRRConfig, list[str]]:
    """SSRR's stages 2-4 settings: ``SSRRConfig()`` changed by the ``--set ssrr.<field>=VALUE``
    items of ``args.set`` (``ssrr.n_snippets=1000``, ``ssrr.noise_levels=0,0.25,0.5,0.75``),
    and the other items."""
    return apply_section_overrides(SSRRConfig(), "ssrr", list(args.set))


# SSRR's noisy_dataset.py runs its epsilon-greedy rollouts of Hopper and Ant without the
# unhealthy termination, so that every episode lasts the episode limit.
SSRR_NO_TERMINATION = ("hopper", "ant")


def ssrr_rollout_env(env):
    """The env of SSRR's noisy rollouts (stage 2): ``env`` itself, or for ``SSRR_NO_TERMINATION``
    the same brax task and solver with ``terminate_when_unhealthy=False``."""
    if env.name not in SSRR_NO_TERMINATION:
        return env
    from envs.mujoco import BraxTask

    return BraxTask(env.name, env.solver, env.episode_length, terminate_when_unhealthy=False)


def ssrr_start(
    trainer,
    airl_trainer,
    airl_state,
    seeds: list[int],
    out: pathlib.Path,
    scfg: SSRRConfig | None = None,
):
    """SSRR's stages 2-4 (``pail_jax.ssrr.regress_reward``, its rollouts on
    ``ssrr_rollout_env``) from the AIRL run's final state, all seeds vmapped: a fresh state of
    ``trainer`` (method ``ssrr``) holding the regressed reward nets. Each seed's report goes to
    ``ssrr_reward.jsonl``. ``scfg``: the stages' settings (default ``SSRRConfig()``, SSRR's)."""
    scfg = scfg or SSRRConfig()
    env, nets = trainer.env, trainer.networks
    scfg.validate(env.episode_length)
    keys = seed_keys(seeds)
    state = jax.jit(jax.vmap(trainer.init, in_axes=(0, None)))(keys, trainer.default_hparams)
    # the AIRL run's actor and discriminator under that run's networks; each seed's stage key
    # is a fold-in of its run key
    airl_nets = airl_trainer.networks
    rollout_env = ssrr_rollout_env(env)
    stage = jax.vmap(
        lambda a, d, r, k: ssrr.regress_reward(
            rollout_env, nets._replace(actor=airl_nets.actor, disc=airl_nets.disc), scfg, a, d, r, k
        )
    )
    params, report = jax.jit(stage)(
        airl_state.sac.actor,
        airl_state.disc.params,
        state.pref.params,
        jax.vmap(lambda k: jax.random.fold_in(k, 5))(keys),
    )
    rows = ssrr.report_rows(jax.device_get(report), scfg, seeds)
    (out / "ssrr_reward.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    return state.replace(pref=state.pref.replace(params=params))


def learned_reward(trainer, state) -> Callable:
    """``(obs [N, O], action [N, A]) -> [N]``: the reward a run's policy learned from, at one
    seed's final state (the discriminator's r_d, AIRL's g(s), or the mean of the preference
    ensemble or of SSRR's regressed nets)."""
    nets = trainer.networks
    if method_spec(trainer.config.method).policy_reward in ("preference", "regression"):
        return lambda o, a: jnp.mean(nets.reward.apply(state.pref.params, o, a), axis=0)
    return lambda o, a: nets.disc.apply(state.disc.params, o, a)  # AIRL: its g(s)


def save_table4(
    out: pathlib.Path, method: str, env_steps: int, state, rewards: bool, sample: int
) -> None:
    """What Table 4 scores, from a run's last state (leading axis = seed): with ``rewards`` and
    a method that learns a preference reward, its ensemble to
    ``out/rewards/<method>/<env_steps>/`` (as ``--save-actors`` saves actors); with
    ``sample > 0``, ``sample`` filled replay slots a seed, drawn uniformly without replacement
    (seeded, so the same run saves the same ones), to ``out/replay/<method>.npz`` (``obs [S,
    N, O]``, ``action [S, N, A]``, ``reward [S, N]``: the oracle reward the env gave)."""
    if rewards and method_spec(method).preferences:
        save_actor(out / "rewards" / method, env_steps, state.pref.params)
    if sample > 0:
        replay = state.collect.replay  # gathered where it is: only the sample comes to the host
        sizes = np.asarray(jax.device_get(replay.size)).reshape(-1)
        n = int(min(sample, sizes.min()))
        rng = np.random.default_rng(0)
        idx = jnp.asarray(np.stack([rng.choice(int(size), n, replace=False) for size in sizes]))
        pick = lambda x: np.asarray(
            jnp.take_along_axis(x, idx.reshape(idx.shape + (1,) * (x.ndim - 2)), axis=1)
        )
        (out / "replay").mkdir(parents=True, exist_ok=True)
        data = replay.data
        np.savez_compressed(out / "replay" / f"{method}.npz", obs=pick(data.obs),
                            action=pick(data.action), reward=pick(data.reward))  # fmt: skip


def read_run(run_dir: pathlib.Path, method: str) -> dict:
    """A finished or running ``experiments.run`` output's ``run_config.json``, checked to hold
    ``method``; raises ``ValueError`` with one sentence otherwise (also for a sweep's folder,
    whose record has other fields: ``eval_actor`` and ``inspect_demos`` crashed on one)."""
    config_path = pathlib.Path(run_dir) / "run_config.json"
    if not config_path.exists():
        raise ValueError(f"{config_path} not found: --run must be an experiments.run output")
    run = json.loads(config_path.read_text())
    if not is_run_record(run):
        raise ValueError(
            f"{run_dir} is an experiments.sweep output, not an experiments.run one: --run takes "
            f"a run's folder (a sweep's table: python -m experiments.sweep_report --run {run_dir})"
        )
    if method not in run["methods"]:
        raise ValueError(
            f"method {method!r} not in {config_path}; it has {', '.join(run['methods'])}"
        )
    return run


def run_env(run: dict):
    """The env a run trained on: its task at the solver it recorded."""
    solver = run.get("solver")
    return envs.make(
        run["task"], f"{solver['iterations']}:{solver['ls_iterations']}" if solver else None
    )


def _check_health(method: str, seeds: list[int], host: dict[str, np.ndarray]) -> None:
    for name, value in host.items():
        v = np.asarray(value)
        bad = ~v.astype(bool) if name.startswith("health/") else ~np.isfinite(v)
        if bad.any():
            i = int(np.argwhere(bad)[0][0])  # the seed (axis 0 of [S] and [S, K] metrics)
            component = name.removeprefix("health/").removesuffix("_finite")
            raise NumericalFault(
                f"{method}: seed {seeds[i]} has a non-finite {component} at env step "
                f"{int(host['env_steps'][i])}"
            )


def main(argv: list[str] | None = None) -> int:
    """``python -m experiments.run``: the flags of ``pail-jax run`` (``pail_jax.cli.RunArgs``)."""
    return module_main("run", argv, execute)


def execute(args: RunArgs, argv: list[str]) -> int:
    """Run what ``args`` asks (``argv``, as given, goes into the records); returns the exit
    status."""
    try:
        trainers, run = build(args)
    except (ValueError, DemoFileError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    default = args.task if args.task == "gridworld" else f"{args.task}-{args.dataset}"
    out = pathlib.Path(args.out or f"results/{default}")
    try:
        open_run_dir(
            out,
            run,
            config="run_config.json",
            markers=RUN_FILES,
            fresh=("metrics.jsonl", "timing.jsonl"),
            resume=args.control.resume,
            overwrite=args.control.overwrite,
            cli="experiments.run",
            stored_as=lambda stored: with_later_keys(with_legacy_fields(stored, run), run),
        )
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2

    try:
        with Interrupt() as interrupt, _labellers(args, out, interrupt) as labeller_for:
            return _train_all(args, argv, out, trainers, run, interrupt, labeller_for)
    except PortTaken as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


@contextlib.contextmanager
def _labellers(args, out: pathlib.Path, interrupt: Interrupt):
    """A context giving ``(method, env) -> labeller`` of host-side query rounds (``None``: the
    scripted teacher), with the labelling page served while it lasts (``--labeller human``)."""
    store = LabelStore(out / LABELS)
    server = LabelServer(args.port) if args.labeller == "human" else None
    made = []
    if server is not None:
        print(f"labelling page: {server.url}", file=sys.stderr, flush=True)

    def labeller(method: str, env):
        if args.labels:
            return FileLabeller(args.labels, prefix=f"{method}/")
        if server is not None:
            stop = lambda: bool(interrupt)
            made.append(
                HumanLabeller(make_drawer(env), server, store, prefix=f"{method}/", stop=stop)
            )
            return made[-1]
        return None

    try:
        yield labeller
    finally:
        for human in made:
            human.close()
        if server is not None:
            server.close()


def _train_all(args, argv, out, trainers, run, interrupt: Interrupt, labeller_for) -> int:
    """Train every method (resuming where asked), then write the summary; returns the status."""
    metrics_path, timing_path = out / "metrics.jsonl", out / "timing.jsonl"
    seeds = list(range(args.seeds))
    writer = JsonlWriter(metrics_path, append=True)
    stamp = invocation_stamp(timing_path, "experiments.run", argv)
    timing_log = JsonlWriter(timing_path, append=True)
    timings, final_states, full_states = {}, {}, {}
    label_store = LabelStore(out / LABELS)  # every host-side round's answers, whoever gave them
    t_start = time.perf_counter()
    out_of_time = WallBudget(args.control.max_wall, t_start)
    for method, trainer in trainers.items():
        cfg = trainer.config
        ckpt = Checkpointer(out / "checkpoints" / method, keep=args.keep)
        state, start = None, 0
        if args.control.resume:
            mine = lambda r, m=method: r.get("method") == m
            start, state = resume_state(trainer, seeds, ckpt, metrics_path, mine)

        if state is None and method_spec(method).policy_reward == "regression":
            airl = trainers["airl"], full_states["airl"]
            state = ssrr_start(trainer, *airl, seeds, out, ssrr_settings(args)[0])

        loggers = [
            TensorBoardWriter(
                [out / "tensorboard" / method / f"seed{s}" for s in seeds],
                purge_step=start * cfg.iterations_per_chunk * cfg.n_envs,
            )
        ]
        if args.wandb:
            name = f"{out.name}/{method}"
            loggers.append(WandbWriter(args.wandb, name, run["methods"][method], seeds))

        stops = ChunkStops(
            ckpt, cfg.n_chunks, args.control.checkpoint_every, interrupt, out_of_time
        )

        def on_chunk(
            c, s, host, method=method, loggers=loggers, stops=stops, n_chunks=cfg.n_chunks
        ):
            _check_health(method, seeds, host)
            writer.write_chunk(c, host, seeds, method=method)
            for logger in loggers:
                logger.write_chunk(host)
            if args.save_actors:  # one checkpoint per chunk, leading axis = seed
                save_actor(out / "actors" / method, int(host["env_steps"][0]), s.sac.actor)
            if c == n_chunks - 1:
                steps = int(host["env_steps"][0])
                save_table4(out, method, steps, s, args.save_rewards, args.replay_sample)
            stops.after_chunk(c, s)
            line = {
                "method": method,
                "chunk": c,
                "env_steps": int(host["env_steps"][0]),
                "wall_s": round(time.perf_counter() - t_start, 1),
                "eval_return_mean": float(np.mean(host["eval/return"])),
            }
            timing_log.write(stamp | line)
            if args.control.no_progress:  # a line per chunk: a log cut short shows progress
                print(json.dumps(line), flush=True)

        try:
            state, _, timing = run_seeds(
                trainer,
                seeds,
                on_chunk=on_chunk,
                progress=not args.control.no_progress,
                desc=f"{args.task}/{method} x{len(seeds)} seeds",
                state=state,
                start_chunk=start,
                stop=stops,
                labeller=labeller_for(method, trainer.env) if cfg.host_queries else None,
                on_labels=lambda *answers, method=method: record_round(
                    label_store, *answers, prefix=f"{method}/"
                ),
            )
        except RoundInterrupted as e:
            last = ckpt.steps()
            where = f"{ckpt.directory}/{last[-1]}" if last else "none yet"
            print(
                f"{signal.Signals(interrupt.signum).name}: {e}; last checkpoint: {where}; "
                "continue with the same command plus --resume (answered pairs are not asked "
                "again)",
                file=sys.stderr,
            )
            return 128 + interrupt.signum
        except LabelsMissing as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        except NumericalFault as e:
            last = ckpt.steps()
            where = f"{ckpt.directory}/{last[-1]}" if last else "none yet"
            print(f"error: {e}; stopped, last good checkpoint: {where}", file=sys.stderr)
            return 3
        finally:
            ckpt.close()
            for logger in loggers:
                logger.close()
        status = stops.exit_status()
        if status is not None:
            return status
        timings[method] = timing
        final_states[method] = (trainer, take_seed(state, 0))
        full_states[method] = state
    wall = time.perf_counter() - t_start
    try:
        command = command_line("experiments.run", argv)
        write_summary(out, run, seeds, command, trainers, final_states, timings, wall)
        write_demo_weights(out, trainers, full_states, seeds)
    except MissingRows as e:
        print(f"error: {e}", file=sys.stderr)
        return 4
    return 0


def write_demo_weights(
    out: pathlib.Path, trainers: dict, states: dict, seeds: list[int], index=None
) -> None:
    """Every seed's demonstrations at the end (``locomotion_report.demo_weight_rows``, a row
    per method and seed, ``method`` and ``seed`` keyed) in ``out/demo_weights.jsonl``, for the
    methods that weight them by preference (PAIL); ``preference_weights.png`` shows seed 0's.
    Nothing where no method does. ``index``: the seeds' lanes in ``states`` (a sweep's cell)."""
    from experiments.locomotion_report import WEIGHTS_FILE, demo_weight_rows

    rows = [
        row
        for m, state in states.items()
        if method_spec(m).demo_weighting == "preference"
        for row in demo_weight_rows(trainers[m], state, [{"method": m}] * len(seeds), seeds, index)
    ]
    if rows:
        (out / WEIGHTS_FILE).write_text("".join(json.dumps(r) + "\n" for r in rows))


def write_summary(
    out: pathlib.Path,
    run: dict,
    seeds: list[int],
    command: str,
    trainers: dict,
    final_states: dict,
    timings: dict,
    wall: float,
    extra: dict | None = None,
) -> None:
    """Write ``out/summary.json`` (and the task's report: ``table.md``, the plots) from
    ``out/metrics.jsonl``'s last chunk of each method. ``run``: the run record (its ``task`` and
    ``dataset``); ``final_states``: method -> ``(trainer, seed 0's state)``; ``extra``: fields
    added to the summary. Raises ``MissingRows`` where a method lacks its last chunk's rows."""
    task, dataset = run["task"], run["dataset"]
    rows = read_jsonl(out / "metrics.jsonl")
    finals = {}
    for method, trainer in trainers.items():
        last = [
            r for r in rows if r["method"] == method and r["chunk"] == trainer.config.n_chunks - 1
        ]
        if not last:
            raise MissingRows(
                f"{out / 'metrics.jsonl'} has no rows of {method}'s last chunk "
                f"({trainer.config.n_chunks - 1}) although its checkpoint is complete (an older "
                "copy of the file?); no summary written: rerun without --resume"
            )
        last.sort(key=lambda r: r["seed"])
        finals[method] = {
            k: np.array([r[k] for r in last])
            for k in last[0]
            if k not in ("chunk", "seed", "method")
        }
    card = json.loads(dataset_path(task, dataset).with_suffix(".json").read_text())
    summary = {
        "task": task,
        "dataset": dataset,
        "seeds": list(seeds),
        "command": command,
        "hardware": hardware(),
        "versions": versions(),
        "date": datetime.date.today().isoformat(),
        "wall_s": wall,
        "timing": timings,
        "invocations": invocations(read_jsonl(out / "timing.jsonl")),
        "final": {m: {k: v.tolist() for k, v in f.items()} for m, f in finals.items()},
        "run": run,
        **(extra or {}),
    }
    if task != "gridworld":
        from experiments.locomotion_report import report

        summary.update(report(out, task, dataset, card, rows, trainers, final_states))
    if task == "gridworld":
        from experiments.gridworld_report import format_table, plot_reward_maps, table_rows

        table = format_table(table_rows(card, finals))
        (out / "table.md").write_text(table + "\n")
        summary["table"] = table
        plot_reward_maps(
            out / "reward_maps.png",
            trainers[next(iter(trainers))].env,
            {
                m: (t.networks.actor.apply, s.sac.actor, learned_reward(t, s))
                for m, (t, s) in final_states.items()
                if method_spec(m).policy_reward != "oracle"
            },
        )
        print(table)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"wall time {wall:.1f} s on {summary['hardware']}; results in {out}/")


if __name__ == "__main__":
    sys.exit(main())
