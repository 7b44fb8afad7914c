"""``python -m experiments.sweep --task gridworld --field beta --values 3,10,30,100``.

Trains one run per value of a traced hyperparameter (a *lane*; the same seed for every value
unless ``--seeds`` gives one per value), all vmapped in one compiled program through
``pail_jax.runner.run_seeds``, and keeps it as ``experiments.run`` keeps a run: in
``results/sweeps/<task>-<method>-<field>/`` (``--out``), where a fresh sweep is refused if
another run is there (``--overwrite`` moves it aside), checkpointed every
``--checkpoint-every`` chunks, on SIGINT/SIGTERM and at ``--max-wall`` (exit 75), and continued
by the same command plus ``--resume``. It writes:

- ``run_config.json``: the task, method, dataset, field, values, seeds, config and
  hyperparameters (``--resume`` refuses a change to any of them);
- ``metrics.jsonl``: a row per chunk and lane (``lane``, the field's value, ``seed``, then
  every metric of the chunk, ``eval/*`` and ``train/*`` included);
- ``timing.jsonl`` (a row per chunk: command, hardware, date, wall seconds),
  ``tensorboard/<field>=<value>-seed<seed>/`` and ``checkpoints/``;
- at the end, ``summary.json``: per lane the last evaluation and the mean of the last three
  (the paper's rule), with the command, hardware, versions, date and wall time, and
  ``table.md`` / ``report.json`` (``experiments.sweep_report``): each group of lanes (dataset,
  teacher, value) as mean ± std over its seeds;
- at the end too, for a method that weights its demonstrations by preference (PAIL),
  ``demo_weights.jsonl`` and ``preference_weights.png`` (``write_lane_weights``): every lane's
  demonstrations with their oracle and preference returns and weights (since 2026-12-25; the
  sweeps before kept only each chunk's ``pref/weight_entropy``).

(Sweeps before 2026-12-17 appended their evaluations to ``results/sweeps/<...>.jsonl``.)
"""

import dataclasses
import itertools
import json
import pathlib
import sys
import time
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

import envs
from experiments.demos import (
    DemoFileError,
    dataset_path,
    dataset_sha256,
    load_env_demos,
    with_later_keys,
)
from experiments.sweep_report import report
from pail_jax.algorithms.methods import AS_LANE_OF, as_lane, method_spec
from pail_jax.buffers import TrajectoryBatch
from pail_jax.checkpoint import Checkpointer
from pail_jax.cli import SweepArgs, module_main
from pail_jax.config import (
    Hyperparams,
    apply_overrides,
    check_grad_penalty_scale,
    run_record,
    with_legacy_fields,
)
from pail_jax.metrics import (
    JsonlWriter,
    TensorBoardWriter,
    invocation_stamp,
    invocations,
    read_jsonl,
    versions,
)
from pail_jax.presets import check_dataset, check_queries, preset
from pail_jax.runner import (
    ChunkStops,
    Interrupt,
    WallBudget,
    open_run_dir,
    resume_state,
    run_seeds,
    take_seed,
)
from pail_jax.teacher import bpref_teacher, segment_margin
from pail_jax.train import Trainer, make_train

# What a sweep writes into its folder: a fresh sweep is refused where any of them exists.
SWEEP_FILES = ("run_config.json", "metrics.jsonl", "timing.jsonl", "summary.json", "checkpoints")


def main(argv: list[str] | None = None) -> int:
    """``python -m experiments.sweep``: the flags of ``pail-jax sweep`` (``cli.SweepArgs``)."""
    return module_main("sweep", argv, execute)


class Sweep(NamedTuple):
    """What ``build`` makes of the arguments: the trainer, and per lane ``[V]`` its
    hyperparameters (leaves ``[V]``), seed, demonstrations (leaves ``[V, n_demos, ...]``; None
    for a sweep of one dataset) and the fields its rows carry (``lane``, the field's value,
    ``dataset``), with the run record ``--resume`` checks."""

    trainer: Trainer
    hparams: Hyperparams
    seeds: list[int]
    demos: TrajectoryBatch | None
    lanes: list[dict]
    run: dict


def build(args: SweepArgs) -> Sweep:
    """The sweep ``args`` asks for; raises ``ValueError`` (one sentence) for bad input, before
    anything compiles. Lanes: every dataset of ``--datasets`` with every value of ``--values``
    (each with its seed)."""
    values = list(args.values)
    if args.field is None and values:
        raise ValueError("--values needs --field")
    if args.field is not None and not values:
        raise ValueError("--values needs at least one value")
    datasets = list(args.datasets) or [args.dataset]
    for d in datasets:
        check_dataset(args.task, d)
    teachers = list(args.teachers)
    methods = list(args.methods)
    if methods:
        args = dataclasses.replace(args, method=_lane_host(methods, args.method))
        if args.field is not None or teachers:
            raise ValueError(
                "--methods takes datasets and seeds as its other lanes: leave --field and "
                "--teachers out"
            )
    lanes_of = args.field or len(datasets) > 1 or teachers or methods
    if not lanes_of and args.cell_dirs is None:
        raise ValueError(
            "nothing to sweep: give --field and --values, several --datasets, --teachers or "
            "--methods"
        )
    if teachers and len(set(teachers)) < len(teachers):
        raise ValueError(f"--teachers {','.join(teachers)}: each teacher once")
    seeds = list(args.seeds) or [0] * max(len(values), 1)
    if negative := [s for s in seeds if s < 0]:  # PRNGKey(-1) is PRNGKey(2**32 - 1)
        raise ValueError(f"--seeds takes seeds >= 0, got {','.join(map(str, negative))}")
    if values and len(seeds) != len(values):
        raise ValueError(f"--seeds needs one seed per value ({len(values)})")
    if args.cell_dirs is not None:
        _check_cells(args.cell_dirs, datasets, seeds, args.field, teachers, methods)
    args.control.validate(args.keep)
    spec = method_spec(args.method)
    if teachers and not spec.preferences:
        raise ValueError(f"--teachers: method {args.method!r} asks no queries")
    if teachers and any(item.startswith("teacher.") for item in args.set):
        raise ValueError("--teachers sets every teacher field: leave --set teacher.* out")
    if spec.policy_reward == "regression":
        raise ValueError(
            "SSRR's reward nets come from an AIRL run (experiments.run --methods ssrr); "
            "a sweep would start them untrained: sweep airl instead"
        )
    if len(datasets) > 1 and not spec.needs_demos:
        raise ValueError(f"--datasets: method {args.method!r} takes no demonstrations")
    env = envs.make(args.task)
    presets = {
        d: apply_overrides(*preset(args.task, args.method, d, args.queries), list(args.set))
        for d in datasets
    }
    presets = shared_penalty(presets)
    cfg, hp = presets[datasets[0]]
    check_queries(cfg, args.queries, "the sweep")
    for d in datasets[1:]:
        if presets[d][0] != cfg:  # traced hyperparameters may differ (each lane has its own)
            other = presets[d][0]
            fields = [
                f"{f.name} {getattr(other, f.name)!r} against {getattr(cfg, f.name)!r}"
                for f in dataclasses.fields(cfg)
                if getattr(other, f.name) != getattr(cfg, f.name)
            ]
            raise ValueError(
                f"--datasets: {args.task}'s {d} preset has another configuration than "
                f"{datasets[0]}'s ({', '.join(fields)}; one program needs one: run them apart, "
                "or --set the field for all)"
            )
    traced = {f.name for f in dataclasses.fields(hp)} - {"teacher"}
    traced |= {f"teacher.{f.name}" for f in dataclasses.fields(hp.teacher)}
    if args.field is not None and args.field not in traced:
        raise ValueError(f"--field {args.field!r} is not a traced hyperparameter")
    if teachers and (args.field or "").startswith("teacher."):
        raise ValueError(f"--teachers sets every teacher field: leave --field {args.field} out")
    if cfg.host_queries:
        raise ValueError("a sweep's queries are answered in the step: leave host_queries off")
    for v in values:
        for _, hp_d in presets.values():
            with_field(hp_d, args.field, v).validate()
    if args.field == "disc_grad_penalty_scale":
        check_grad_penalty_scale(cfg, values)
    loaded = {}
    if spec.needs_demos:
        loaded = {d: load_env_demos(env, dataset_path(args.task, d), cfg.n_demos) for d in datasets}
    trainer = make_train(cfg, env, loaded.get(datasets[0]), hp)
    lanes, lane_seeds, lane_values, lane_demos, lane_teachers = [], [], [], [], []
    lane_methods = []
    for d in datasets:
        for m, teacher in itertools.product(methods or [None], teachers or [None]):
            pairs = zip(values, seeds, strict=True) if values else ((None, s) for s in seeds)
            for v, seed in pairs:
                lane = {"lane": len(lanes)}
                if args.field is not None:
                    lane[args.field] = v
                if len(datasets) > 1:
                    lane["dataset"] = d
                if m is not None:
                    lane["method"] = m
                if teacher is not None:
                    lane["teacher"] = teacher
                lanes.append(lane)
                lane_seeds.append(seed)
                lane_values.append(v)
                lane_demos.append(d)
                lane_teachers.append(teacher)
                lane_methods.append(m)
    # each dataset's own preset hyperparameters, as make_train applies them, then the value
    base = {d: spec.hyperparams(hp_d).as_arrays() for d, (_, hp_d) in presets.items()}
    per_lane = [base[d] for d in lane_demos]
    if methods:  # a guest method's lane: the host's at the guest's hyperparameters
        per_lane = [
            as_lane(hp_l, m).as_arrays() for hp_l, m in zip(per_lane, lane_methods, strict=True)
        ]
    margins = {}
    if teachers:  # B-Pref's thresholds relative to each dataset's demonstrations
        for d in datasets:
            path = dataset_path(args.task, d)
            demo = loaded[d] if d in loaded else load_env_demos(env, path, cfg.n_demos)
            margins[d] = float(segment_margin(demo, cfg.segment_length))
        per_lane = [
            hp_l.replace(teacher=bpref_teacher(t, margins[d])).as_arrays()
            for hp_l, t, d in zip(per_lane, lane_teachers, lane_demos, strict=True)
        ]
    stacked = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *per_lane)
    if args.field is not None:
        stacked = with_field(stacked, args.field, jnp.asarray(lane_values, jnp.float32))
    demos = None
    if len(datasets) > 1:
        demos = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *(loaded[d] for d in lane_demos))
    run = {
        "task": args.task,
        "method": args.method,
        "dataset": datasets[0],
        "field": args.field,
        "values": values,
        "seeds": seeds,
        **run_record(cfg, base[datasets[0]]),
    }
    if len(datasets) > 1:
        run["datasets"] = datasets
        run["hparams_per_dataset"] = {d: run_record(cfg, base[d])["hparams"] for d in datasets}
    if teachers:
        run["teachers"] = teachers
        run["teacher_margin"] = margins
    if methods:
        run["methods"] = methods
    if loaded:  # which build of each dataset (its card's arrays_sha256)
        run["demos_sha256"] = {d: dataset_sha256(dataset_path(args.task, d)) for d in datasets}
    return Sweep(trainer, stacked, lane_seeds, demos, lanes, run)


def _lane_host(methods: list[str], method: str) -> str:
    """The method whose program runs ``--methods`` as lanes: each is that method or a guest of
    it (``methods.AS_LANE_OF``); raises ``ValueError`` where none hosts them all."""
    if len(set(methods)) < len(methods):
        raise ValueError(f"--methods {','.join(methods)}: each method once")
    hosts = {AS_LANE_OF.get(m, (m, {}))[0] for m in methods}
    guests = ", ".join(f"{g} in {h}'s" for g, (h, _) in AS_LANE_OF.items())
    if len(hosts) > 1:
        raise ValueError(
            f"--methods {','.join(methods)}: no one program runs them all (lanes of another's "
            f"program: {guests})"
        )
    (host,) = hosts
    if method != host:
        raise ValueError(f"--methods {','.join(methods)} run in {host}'s program: --method {host}")
    return host


def shared_penalty(presets: dict[str, tuple]) -> dict[str, tuple]:
    """``{dataset: (config, hparams)}`` where the datasets' configurations differ in
    ``disc_grad_penalty`` alone as one weight W or none (hopper's L and M take 10, its H none,
    ``NO_GRAD_PENALTY``): every dataset at W, and the lanes of those without it at
    ``disc_grad_penalty_scale`` 0, the update without the penalty bit for bit (tested), so that
    they share one program (every lane pays for computing it). Otherwise ``presets`` as given,
    for the static check to refuse what differs."""
    weights = {cfg.disc_grad_penalty for cfg, _ in presets.values()}
    nonzero = weights - {0.0}
    if len(nonzero) != 1 or 0.0 not in weights:
        return presets
    (weight,) = nonzero
    out = {}
    for d, (cfg, hp) in presets.items():
        if cfg.disc_grad_penalty == 0.0:
            if float(hp.disc_grad_penalty_scale) != 1.0:
                return presets  # a scale given by hand: make_train's check names it
            cfg = dataclasses.replace(cfg, disc_grad_penalty=weight)
            hp = hp.replace(disc_grad_penalty_scale=0.0)
        out[d] = (cfg, hp)
    return out


def _check_cells(
    pattern: str,
    datasets: list[str],
    seeds: list[int],
    field: str | None,
    teachers: list[str],
    methods: list[str] = (),
) -> None:
    """``--cell-dirs``: lanes that are datasets, methods and distinct seeds alone, a folder for
    each dataset and method."""
    if field is not None or teachers:
        raise ValueError(
            "--cell-dirs writes a run per dataset, over the seeds: leave --field and --teachers out"
        )
    if len(set(datasets)) < len(datasets):
        raise ValueError(f"--cell-dirs: each dataset once, got {','.join(datasets)}")
    if len(datasets) > 1 and "{dataset}" not in pattern:
        raise ValueError(f"--cell-dirs {pattern}: put {{dataset}} in it, a folder per dataset")
    if len(set(seeds)) < len(seeds):
        raise ValueError(f"--cell-dirs: a run's seeds are distinct, got {seeds}")
    if len(methods) > 1 and "{method}" not in pattern:
        raise ValueError(f"--cell-dirs {pattern}: put {{method}} in it, a folder per method")


def cell_paths(
    pattern: str, datasets: list[str], methods: list[str] = (None,)
) -> dict[tuple[str, str | None], pathlib.Path]:
    """``--cell-dirs``'s folder of each dataset and method (``None``: the sweep's method)."""
    return {
        (d, m): pathlib.Path(pattern.replace("{dataset}", d).replace("{method}", m or ""))
        for d in datasets
        for m in methods
    }


def dataset_rows(
    rows: list[dict], lanes: list[dict], dataset: str, method: str
) -> tuple[list[int], list[dict]]:
    """The lanes of ``dataset`` and ``method`` (every lane where the sweep has one dataset, or
    one method) and their rows of ``metrics.jsonl`` as ``experiments.run`` writes them:
    ``method`` for ``lane``/``dataset``."""
    mine = [
        lane["lane"]
        for lane in lanes
        if lane.get("dataset", dataset) == dataset and lane.get("method", method) == method
    ]
    drop = ("chunk", "lane", "dataset", "seed")
    return mine, [
        {"chunk": r["chunk"], "seed": r["seed"], "method": method}
        | {k: v for k, v in r.items() if k not in drop}
        for r in rows
        if r["lane"] in mine
    ]


def write_cells(
    out: pathlib.Path,
    pattern: str,
    sweep: Sweep,
    state,
    method: str,
    summary: dict,
) -> list[pathlib.Path]:
    """Each dataset's lanes of the finished sweep in ``out`` as the run ``experiments.run``
    would write of them (``--cell-dirs``): ``run_config.json``, ``metrics.jsonl`` (the lanes'
    rows, each with ``method`` for ``lane``/``dataset``), ``summary.json`` and the task's report
    (``table.md``, the plots; seed 0's is the dataset's first lane). The summary's ``sweep``
    says where the lanes ran and their share of its training time (``share_s``: ``wall_s``,
    summed over the sweep's invocations, times the dataset's lanes over all; the summary's
    ``wall_s`` too), its ``timing`` the sweep's (throughput over every lane), and for PAIL
    ``demo_weights.jsonl`` (``run.write_demo_weights``, the lanes' own); the run's
    TensorBoard and checkpoints stay in ``out``. Returns the folders."""
    from experiments.readme_tables import method_wall_s
    from experiments.run import write_demo_weights, write_summary

    total = method_wall_s(out, method)  # over every invocation
    rows = read_jsonl(out / "metrics.jsonl")
    run = sweep.run
    datasets = run.get("datasets", [run["dataset"]])
    written = []
    for (d, guest), cell in cell_paths(pattern, datasets, run.get("methods", [None])).items():
        name = guest or method
        mine, cell_rows = dataset_rows(rows, sweep.lanes, d, name)
        seeds = [sweep.seeds[i] for i in mine]
        hparams = run.get("hparams_per_dataset", {}).get(d, run["hparams"])
        config = run["config"]
        if name != method:  # a guest's run: its own method, the lane's hyperparameters
            config = {**config, "method": name}
            hparams = {**hparams, **AS_LANE_OF[name][1]}
        record = {"config": config, "hparams": hparams}
        cell_run = {"task": run["task"], "dataset": d, "seeds": len(seeds),
                    "methods": {name: record}}  # fmt: skip
        if "demos_sha256" in run:
            cell_run["demos_sha256"] = run["demos_sha256"][d]
        if hasattr(sweep.trainer.env, "solver"):  # as experiments.run records it
            cell_run["solver"] = dataclasses.asdict(sweep.trainer.env.solver)
        cell.mkdir(parents=True, exist_ok=True)
        (cell / "run_config.json").write_text(json.dumps(cell_run, indent=2) + "\n")
        (cell / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in cell_rows))
        where = {
            "out": str(out),
            "lanes": mine,
            "of": len(sweep.lanes),
            "wall_s": total,
            "share_s": total * len(mine) / len(sweep.lanes),
            "program": method,  # the method whose program ran the lanes
        }
        extra = {"hardware": summary["hardware"], "invocations": summary["invocations"],
                 "sweep": where}  # fmt: skip
        first = (sweep.trainer, take_seed(state, mine[0]))
        write_summary(
            cell,
            cell_run,
            seeds,
            summary["command"],
            {name: sweep.trainer},
            {name: first},
            {name: summary["timing"]},  # the sweep's program: every lane's steps
            where["share_s"],
            extra,
        )
        write_demo_weights(cell, {name: sweep.trainer}, {name: state}, seeds, index=mine)
        written.append(cell)
    return written


def execute(args: SweepArgs, argv: list[str]) -> int:
    """Run (or continue) the sweep ``args`` asks for; returns the exit status."""
    try:
        sweep = build(args)
    except (ValueError, DemoFileError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    trainer, stacked, seeds, demos, lanes, run = sweep
    lanes_of = "teachers" if args.teachers else "methods" if args.methods else "datasets"
    name = args.field or lanes_of
    out = pathlib.Path(args.out or f"results/sweeps/{args.task}-{args.method}-{name}")
    metrics_path, timing_path = out / "metrics.jsonl", out / "timing.jsonl"
    if args.cell_dirs is not None and not args.control.resume:
        from experiments.run import RUN_FILES

        datasets = run.get("datasets", [run["dataset"]])
        for cell in cell_paths(args.cell_dirs, datasets, run.get("methods", [None])).values():
            if any((cell / f).exists() for f in RUN_FILES):
                print(f"error: --cell-dirs: {cell} holds another run; move it away first",
                      file=sys.stderr)  # fmt: skip
                return 2
    try:
        open_run_dir(
            out,
            run,
            config="run_config.json",
            markers=SWEEP_FILES,
            fresh=("metrics.jsonl", "timing.jsonl"),
            resume=args.control.resume,
            overwrite=args.control.overwrite,
            cli="experiments.sweep",
            what="sweep",
            stored_as=lambda stored: with_later_keys(with_legacy_fields(stored, run), run),
        )
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2

    cfg = trainer.config
    ckpt = Checkpointer(out / "checkpoints", keep=args.keep)
    state, start = None, 0
    if args.control.resume:
        start, state = resume_state(
            trainer, seeds, ckpt, metrics_path, hparams=stacked, demos=demos
        )
    writer = JsonlWriter(metrics_path, append=True)
    names = [_lane_name(lane, args.field, s) for lane, s in zip(lanes, seeds, strict=True)]
    tensorboard = TensorBoardWriter(
        [out / "tensorboard" / name for name in names],
        purge_step=start * cfg.iterations_per_chunk * cfg.n_envs,
    )
    timing_log = JsonlWriter(timing_path, append=True)
    stamp = invocation_stamp(timing_path, "experiments.sweep", argv) | {"method": args.method}
    t_start = time.perf_counter()
    out_of_time = WallBudget(args.control.max_wall, t_start)

    with Interrupt() as interrupt:
        stops = ChunkStops(
            ckpt, cfg.n_chunks, args.control.checkpoint_every, interrupt, out_of_time
        )

        def on_chunk(c: int, s, host: dict[str, np.ndarray]) -> None:
            writer.write_chunk(c, host, seeds, lanes)
            tensorboard.write_chunk(host)
            stops.after_chunk(c, s)
            wall = round(time.perf_counter() - t_start, 1)
            timing_log.write(stamp | {"chunk": c, "env_steps": int(host["env_steps"][0]),
                                      "wall_s": wall})  # fmt: skip
            print(f"chunk {c + 1}/{cfg.n_chunks} -> {_evals(host, names)}", flush=True)

        try:
            state, _, timing = run_seeds(
                trainer,
                seeds,
                stacked,
                hparams_per_seed=True,
                on_chunk=on_chunk,
                progress=not args.control.no_progress,
                desc=f"{args.task}/{args.method} {name} x{len(lanes)}",
                demos=demos,
                state=state,
                start_chunk=start,
                stop=stops,
            )
        finally:
            ckpt.close()
            tensorboard.close()
        status = stops.exit_status()
        if status is not None:
            return status
    final = final_rows(read_jsonl(metrics_path), lanes, cfg.n_chunks)
    if final is None:
        print(f"error: {metrics_path} lacks the last chunk's rows although the sweep's "
              "checkpoint is complete (an older copy of the file?); no summary written",
              file=sys.stderr)  # fmt: skip
        return 4
    summary = {
        "task": args.task,
        "method": args.method,
        "dataset": run["dataset"],
        "field": args.field,
        "values": list(args.values),
        "datasets": run.get("datasets", [run["dataset"]]),
        "methods": list(args.methods) or [args.method],
        "seeds": seeds,
        "command": stamp["command"],
        "hardware": stamp["hardware"],
        "versions": versions(),
        "date": stamp["date"],
        "wall_s": time.perf_counter() - t_start,
        "timing": timing,
        "invocations": invocations(read_jsonl(timing_path)),
        "final": final,
        "run": run,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    report(out)  # table.md: each group of lanes (dataset, teacher, value) over its seeds
    if method_spec(args.method).demo_weighting == "preference":
        write_lane_weights(out, trainer, state, lanes, seeds, args.field)
    print((out / "table.md").read_text(), end="")
    if args.cell_dirs is not None:
        cells = write_cells(out, args.cell_dirs, sweep, state, args.method, summary)
        print(f"each dataset's run in {', '.join(f'{c}/' for c in cells)}")
    print(f"results in {out}/")
    return 0


def write_lane_weights(
    out: pathlib.Path, trainer: Trainer, state, lanes: list[dict], seeds: list[int], field
) -> None:
    """Each lane's demonstrations at the sweep's end, as ``experiments.run``'s
    ``preference_weights.png`` shows seed 0's: a row per lane in ``WEIGHTS_FILE``
    (``locomotion_report.demo_weight_rows``: the lane's keys, its seed, and per demonstration
    its oracle and preference return, its weight rho of Eq. 6 and whether it is one of the
    initial ones), and ``preference_weights.png``, rho against the oracle return, a panel per
    group of lanes (everything but the seed), a colour per seed, each seed's exp(weight
    entropy) in the legend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from experiments.locomotion_report import (
        WEIGHTS_FILE,
        demo_weight_rows,
        scatter_demos,
        spread,
    )

    rows = demo_weight_rows(trainer, state, lanes, seeds)
    (out / WEIGHTS_FILE).write_text("".join(json.dumps(r) + "\n" for r in rows))
    groups: dict[str, list[dict]] = {}
    for r in rows:
        key = {k: v for k, v in r.items() if k in lanes[0] and k != "lane"}
        groups.setdefault(_lane_name(key, field, None), []).append(r)
    ncols = min(4, len(groups))
    nrows = -(-len(groups) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4 * ncols, 3.5 * nrows), squeeze=False)
    for ax in axes.flat[len(groups) :]:
        ax.set_visible(False)
    for ax, (name, members) in zip(axes.flat, groups.items(), strict=False):
        for r in members:
            scatter_demos(ax, r, "weight", "weight rho", prefix=f"seed {r['seed']} "
                          f"(exp H {spread(r['weight']):.1f}): ",
                          color=f"C{r['seed'] % 10}")  # fmt: skip
        ax.set_title(name or "all lanes", fontsize=9)
        ax.legend(fontsize=5)
    fig.tight_layout()
    fig.savefig(out / "preference_weights.png", dpi=150)
    plt.close(fig)


def with_field(hp: Hyperparams, field: str, value) -> Hyperparams:
    """``hp`` with the traced ``field`` at ``value``: a ``Hyperparams`` field, or a teacher
    parameter as ``teacher.<name>`` (``--field teacher.mistake_prob``: the paper's Figure 8,
    PAIL under error rates of the teacher's labels)."""
    if field.startswith("teacher."):
        return hp.replace(teacher=hp.teacher.replace(**{field.removeprefix("teacher."): value}))
    return hp.replace(**{field: value})


def final_rows(rows: list[dict], lanes: list[dict], n_chunks: int) -> list[dict] | None:
    """Per lane (``lanes[i]``: its number, the field's value, its dataset): those, its seed and
    env steps, each ``eval/*`` metric's last value and the mean of its last three
    (``<name>_last3``); ``None`` if a lane lacks the last chunk's row."""
    final = []
    for lane in lanes:
        mine = sorted((r for r in rows if r["lane"] == lane["lane"]), key=lambda r: r["chunk"])
        if not mine or mine[-1]["chunk"] != n_chunks - 1:
            return None
        head = {k: mine[-1][k] for k in (*lane, "seed", "env_steps")}
        evals = [k for k in mine[-1] if k.startswith("eval/")]
        final.append(
            head
            | {k: mine[-1][k] for k in evals}
            | {f"{k}_last3": float(np.mean([r[k] for r in mine[-3:]])) for k in evals}
        )
    return final


def _lane_name(lane: dict, field: str | None, seed: int | None) -> str:
    """``[<dataset>-][<method>-][<teacher>-][<field>=<value>-]seed<s>``: the lane's TensorBoard
    run and log label; without ``seed<s>`` where ``seed`` is None (its group's name)."""
    parts = [lane[k] for k in ("dataset", "method", "teacher") if k in lane]
    parts += [f"{field}={lane[field]:g}"] if field is not None else []
    return "-".join([*parts, *([f"seed{seed}"] if seed is not None else [])])


def _evals(host: dict[str, np.ndarray], names: list[str]) -> str:
    """The chunk's evaluation per lane, for the log line."""
    if "eval/arrival_rate" in host:
        arr, out = 100 * host["eval/arrival_rate"], 100 * host["eval/out_rate"]
        return "arrival/out %: " + ", ".join(
            f"{n}: {arr[i]:.1f}/{out[i]:.1f}" for i, n in enumerate(names)
        )
    return "eval return: " + ", ".join(
        f"{n}: {host['eval/return'][i]:.1f}" for i, n in enumerate(names)
    )


if __name__ == "__main__":
    sys.exit(main())
