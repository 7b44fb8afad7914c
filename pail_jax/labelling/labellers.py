"""The labellers of host-side query rounds (``runner.run_seeds(labeller=...)``): a person
through the page (``HumanLabeller``) or an earlier run's label file (``FileLabeller``)."""

import dataclasses
import hashlib
import sys
import threading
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
    ``right`` (what the scene draws). ``shape`` is ``(seeds, queries)``; ``todo`` the clips
    still to render, in the order the page asks for them."""

    scene: dict
    pairs: list[dict]
    shape: tuple[int, int]
    todo: list = dataclasses.field(default_factory=list)  # (URL, observations) to render


def _digest(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


class GridWorldDrawer:
    """GridWorld on the page: the square, the boundary circle, the target and its arrival
    radius, and the agent's path, drawn by the page itself (SVG) from the positions."""

    def __init__(self, env):
        c = env.config
        self.scene = {
            "kind": "gridworld",
            "width": c.width,
            "height": c.height,
            "radius": c.radius,
            "arrive_radius": c.arrive_radius,
            "instructions": "The blue agent should reach the green target and stay there, "
            "without ever leaving the circle (the red area is out).",
        }

    def segment(
        self, obs: np.ndarray, url: str, pose: np.ndarray | None = None
    ) -> tuple[dict, np.ndarray | None]:
        """A segment's valid steps ``[T, O]`` (observation = (position, target)) as the page
        draws it; nothing to render."""
        return {
            "path": np.round(obs[:, :2], 4).tolist(),
            "target": np.round(obs[0, 2:4], 4).tolist(),
        }, None

    def render(self, todo: list[tuple[str, np.ndarray]]) -> dict[str, bytes]:
        return {}

    def close(self) -> None:
        pass


MOVES = {
    "hopper": "hop forward (to the right) as fast as it can without falling",
    "walker2d": "walk forward (to the right) as fast as it can without falling",
    "halfcheetah": "run forward (to the right) as fast as it can",
    "ant": "walk forward as fast as it can",
    "humanoid": "walk forward as fast as it can without falling",
    "cheetah_run": "run forward (to the right) as fast as it can",
    "walker_walk": "walk forward (to the right), upright, at walking speed or faster",
    "quadruped_walk": "walk forward (the way it faces), upright, at walking speed or faster",
}


class MujocoDrawer:
    """A MuJoCo task on the page: each segment a clip (a JPEG strip of frames, rendered
    by ``render.ClipRenderer`` and served at the segment's URL)."""

    def __init__(self, env, **render_kwargs):
        from pail_jax.labelling.render import ClipRenderer

        self.clips = ClipRenderer(env, **render_kwargs)
        self.scene = {
            "kind": "clip",
            "size": self.clips.size,
            "frame_ms": round(1000 * env.dt * self.clips.stride * 2),  # half speed
            "instructions": f"The {env.name} should {MOVES[env.name]}.",
        }

    def segment(
        self, obs: np.ndarray, url: str, pose: np.ndarray | None = None
    ) -> tuple[dict, np.ndarray]:
        """The page's view of a segment's valid steps ``[T, O]`` and what its clip is rendered
        from: the observations, or ``[pose | obs]`` for a task that stores poses."""
        frames = -(-len(obs) // self.clips.stride)
        raw = obs if pose is None else np.concatenate([pose, obs], axis=1)
        return {"sprite": url, "frames": frames}, raw

    def render(self, todo: list[tuple[str, np.ndarray]]) -> dict[str, bytes]:
        strips = self.clips.strips([obs for _, obs in todo])
        return {url: jpeg for (url, _), (jpeg, _) in zip(todo, strips, strict=True)}

    def close(self) -> None:
        self.clips.close()


def check_drawable(env) -> None:
    """Raise ``ValueError`` (one sentence) for a task the page cannot draw."""
    from pail_jax.labelling.render import DRAWABLE

    if env.name != "gridworld" and env.name not in DRAWABLE:
        raise ValueError(
            f"the labelling page draws gridworld and {', '.join(DRAWABLE)}: {env.name}'s "
            "observations do not give its poses (use --labeller oracle-host or --labels FILE)"
        )


def check_demo_poses(env, demos, path) -> None:
    """Raise ``ValueError`` (one sentence) where ``env`` stores poses (``envs.base.pose_size``)
    but the demonstrations read from ``path`` bring none: their segments could not be drawn (a
    dataset built before poses were stored; training itself does not read them)."""
    from envs.base import pose_size

    if pose_size(env) and demos is not None and demos.pose is None:
        raise ValueError(
            f"{path} has no poses, which the page needs to draw {env.name}'s segments: rebuild "
            f"it with `make demos TASK={env.name}`"
        )


def make_drawer(env, **render_kwargs):
    """The page's drawer of ``env``'s segments (``check_drawable`` first)."""
    check_drawable(env)
    return GridWorldDrawer(env) if env.name == "gridworld" else MujocoDrawer(env, **render_kwargs)


def round_view(proposal, state, drawer=None, prefix: str = "") -> RoundView:
    """The ``RoundView`` of a seed-batched ``proposal`` (``phases.Proposal``, leaves ``[S, n,
    ...]``) made from ``state`` (the query numbers start at each seed's preference-buffer
    count; ids start with ``prefix``, e.g. the method). With a ``drawer`` each pair also has
    what the page shows of its ``left`` and ``right`` segments, and ``view.todo`` the clips
    still to render (URL, valid observations); without, ids and digests only (all a label file
    needs)."""
    pairs = jax.device_get(proposal.pairs)
    obs0, obs1 = np.asarray(pairs.obs0), np.asarray(pairs.obs1)
    pose0, pose1 = pairs.pose0, pairs.pose1  # [S, n, H, P] where the task stores poses
    mask0, mask1 = np.asarray(pairs.mask0).astype(bool), np.asarray(pairs.mask1).astype(bool)
    first = np.asarray(jax.device_get(state.pref.buffer.ptr)).reshape(-1)
    S, n = mask0.shape[:2]
    out, todo = [], []
    for s in range(S):
        for i in range(n):
            q = int(first[s]) + i
            pair = {
                "id": f"{prefix}s{s}-q{q}",
                "seed": s,
                "query": q,
                "digest": _digest(obs0[s, i], mask0[s, i], obs1[s, i], mask1[s, i]),
            }
            if drawer is not None:
                sides = (("left", obs0, mask0, pose0), ("right", obs1, mask1, pose1))
                for side, obs, mask, pose in sides:
                    url = f"/clip/{pair['id']}-{side}.jpg"
                    m = mask[s, i]
                    seg_pose = None if pose is None else np.asarray(pose[s, i])[m]
                    pair[side], raw = drawer.segment(obs[s, i][m], url, seg_pose)
                    if raw is not None:
                        todo.append((url, raw))
            out.append(pair)
    return RoundView(drawer.scene if drawer is not None else {}, out, (S, n), todo)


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
    mid-round and resumed recomputes the same round) are not asked again. The page opens as
    soon as the first pair to ask is drawn (``drawer``, ``make_drawer``); the other clips are
    rendered behind it, in the order they are asked. ``stop()`` is polled while waiting: when
    true, ``RoundInterrupted`` is raised (the answers so far stay in the file). ``log`` gets one
    line per round (its URL, size and how long it took to be ready); ids start with
    ``prefix``."""

    def __init__(
        self,
        drawer,
        server: LabelServer,
        store: LabelStore,
        *,
        prefix: str = "",
        stop: Callable[[], bool] = lambda: False,
        log: Callable[[str], None] = lambda line: print(line, file=sys.stderr, flush=True),
    ):
        self.drawer, self.server, self.store, self.stop, self.log = drawer, server, store, stop, log
        self.prefix = prefix
        self.rounds = 0
        self.ready_s: list[float] = []  # per round: proposal in hand -> first pair on the page
        self.rendered_s: list[float] = []  # per round: proposal in hand -> every clip rendered

    def __call__(self, proposal, state) -> tuple[jax.Array, jax.Array]:
        t0 = time.perf_counter()
        view = round_view(proposal, state, self.drawer, self.prefix)
        stored = self.store.answers()
        given = {
            p["id"]: stored[p["id"]]["choice"]
            for p in view.pairs
            if p["id"] in stored and stored[p["id"]].get("digest") == p["digest"]
        }
        asked = {f"/clip/{p['id']}-{side}.jpg" for p in view.pairs if p["id"] not in given
                 for side in ("left", "right")}  # fmt: skip
        todo = [(url, obs) for url, obs in view.todo if url in asked]
        first, rest = todo[:2], todo[2:]  # the first pair to ask, then the others
        self.rounds += 1
        self.server.open_round(self.rounds, view, given, self.store, self.drawer.render(first))
        self.ready_s.append(time.perf_counter() - t0)
        left = len(view.pairs) - len(given)
        if left:
            self.log(
                f"query round {self.rounds}: {left} of {len(view.pairs)} pairs to label at "
                f"{self.server.url} (ready in {self.ready_s[-1]:.2f} s)"
            )
        self._abandon = False
        worker = threading.Thread(target=self._render, args=(rest, t0), daemon=True)
        worker.start()
        choices = self.server.wait_round(self.stop)
        self._abandon = choices is None
        worker.join()
        if choices is None:
            raise RoundInterrupted(
                f"stopped during query round {self.rounds}; its answers so far are in "
                f"{self.store.path}"
            )
        return _arrays(view, choices)

    def _render(self, todo: list, t0: float, batch: int = 4) -> None:
        for k in range(0, len(todo), batch):
            if self._abandon:
                return
            self.server.add_assets(self.drawer.render(todo[k : k + batch]))
        self.rendered_s.append(time.perf_counter() - t0)

    def close(self) -> None:
        self.drawer.close()
