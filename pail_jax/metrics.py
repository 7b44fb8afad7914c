"""Host-side metric writers: JSONL (one line per chunk and seed), TensorBoard event files (one
run per seed) and, when installed and asked for, Weights & Biases."""

import datetime
import json
import os
import pathlib
import shlex
import sys
from collections.abc import Callable
from typing import Any

import numpy as np


def hardware() -> str:
    """The first device, CPU count and jax version, for the record beside every number."""
    import jax

    dev = jax.devices()[0]
    return f"{dev.platform}:{dev.device_kind}, {os.cpu_count()} cpus, jax {jax.__version__}"


PACKAGES = ("jax", "jaxlib", "flax", "optax", "chex", "numpy", "mujoco", "mujoco-mjx", "brax",
            "dm-control")  # fmt: skip


def versions() -> dict[str, str]:
    """The installed versions of the packages a result depends on (``None`` if missing)."""
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for name in PACKAGES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def command_line(module: str, argv: list[str] | None) -> str:
    """``python -m <module> <args>`` as run: ``argv`` where a caller passed one, else the CLI's,
    each argument quoted where the shell needs it (``--bench-args '--seeds 1'``)."""
    return shlex.join(["python", "-m", module, *(argv if argv is not None else sys.argv[1:])])


def config_diff(stored: Any, given: Any, prefix: str = "") -> list[str]:
    """Every leaf where two JSON-like configs differ, as ``"a.b (stored x, given y)"``."""
    if isinstance(stored, dict) and isinstance(given, dict):
        out = []
        for k in sorted(set(stored) | set(given)):
            out += config_diff(stored.get(k), given.get(k), f"{prefix}{k}.")
        return out
    return [] if stored == given else [f"{prefix[:-1]} (stored {stored}, given {given})"]


def resume_conflict(out: str | pathlib.Path, stored: Any, given: Any) -> str | None:
    """The error for ``--resume`` into ``out`` whose stored config differs from the given one
    (naming every differing field), or ``None`` when they agree."""
    diff = config_diff(stored, given)
    if not diff:
        return None
    return f"--resume: {out} was started with another configuration: " + "; ".join(diff)


def invocations(rows: list[dict]) -> list[dict]:
    """``timing.jsonl`` rows grouped by invocation: its command, hardware, date, ``XLA_FLAGS``
    (rows since 2026-12-24), the chunks ``[first, last]`` it ran per method and its wall seconds
    at its last chunk."""
    out: dict[int, dict] = {}
    keys = ("invocation", "command", "hardware", "date", "xla_flags")
    for r in rows:
        inv = out.setdefault(r["invocation"], {k: r[k] for k in keys if k in r} | {"chunks": {}})
        first, _ = inv["chunks"].get(r["method"], (r["chunk"], r["chunk"]))
        inv["chunks"][r["method"]] = (first, r["chunk"])
        inv["wall_s"] = r["wall_s"]
    return list(out.values())


def read_jsonl(path: str | pathlib.Path) -> list[dict]:
    """The rows of a JSONL file (none if it does not exist; blank lines skipped)."""
    path = pathlib.Path(path)
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def keep_rows(path: str | pathlib.Path, keep: Callable[[dict], bool]) -> list[dict]:
    """Rewrite the JSONL file ``path`` with only the rows ``keep`` accepts (a resumed run drops
    the rows of the chunks it runs again); returns them."""
    rows = [r for r in read_jsonl(path) if keep(r)]
    pathlib.Path(path).write_text("".join(json.dumps(r) + "\n" for r in rows))
    return rows


def invocation_stamp(timing_path: str | pathlib.Path, module: str, argv: list[str] | None) -> dict:
    """What each ``timing.jsonl`` row of this call carries: its invocation number (one more
    than the file's last), command line, hardware, date and ``XLA_FLAGS`` (on a GPU, whether
    ``--deterministic`` or ``--no-autotune`` was on); a note on stderr where the flags differ
    from the last invocation's."""
    rows = read_jsonl(timing_path)
    flags = os.environ.get("XLA_FLAGS", "")
    last = max(rows, key=lambda r: r["invocation"], default={})
    if "xla_flags" in last and last["xla_flags"] != flags:
        print(
            f"note: XLA_FLAGS {flags!r} differ from invocation {last['invocation']}'s "
            f"{last['xla_flags']!r} (--deterministic or --no-autotune on one and not the "
            "other?): on a GPU this invocation's chunks may differ from what that one would "
            "have run",
            file=sys.stderr,
            flush=True,
        )
    return {
        "invocation": 1 + max((r["invocation"] for r in rows), default=0),
        "command": command_line(module, argv),
        "hardware": hardware(),
        "date": datetime.date.today().isoformat(),
        "xla_flags": flags,
    }


class JsonlWriter:
    """Appends ``{"chunk": c, "seed": s, "method": m, name: value, ...}`` lines to a file."""

    def __init__(self, path: str | pathlib.Path, *, append: bool = False):
        self.path = pathlib.Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if not append:
            self.path.write_text("")

    def write(self, *rows: dict[str, Any]) -> None:
        """Append each row as one JSON line."""
        with self.path.open("a") as f:
            f.writelines(json.dumps(row) + "\n" for row in rows)

    def write_chunk(
        self,
        chunk: int,
        metrics: dict[str, np.ndarray],
        seeds: list[int],
        lanes: list[dict[str, Any]] | None = None,
        **extra: Any,
    ) -> None:
        """One row per seed of a chunk's ``[S, ...]`` metrics (``[S]`` as numbers, ``[S, K]``
        such as ``evalpoints/*`` as lists), with ``extra`` in every row and ``lanes[i]`` (a
        sweep's value) in row ``i``'s."""
        lanes = lanes or [{} for _ in seeds]
        self.write(
            *(
                {"chunk": chunk, **lane, "seed": seed, **extra}
                | {k: np.asarray(v)[i].tolist() for k, v in metrics.items()}
                for i, (seed, lane) in enumerate(zip(seeds, lanes, strict=True))
            )
        )


def _scalars(metrics: dict[str, np.ndarray], i: int) -> dict[str, float]:
    """Seed ``i``'s scalar metrics as floats (flags as 0/1; per-episode arrays left out)."""
    out = {}
    for k, v in metrics.items():
        x = np.asarray(v)[i]
        if x.ndim == 0 and k != "env_steps":
            out[k] = float(x)
    return out


def eval_points(metrics: dict[str, Any], i: int) -> list[tuple[str, list, list]]:
    """``(name, env steps, values)`` of seed ``i``'s ``evalpoints/<name>`` series of a chunk
    (``[S, K]`` arrays, ``eval_points > 1``); empty without them."""
    pick = lambda v: np.asarray(v)[i].tolist()
    if "evalpoints/env_steps" not in metrics:
        return []
    steps = pick(metrics["evalpoints/env_steps"])
    return [
        (k, steps, pick(v))
        for k, v in metrics.items()
        if k.startswith("evalpoints/") and k != "evalpoints/env_steps"
    ]


class TensorBoardWriter:
    """Scalar event files for TensorBoard (tensorboardX): one log folder per seed, ``dirs[i]``
    for seed ``i``, so TensorBoard overlays the seeds; the step is the env step.
    ``purge_step`` (a resumed run's first env step) hides what an earlier invocation logged
    from there on, as the JSONL files drop those rows."""

    def __init__(self, dirs: list[pathlib.Path], *, purge_step: int | None = None):
        from tensorboardX import SummaryWriter

        self.writers = [
            SummaryWriter(logdir=str(d), purge_step=purge_step or None, flush_secs=10) for d in dirs
        ]

    def write_chunk(self, metrics: dict[str, np.ndarray]) -> None:
        """Seed ``i``'s scalars at its env step, and each ``evalpoints/*`` value at its own."""
        for i, w in enumerate(self.writers):
            step = int(np.asarray(metrics["env_steps"])[i])
            for k, v in _scalars(metrics, i).items():
                w.add_scalar(k, v, step)
            for k, steps, values in eval_points(metrics, i):
                for at, v in zip(steps, values, strict=True):
                    w.add_scalar(k, v, at)
            w.flush()

    def close(self) -> None:
        for w in self.writers:
            w.close()


WANDB_MISSING = "--wandb needs the wandb package, which is not installed (pip install wandb)"


class WandbWriter:
    """One Weights & Biases run per method (``--wandb PROJECT``), every seed's scalars under
    ``seed<s>/``, step = env steps. ``ValueError`` if the ``wandb`` package is missing."""

    def __init__(self, project: str, name: str, config: dict, seeds: list[int]):
        try:
            import wandb
        except ImportError:
            raise ValueError(WANDB_MISSING) from None
        self.seeds = seeds
        self.run = wandb.init(project=project, name=name, config=config, reinit=True)

    def write_chunk(self, metrics: dict[str, np.ndarray]) -> None:
        """The chunk's ``evalpoints/*`` at their env steps (all before or at the chunk's
        end, so W&B's steps only grow), then every seed's scalars at the chunk's end."""
        series = [eval_points(metrics, i) for i in range(len(self.seeds))]
        for j, at in enumerate(series[0][0][1] if series and series[0] else []):
            pairs = zip(self.seeds, series, strict=True)
            point = {f"seed{s}/{k}": v[j] for s, mine in pairs for k, _, v in mine}
            self.run.log(point, step=int(at))
        step = int(np.asarray(metrics["env_steps"])[0])
        row = {
            f"seed{s}/{k}": v
            for i, s in enumerate(self.seeds)
            for k, v in _scalars(metrics, i).items()
        }
        self.run.log(row, step=step)

    def close(self) -> None:
        self.run.finish()


def mean_std(values: np.ndarray) -> tuple[float, float]:
    """Mean and population std over seeds (as the paper's ``mean +/- std``)."""
    v = np.asarray(values, dtype=np.float64)
    return float(v.mean()), float(v.std())
