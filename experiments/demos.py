"""Loading and checking shipped demonstration datasets (``experiments/data/<task>_<L|M|H>.npz``)."""

import hashlib
import pathlib

import numpy as np

from pail_jax.buffers.trajectory import TrajectoryBatch

DATA_DIR = pathlib.Path(__file__).parent / "data"
# Tasks whose datasets are too large to ship keep a subset of their expert's actor snapshots here
# instead (``make_demos --ship-every``); ``make demos TASK=<task>`` rebuilds the datasets on CPU.
SHIPPED_EXPERTS = DATA_DIR / "experts"
FIELDS = {"obs": 3, "action": 3, "oracle_reward": 2, "length": 1}


class DemoFileError(ValueError):
    """A demonstration file that cannot be used as it is."""


def dataset_path(task: str, dataset: str) -> pathlib.Path:
    return DATA_DIR / f"{task}_{dataset}.npz"


def shipped_expert_dir(task: str) -> pathlib.Path:
    """Where the shipped expert snapshots of ``task`` live (they may not exist)."""
    return SHIPPED_EXPERTS / task


def missing_dataset_message(task: str, dataset: str) -> str:
    """One sentence on how to get ``experiments/data/<task>_<dataset>.npz`` when it is absent."""
    path = dataset_path(task, dataset)
    if task == "gridworld":
        return (
            f"{path} does not exist: GridWorld's demonstrations are scripted, "
            "`make demos TASK=gridworld` builds them on CPU"
        )
    if shipped_expert_dir(task).is_dir():
        return (
            f"{path} is not built yet: `make demos TASK={task}` rebuilds it on CPU from the "
            f"expert snapshots shipped in {shipped_expert_dir(task)} (`make experiment` does "
            "this by itself)"
        )
    return (
        f"no {dataset} dataset for {task} ({path} does not exist): train an expert with "
        f"`make experts TASK={task}`, then `make demos TASK={task}`"
    )


def arrays_sha256(arrays: dict[str, np.ndarray]) -> str:
    """A digest of a dataset's arrays (names, dtypes, shapes and bytes, in sorted name order).

    Written into each dataset's card so that a rebuilt ``.npz`` can be checked against the one
    the card describes (the ``.npz`` file's own bytes carry zip timestamps).
    """
    h = hashlib.sha256()
    for k in sorted(arrays):
        a = np.ascontiguousarray(arrays[k])
        h.update(f"{k}:{a.dtype.str}:{a.shape};".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def dataset_sha256(path: str | pathlib.Path) -> str:
    """``arrays_sha256`` of the dataset file ``path`` (every array in it): the digest its card
    holds, recorded in each run's ``run_config.json`` as ``demos_sha256`` so that a run says
    which build of a dataset it trained on (cheetah_run M was rebuilt on 2026-12-24)."""
    with np.load(path) as z:
        return arrays_sha256({k: z[k] for k in z.files})


# Top-level keys of a run record (``run_config.json``) added after runs were recorded:
# ``demos_sha256`` (2026-12-24, which build of the dataset) and ``outputs`` (what the run saves
# besides its records: ``--save-actors``, ``--save-rewards``, ``--replay-sample``).
LATER_RUN_KEYS = ("demos_sha256", "outputs")


def with_later_keys(stored: dict, given: dict) -> dict:
    """A stored run record for ``--resume`` to compare with ``given``: each of
    ``LATER_RUN_KEYS`` that ``stored`` lacks and ``given`` holds is taken from ``given`` (a run
    recorded before the key existed is not known to differ there)."""
    later = {k: given[k] for k in LATER_RUN_KEYS if k in given and k not in stored}
    return {**stored, **later}


def load_env_demos(env, path: str | pathlib.Path, n: int | None = None) -> TrajectoryBatch:
    """``load_demos`` with the sizes taken from ``env`` (an ``envs.base.Env``)."""
    from envs.base import pose_size

    return load_demos(
        path,
        obs_size=env.obs_size,
        action_size=env.action_size,
        max_len=env.episode_length,
        n=n,
        pose_size=pose_size(env),
    )


def load_demos(
    path: str | pathlib.Path,
    *,
    obs_size: int,
    action_size: int,
    max_len: int,
    n: int | None = None,
    pose_size: int = 0,
) -> TrajectoryBatch:
    """Read a ``.npz`` dataset and check it against the env before anything compiles.

    Expected arrays: ``obs [N, max_len, obs_size]`` and ``action [N, max_len, action_size]``
    (float), ``oracle_reward [N, max_len]`` (float), ``length [N]`` (int, 1..max_len), all
    finite. ``n`` takes the first ``n`` trajectories. With ``pose_size`` P > 0 an optional
    ``pose [N, max_len, P]`` (the coordinates the env's observation leaves out, which the
    labelling page draws from) is read too; without one, ``pose`` is ``None``. Any mismatch
    raises ``DemoFileError`` with one sentence naming the file and what was expected.
    """
    path = pathlib.Path(path)
    if not path.exists():
        raise DemoFileError(f"demonstration file {path} does not exist")
    with np.load(path) as f:
        missing = [k for k in FIELDS if k not in f]
        if missing:
            raise DemoFileError(f"{path} lacks the field(s) {', '.join(missing)}")
        data = {k: f[k] for k in FIELDS}
        if pose_size and "pose" in f:
            data["pose"] = f["pose"]
    for k, ndim in FIELDS.items():
        if data[k].ndim != ndim:
            raise DemoFileError(f"{path}: {k} must have {ndim} dimensions, got {data[k].shape}")
    for k in ("obs", "action", "oracle_reward", "pose"):
        if k not in data:
            continue
        if not np.issubdtype(data[k].dtype, np.floating):
            raise DemoFileError(f"{path}: {k} must be floating point, got {data[k].dtype}")
        if not np.all(np.isfinite(data[k])):
            raise DemoFileError(f"{path}: {k} holds NaN or inf values")
    if not np.issubdtype(data["length"].dtype, np.integer):
        raise DemoFileError(f"{path}: length must be integer, got {data['length'].dtype}")
    N = data["length"].shape[0]
    expect = {
        "obs": (N, max_len, obs_size),
        "action": (N, max_len, action_size),
        "oracle_reward": (N, max_len),
        "pose": (N, max_len, pose_size),
    }
    for k, shape in expect.items():
        if k in data and data[k].shape != shape:
            raise DemoFileError(
                f"{path}: {k} must have shape {shape} for this env, got {data[k].shape}"
            )
    if np.any(data["length"] < 1) or np.any(data["length"] > max_len):
        raise DemoFileError(f"{path}: every length must be in [1, {max_len}]")
    if n is not None:
        if n > N:
            raise DemoFileError(f"{path} holds {N} trajectories, fewer than the {n} asked for")
        data = {k: v[:n] for k, v in data.items()}
    return TrajectoryBatch(
        obs=data["obs"].astype(np.float32),
        action=data["action"].astype(np.float32),
        oracle_reward=data["oracle_reward"].astype(np.float32),
        length=data["length"].astype(np.int32),
        pose=data["pose"].astype(np.float32) if "pose" in data else None,
    )
