"""``python -m experiments.bench_knn``: PEBBLE's k-NN state entropy, blocked against brute force.

Times ``losses.knn_state_entropy`` (a matrix product ranks the reference in blocks, exact norms
over the ``k + 1`` nearest blocks) against the brute force it replaced (the norm of every
``[B, K, O]`` difference, then ``k`` strike-out passes), each as ``--updates`` calls inside one
jitted ``lax.scan`` as in an update phase, for the ``(K, O)`` of each ``--shapes`` entry (the
reference rows and the observation size; GridWorld's unsupervised phase has about 6 000 rows of
2, hopper's 10 000 of 11). Compile (first call) and steady state (the mean of three calls after
it) are reported apart, with how many of the ``B`` rewards differ from the brute force's and by
how much. ``--grid`` rounds the reference to a grid, so that duplicate states (exact ties)
occur. Appends one JSON line per shape and implementation to ``bench/knn.jsonl``.
"""

import argparse
import json
import pathlib
import time

import jax
import jax.numpy as jnp
import numpy as np

from pail_jax import losses
from pail_jax.losses.exploration import kth_smallest
from pail_jax.metrics import command_line, hardware


def brute_force(obs: jax.Array, reference: jax.Array, valid: jax.Array, k: int) -> jax.Array:
    """The (k+1)-th smallest of all ``[B, K]`` exact distances (B-Pref's computation)."""
    d = jnp.linalg.norm(obs[:, None, :] - reference[None, :, :], axis=-1)
    return kth_smallest(jnp.where(valid[None, :], d, jnp.inf), k)


def time_one(fn, obs, ref, valid, k: int, updates: int) -> tuple[float, float, np.ndarray]:
    """``(compile_s, steady ms per call, rewards [B])`` of ``fn`` called ``updates`` times in a
    scan (each call's input shifted by the carry so that none is hoisted out of the loop)."""

    @jax.jit
    def run(o, r, v):
        body = lambda c, _: (c + 1e-30 * jnp.sum(fn(o + c, r, v, k)), None)
        return jax.lax.scan(body, jnp.zeros(()), None, length=updates)[0]

    t0 = time.perf_counter()
    jax.block_until_ready(run(obs, ref, valid))
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(3):
        jax.block_until_ready(run(obs, ref, valid))
    steady_ms = (time.perf_counter() - t0) / 3 / updates * 1e3
    return compile_s, steady_ms, np.asarray(jax.jit(fn, static_argnums=3)(obs, ref, valid, k))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--shapes", default="6000x2,10000x11,10000x67", help="KxO, comma-separated")
    p.add_argument("--batch", type=int, default=256, help="B, the SAC batch")
    p.add_argument("--k", type=int, default=5)
    p.add_argument("--updates", type=int, default=20)
    p.add_argument("--grid", action="store_true", help="reference rounded to a grid (ties)")
    p.add_argument("--out", default="bench/knn.jsonl")
    args = p.parse_args(argv)
    rows = []
    for shape in args.shapes.split(","):
        n_ref, n_obs = (int(x) for x in shape.split("x"))
        rng = np.random.default_rng(0)
        ref = rng.normal(size=(n_ref, n_obs)).astype(np.float32) * 5 + 3
        if args.grid:
            ref = np.round(ref * 3) / 3
        valid = np.arange(n_ref) < int(0.9 * n_ref)  # a replay not yet full
        obs = ref[rng.integers(0, int(0.9 * n_ref), args.batch)]
        obs, ref, valid = jnp.asarray(obs), jnp.asarray(ref), jnp.asarray(valid)
        base = None
        for name, fn in (("brute_force", brute_force), ("blocked", losses.knn_state_entropy)):
            compile_s, ms, r = time_one(fn, obs, ref, valid, args.k, args.updates)
            base = r if base is None else base
            rel = np.abs(r - base) / np.maximum(base, 1e-12)
            row = {
                "impl": name,
                "reference_rows": n_ref,
                "obs_size": n_obs,
                "batch": args.batch,
                "k": args.k,
                "grid": args.grid,
                "compile_s": round(compile_s, 3),
                "ms_per_call": round(ms, 3),
                "rewards_differing": int(np.sum(r != base)),
                "max_rel_difference": float(rel.max()),
                "hardware": hardware(),
                "date": time.strftime("%Y-%m-%d"),
                "command": command_line("experiments.bench_knn", argv),
            }
            rows.append(row)
            differ = f"{row['rewards_differing']}/{args.batch} (max rel {rel.max():.1e})"
            print(f"K={n_ref} O={n_obs} {name:12s} {ms:8.2f} ms/call, compile {compile_s:.1f} s, "
                  f"differing {differ}")  # fmt: skip
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("a") as f:
        f.writelines(json.dumps(r) + "\n" for r in rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
