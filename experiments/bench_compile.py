"""``python -m experiments.bench_compile --task hopper``: compile time, cold and warm.

Times the compile of a run's two programs (the seed-vmapped ``init`` and ``chunk`` of the
task's preset, as ``runner.run_seeds`` jits them) in fresh processes that share one persistent
XLA compilation cache (``JAX_COMPILATION_CACHE_DIR``, a new folder unless ``--cache-dir``):

  ``none``  no persistent cache (what a run did before the CLI turned the cache on);
  ``cold``  an empty cache: XLA compiles, and the programs are written to the cache;
  ``warm``  the same cache again: a second ``make experiment`` of the same shapes.

Each program is traced, lowered and compiled ahead of time (``jax.jit(...).trace``, ``.lower``,
``.compile``), so the three stages are timed apart; nothing runs. ``cache_hits`` /
``cache_misses`` come from jax's monitoring events. Tracing and lowering happen in every
process (the cache holds compiled executables, keyed by the lowered program), so a warm start
still pays them. ``program_chars`` is the size of the lowered StableHLO text: a measure of how
much code the step traces (a phase traced twice shows up there). Appends one JSON line per
mode to ``bench/compile.jsonl`` (``started`` names the invocation).

``--levers`` (``experiments.bench``'s: a ``TrainConfig`` switch, or a lever of the code set
``=false``, e.g. ``carried_metrics=false``) traces the programs with those changes; the rows
carry ``levers``, and the README's compile table leaves them out. The trace time with and
without a lever, in the same invocation's processes, says what it costs the trace.
"""

import argparse
import contextlib
import dataclasses
import datetime
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

MODES = ("none", "cold", "warm")


def child(task: str, method: str, dataset: str, seeds: int, levers: list[str]) -> dict:
    """One process's trace / lower / compile times of ``init`` and ``chunk`` (seconds), with
    ``levers`` (``--levers`` entries, already checked) applied."""
    from jax import monitoring

    import envs
    from experiments.bench import code_lever_off, lever_change
    from experiments.demos import dataset_path, load_env_demos
    from pail_jax.presets import PRESETS
    from pail_jax.runner import compile_fns
    from pail_jax.train import make_train

    events = {"hits": 0, "misses": 0}

    def on_event(event: str, **_kw) -> None:
        for name in events:
            if event == f"/jax/compilation_cache/cache_{name}":
                events[name] += 1

    monitoring.register_event_listener(on_event)
    t0 = time.perf_counter()
    cfg, hp = PRESETS[task](method, dataset)
    codes = []
    for lever in levers:
        change, code = lever_change(lever, cfg)
        cfg = dataclasses.replace(cfg, **change)
        codes.append(code)
    env = envs.make(task)
    demos = (
        None if method == "sac" else load_env_demos(env, dataset_path(task, dataset), cfg.n_demos)
    )
    trainer = make_train(cfg, env, demos, hp)
    build_s = time.perf_counter() - t0
    init, chunk = compile_fns(trainer)
    with contextlib.ExitStack() as off:  # the code levers stay off while the programs trace
        for code in codes:
            off.enter_context(code_lever_off(code))
        row = _timed(init, chunk, trainer, seeds)
    row["build_s"] = round(build_s, 2)
    row["total_s"] = round(time.perf_counter() - t0, 2)
    row["cache_hits"], row["cache_misses"] = events["hits"], events["misses"]
    return row


def _timed(init, chunk, trainer, seeds: int) -> dict:
    """Trace, lower and compile ``init`` and ``chunk`` ahead of time: their seconds."""
    import jax
    import jax.numpy as jnp

    from pail_jax.metrics import hardware
    from pail_jax.runner import seed_keys

    device = jax.local_devices()[0]
    sharding = jax.sharding.SingleDeviceSharding(device)
    keys = jax.device_put(seed_keys(list(range(seeds))), device)
    row = {"hardware": hardware()}
    for name, fn, args in (
        ("init", init, (keys, trainer.default_hparams)),
        ("chunk", chunk, None),
    ):
        if args is None:  # the chunk takes the committed state (runner.commit), as a run does
            shapes = jax.eval_shape(init, keys, trainer.default_hparams)
            state = jax.tree_util.tree_map(
                lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=sharding), shapes
            )
            args = (state, jnp.int32(0))
        t = time.perf_counter()
        traced = fn.trace(*args)
        t_trace = time.perf_counter()
        lowered = traced.lower()
        t_lower = time.perf_counter()
        lowered.compile()
        t_compile = time.perf_counter()
        row[name] = {
            "trace_s": round(t_trace - t, 2),
            "lower_s": round(t_lower - t_trace, 2),
            "compile_s": round(t_compile - t_lower, 2),
            "program_chars": len(lowered.as_text()),
        }
    return row


def check_levers(task: str, method: str, dataset: str, levers: list[str]) -> None:
    """Raises ValueError for a ``--levers`` entry that ``experiments.bench`` would refuse."""
    from experiments.bench import lever_change
    from pail_jax.presets import PRESETS

    cfg, _ = PRESETS[task](method, dataset)
    for lever in levers:
        cfg = dataclasses.replace(cfg, **lever_change(lever, cfg)[0])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--task", default="hopper")
    p.add_argument("--method", default="pail")
    p.add_argument("--dataset", default="M")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--modes", default=",".join(MODES), help="of none, cold, warm (in order)")
    p.add_argument("--cache-dir", default=None, help="default: a new temporary folder")
    p.add_argument(
        "--levers",
        default="",
        help="comma-separated, as experiments.bench's: e.g. carried_metrics=false",
    )
    p.add_argument("--out", default="bench/compile.jsonl")
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child:
        levers = args.levers.split(",") if args.levers else []
        row = child(args.task, args.method, args.dataset, args.seeds, levers)
        print(json.dumps(row), flush=True)
        return 0
    from pail_jax.metrics import command_line
    from pail_jax.presets import PRESETS, check_dataset

    modes = args.modes.split(",")
    try:
        if args.task not in PRESETS:
            raise ValueError(f"unknown task {args.task!r}; valid tasks: {', '.join(PRESETS)}")
        check_dataset(args.task, args.dataset)
        if bad := [m for m in modes if m not in MODES]:
            raise ValueError(f"unknown modes {bad}; valid: {', '.join(MODES)}")
        if args.seeds < 1:
            raise ValueError("--seeds must be >= 1")
        levers = args.levers.split(",") if args.levers else []
        check_levers(args.task, args.method, args.dataset, levers)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    cache = args.cache_dir or tempfile.mkdtemp(prefix="pail-jax-compile-bench-")
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-m", "experiments.bench_compile", "--child", "--task", args.task]
    cmd += ["--method", args.method, "--dataset", args.dataset, "--seeds", str(args.seeds)]
    cmd += ["--levers", args.levers] if levers else []
    print(f"| {args.task} {args.method}, {args.seeds} seeds | init trace / lower / compile (s) "
          "| chunk trace / lower / compile (s) | process total (s) | cache hits |")  # fmt: skip
    print("| --- | --- | --- | --- | --- |")
    status, started = 0, datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    for mode in modes:
        env = dict(os.environ, JAX_COMPILATION_CACHE_DIR="" if mode == "none" else cache)
        done = subprocess.run(cmd, env=env, capture_output=True, text=True)
        if done.returncode:
            print(f"error: the {mode} process failed:\n{done.stderr[-3000:]}", file=sys.stderr)
            status = 1
            continue
        row = json.loads(done.stdout.strip().splitlines()[-1])
        row = {
            "task": args.task,
            "method": args.method,
            "dataset": args.dataset,
            "seeds": args.seeds,
            "mode": mode,
            **row,
            **({"levers": levers} if levers else {}),
            "xla_flags": os.environ.get("XLA_FLAGS", ""),
            "date": datetime.date.today().isoformat(),
            "started": started,  # one invocation's rows (README's table: the newest)
            "command": command_line("experiments.bench_compile", argv),
        }
        with out.open("a") as f:
            f.write(json.dumps(row) + "\n")
        stages = lambda r: f"{r['trace_s']} / {r['lower_s']} / {r['compile_s']}"
        print(f"| {mode} | {stages(row['init'])} | {stages(row['chunk'])} | {row['total_s']} "
              f"| {row['cache_hits']} |", flush=True)  # fmt: skip
    return status


if __name__ == "__main__":
    sys.exit(main())
