"""``python -m experiments.profile_step --task hopper``: where one chunk of the train step spends
its time, from a ``jax.profiler`` trace.

Builds the task's preset (PAIL unless ``--method``) with ``--iterations`` iterations per chunk,
compiles and runs one chunk, then traces the next one (``jax.profiler.trace`` with a Perfetto
trace) and sums the trace's complete events by device stream and by name. Writes the raw trace
under ``--trace-dir`` and one JSON summary line (top events per stream, their share of the
stream's busy time, the chunk's wall time) to ``--out`` (``bench/profile_<task>.jsonl``).
"""

import argparse
import collections
import dataclasses
import datetime
import gzip
import json
import pathlib
import sys
import time


def summarise(trace: dict, top: int) -> dict:
    """``{stream: {"busy_ms", "events": [[name, ms, count, share], ...]}}`` of a Chrome/Perfetto
    trace's complete (``"ph": "X"``) events, streams named by their process and thread."""
    names = {}
    for e in trace.get("traceEvents", []):
        if e.get("ph") == "M" and e.get("name") in ("process_name", "thread_name"):
            key = (e["pid"], None) if e["name"] == "process_name" else (e["pid"], e.get("tid"))
            names[key] = e["args"]["name"]
    per_stream: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    counts: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    for e in trace.get("traceEvents", []):
        if e.get("ph") != "X" or "dur" not in e:
            continue
        process = names.get((e["pid"], None), e["pid"])
        stream = f"{process} / {names.get((e['pid'], e.get('tid')), e.get('tid'))}"
        per_stream[stream][e["name"]] += e["dur"] / 1000.0
        counts[stream][e["name"]] += 1
    out = {}
    for stream, c in per_stream.items():
        busy = sum(c.values())
        out[stream] = {
            "busy_ms": round(busy, 3),
            "events": [
                [name, round(ms, 3), counts[stream][name], round(ms / busy, 4) if busy else 0.0]
                for name, ms in c.most_common(top)
            ],
        }
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--task", default="hopper")
    p.add_argument("--method", default="pail")
    p.add_argument("--dataset", default="M")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--iterations", type=int, default=100, help="iterations per chunk")
    p.add_argument("--top", type=int, default=25, help="events kept per stream")
    p.add_argument("--trace-dir", default="/tmp/pail-profile")
    p.add_argument("--out", default=None, help="default bench/profile_<task>.jsonl")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE")
    args = p.parse_args(argv)

    import jax
    import jax.numpy as jnp

    import envs
    from experiments.demos import dataset_path, load_env_demos
    from pail_jax.config import apply_overrides
    from pail_jax.metrics import hardware, versions
    from pail_jax.presets import PRESETS
    from pail_jax.runner import compile_fns, seed_keys
    from pail_jax.train import make_train

    try:
        if args.task not in PRESETS:
            raise ValueError(f"unknown task {args.task!r}; valid tasks: {', '.join(PRESETS)}")
        cfg, hp = PRESETS[args.task](args.method, args.dataset)
        ipc = args.iterations
        steps = 2 * ipc * cfg.n_envs  # two chunks: one to compile, one traced
        cfg = dataclasses.replace(
            cfg,
            total_env_steps=steps,
            iterations_per_chunk=ipc,
            aug_every_env_steps=ipc * cfg.n_envs,
            warmup_env_steps=min(cfg.warmup_env_steps, ipc * cfg.n_envs),
        )
        cfg, hp = apply_overrides(cfg, hp, args.set)
        env = envs.make(args.task)
        demos = None
        if args.method != "sac":
            demos = load_env_demos(env, dataset_path(args.task, args.dataset), cfg.n_demos)
        trainer = make_train(cfg, env, demos, hp)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    init, chunk = compile_fns(trainer)
    t0 = time.perf_counter()
    state = init(seed_keys(list(range(args.seeds))), trainer.default_hparams)
    state, m = chunk(state, jnp.int32(0))  # the warm-up chunk (past cfg.warmup_env_steps)
    jax.block_until_ready(m)
    compile_s = time.perf_counter() - t0
    trace_dir = pathlib.Path(args.trace_dir)
    with jax.profiler.trace(str(trace_dir), create_perfetto_trace=True):
        t1 = time.perf_counter()
        state, m = chunk(state, jnp.int32(1))
        jax.block_until_ready(m)
        wall = time.perf_counter() - t1
    newest = max(trace_dir.rglob("perfetto_trace.json.gz"), key=lambda f: f.stat().st_mtime)
    trace = json.loads(gzip.decompress(newest.read_bytes()))
    row = {
        "task": args.task,
        "method": args.method,
        "seeds": args.seeds,
        "iterations": ipc,
        "n_envs": cfg.n_envs,
        "compile_and_first_chunk_s": round(compile_s, 2),
        "traced_chunk_wall_s": round(wall, 4),
        "ms_per_iteration": round(1000 * wall / ipc, 3),
        "streams": summarise(trace, args.top),
        "trace": str(newest),
        "set": args.set,
        "hardware": hardware(),
        "versions": versions(),
        "date": datetime.date.today().isoformat(),
    }
    out = pathlib.Path(args.out or f"bench/profile_{args.task}.jsonl")
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("a") as f:
        f.write(json.dumps(row) + "\n")
    print(f"{args.task} x{args.seeds} seeds: {row['ms_per_iteration']} ms per iteration")
    for stream, s in sorted(row["streams"].items(), key=lambda kv: -kv[1]["busy_ms"])[:4]:
        print(f"  {stream}: busy {s['busy_ms']:.1f} ms")
        for name, ms, n, share in s["events"][:8]:
            print(f"    {100 * share:5.1f} %  {ms:9.2f} ms  x{n:<6d} {name[:90]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
