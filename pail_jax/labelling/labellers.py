"""The labellers of host-side query rounds (``runner.run_seeds(labeller=...)``): a person
through the page (``HumanLabeller``) or an earlier run's label file (``FileLabeller``)."""

import dataclasses
import hashlib
import sys
import time
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from pail_jax.labelling.server import LabelServer
from pail_jax.labelling.store import CHOICES, LabelStore


class LabelsMissing(ValueError):
    """``--labels FILE`` has no answer (or one for another pair) for a pair the run asks."""


class RoundInterrupted(RuntimeError):
    """A signal came while a round waited for a person; its answers so far are in the file."""


@dataclasses.dataclass(frozen=True)
class RoundView:
    """One round's pairs as the page shows them, seed-major: ``pairs[k]`` has ``id``
    (``s<seed>-q<query number>``: the query's index in its seed's preference buffer, the same
    after a resume), ``seed``, ``query``, ``digest`` (of the two segments' observations and
    masks: an answer is reused only for the very pair it was given for) and ``left`` /
    ``right`` (what the scene draws). ``shape`` is ``(seeds, queries)``."""

    scene: dict
    pairs: list[dict]
    shape: tuple[int, int]


def _digest(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def gridworld_scene(env) -> dict:
    """What the page needs to draw GridWorld: the square, the boundary circle, the arrival
    radius."""
    c = env.config
    return {
        "kind": "gridworld",
        "width": c.width,
        "height": c.height,
        "radius": c.radius,
        "arrive_radius": c.arrive_radius,
        "instructions": "The blue agent should reach the green target and stay there, "
        "without ever leaving the circle (the red area is out).",
    }


def gridworld_segment(obs: np.ndarray, mask: np.ndarray) -> dict:
    """A GridWorld segment for the page: the agent's positions ``[[x, y], ...]`` over the valid
    steps and the target (the observation is ``(position, target)``)."""
    valid = obs[mask.astype(bool)]
    return {
        "path": np.round(valid[:, :2], 4).tolist(),
        "target": np.round(valid[0, 2:4], 4).tolist() if len(valid) else None,
    }


SCENES: dict[str, tuple[Callable, Callable]] = {"gridworld": (gridworld_scene, gridworld_segment)}


def check_drawable(env) -> None:
    """Raise ``ValueError`` (one sentence) for a task the page cannot draw."""
    if env.name not in SCENES:
        raise ValueError(
            f"the labelling page draws {', '.join(SCENES)} only: {env.name} needs replay of "
            "qpos/qvel, which trajectories do not store yet (use --labeller oracle-host or "
            "--labels FILE there)"
        )


def round_view(proposal, state, env=None, prefix: str = "") -> RoundView:
    """The ``RoundView`` of a seed-batched ``proposal`` (``phases.Proposal``, leaves ``[S, n,
    ...]``) made from ``state`` (the query numbers start at each seed's preference-buffer
    count; ids start with ``prefix``, e.g. the method). Without ``env`` the pairs carry ids and
    digests only (a label file needs no more)."""
    pairs = jax.device_get(proposal.pairs)
    obs0, obs1 = np.asarray(pairs.obs0), np.asarray(pairs.obs1)
    mask0, mask1 = np.asarray(pairs.mask0), np.asarray(pairs.mask1)
    first = np.asarray(jax.device_get(state.pref.buffer.ptr)).reshape(-1)
    S, n = mask0.shape[:2]
    scene, segment = (None, None)
    if env is not None:
        check_drawable(env)
        make_scene, segment = SCENES[env.name]
        scene = make_scene(env)
    out = []
    for s in range(S):
        for i in range(n):
            q = int(first[s]) + i
            pair = {
                "id": f"{prefix}s{s}-q{q}",
                "seed": s,
                "query": q,
                "digest": _digest(obs0[s, i], mask0[s, i], obs1[s, i], mask1[s, i]),
            }
            if segment is not None:
                pair["left"] = segment(obs0[s, i], mask0[s, i])
                pair["right"] = segment(obs1[s, i], mask1[s, i])
            out.append(pair)
    return RoundView(scene or {}, out, (S, n))


def _arrays(view: RoundView, choices: dict[str, str]) -> tuple[jax.Array, jax.Array]:
    """``(label [S, n] float32, answered [S, n] bool)`` from ``id -> choice``."""
    label = np.zeros(view.shape, np.float32)
    answered = np.zeros(view.shape, bool)
    n = view.shape[1]
    for k, pair in enumerate(view.pairs):
        label[k // n, k % n], answered[k // n, k % n] = CHOICES[choices[pair["id"]]]
    return jnp.asarray(label), jnp.asarray(answered)


class FileLabeller:
    """Answers every pair from ``path`` (an earlier run's ``labels.jsonl``); a pair it has no
    answer for, or whose stored digest differs (the run is not the labelled one), raises
    ``LabelsMissing`` naming it."""

    def __init__(self, path, prefix: str = ""):
        self.source = LabelStore(path)
        if not self.source.path.exists():
            raise LabelsMissing(f"--labels {path}: no such file")
        self.prefix = prefix

    def __call__(self, proposal, state) -> tuple[jax.Array, jax.Array]:
        view = round_view(proposal, state, prefix=self.prefix)
        stored = self.source.answers()
        choices = {}
        for pair in view.pairs:
            record = stored.get(pair["id"])
            if record is None or record.get("digest") != pair["digest"]:
                what = "no answer" if record is None else "an answer to another pair"
                raise LabelsMissing(
                    f"{self.source.path} has {what} for pair {pair['id']} (seed {pair['seed']}, "
                    f"query {pair['query']}): it is not the label file of this run"
                )
            choices[pair["id"]] = record["choice"]
        return _arrays(view, choices)


def choice_of(label: float, answered: bool) -> str:
    """The page's choice for a teacher's ``(label, answered)``."""
    if not answered:
        return "skip"
    return {0.0: "left", 1.0: "right", 0.5: "equal"}[float(label)]


def record_round(store: LabelStore, proposal, state, label, answered, prefix: str = "") -> int:
    """Append to ``store`` every pair of a round that it does not hold yet, with the answer
    ``label, answered [S, n]`` it got (so that the scripted teacher's and a replayed file's
    answers are kept like a person's, and ``--labels`` can replay any run); returns how many
    were written."""
    view = round_view(proposal, state, prefix=prefix)
    have = store.answers()
    label, answered = np.asarray(label), np.asarray(answered)
    n, written = view.shape[1], 0
    for k, pair in enumerate(view.pairs):
        if pair["id"] not in have:
            choice = choice_of(label[k // n, k % n], answered[k // n, k % n])
            ids = {key: pair[key] for key in ("id", "seed", "query", "digest")}
            store.append(ids | {"choice": choice})
            written += 1
    return written


class HumanLabeller:
    """A person answers each round on the page of ``server``; every answer goes to ``store``
    as it is given. Pairs already answered in ``store`` (same id and digest: a run killed
    mid-round and resumed recomputes the same round) are not asked again. ``stop()`` is polled
    while waiting: when true, ``RoundInterrupted`` is raised (the answers so far stay in the
    file). ``log`` gets one line per round (its URL, size and how long it took to be ready);
    ids start with ``prefix``."""

    def __init__(
        self,
        env,
        server: LabelServer,
        store: LabelStore,
        *,
        prefix: str = "",
        stop: Callable[[], bool] = lambda: False,
        log: Callable[[str], None] = lambda line: print(line, file=sys.stderr, flush=True),
    ):
        check_drawable(env)
        self.env, self.server, self.store, self.stop, self.log = env, server, store, stop, log
        self.prefix = prefix
        self.rounds = 0
        self.ready_s: list[float] = []  # per round: proposal in hand -> page ready

    def __call__(self, proposal, state) -> tuple[jax.Array, jax.Array]:
        t0 = time.perf_counter()
        view = round_view(proposal, state, self.env, self.prefix)
        stored = self.store.answers()
        given = {
            p["id"]: stored[p["id"]]["choice"]
            for p in view.pairs
            if p["id"] in stored and stored[p["id"]].get("digest") == p["digest"]
        }
        self.rounds += 1
        self.server.open_round(self.rounds, view, given, self.store)
        self.ready_s.append(time.perf_counter() - t0)
        left = len(view.pairs) - len(given)
        if left:
            self.log(
                f"query round {self.rounds}: {left} of {len(view.pairs)} pairs to label at "
                f"{self.server.url} (ready in {self.ready_s[-1]:.2f} s)"
            )
        choices = self.server.wait_round(self.stop)
        if choices is None:
            raise RoundInterrupted(
                f"stopped during query round {self.rounds}; its answers so far are in "
                f"{self.store.path}"
            )
        return _arrays(view, choices)
