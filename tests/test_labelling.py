"""Human labels (``pail_jax.labelling``): the page's requests, a run labelled through the page
in headless Chromium after the runner was killed mid-round, and a rerun from the label file.

The GridWorld runs are ``experiments.run`` subprocesses of one seed; the reference is the same
run with the scripted teacher answering on the host (``--labeller oracle-host``), whose
``labels.jsonl`` also tells the bots the oracle's answer to each pair.
"""

import io
import json
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request

import numpy as np
import pytest

from pail_jax.labelling import LabelServer, LabelStore, RoundView
from pail_jax.metrics import read_jsonl

ROOT = pathlib.Path(__file__).resolve().parents[1]
# ``scan_updates``: the preset's 5 + 2 updates (unrolled there) compile once each; a cold run
# took 24 s instead of 47 (2-core CPU, 2026-12-17).
RUN = [
    "--task", "gridworld", "--methods", "pail", "--seeds", "1", "--steps", "1000",
    "--set", "iterations_per_chunk=50", "--set", "warmup_env_steps=500",
    "--set", "aug_every_env_steps=500", "--set", "n_demos=20", "--set", "queries_initial=8",
    "--set", "queries_per_round=4", "--set", "n_eval_envs=20", "--set", "bt_max_epochs=2",
    "--set", "replay_capacity=1000", "--set", "scan_updates=true", "--no-progress",
]  # fmt: skip
CHROMIUM, CHROMEDRIVER = shutil.which("chromium"), shutil.which("chromedriver")
SCENE = {"kind": "gridworld", "width": 2.0, "height": 2.0, "radius": 0.8, "arrive_radius": 0.15}


def _pair(i: int) -> dict:
    seg = {"path": [[0.0, 0.0], [0.1, 0.1]], "target": [0.5, 0.5]}
    return {
        "id": f"pail/s0-q{i}",
        "seed": 0,
        "query": i,
        "digest": f"d{i}",
        "left": seg,
        "right": seg,
    }


def _post(url: str, body: bytes) -> tuple[int, dict]:
    req = urllib.request.Request(url + "api/label", data=body, method="POST")
    req.add_header("Content-Type", "application/json")
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())


def _get_round(url: str) -> dict:
    with urllib.request.urlopen(url + "api/round", timeout=10) as r:
        return json.loads(r.read())


def test_bad_requests_get_one_sentence_and_change_nothing(tmp_path):
    server = LabelServer(port=0)
    store = LabelStore(tmp_path / "labels.jsonl")
    try:
        assert _post(server.url, b'{"id": "pail/s0-q0", "choice": "left"}')[0] == 409  # no round
        server.open_round(1, RoundView(SCENE, [_pair(0), _pair(1)], (1, 2)), {}, store)
        page = _get_round(server.url)
        assert page["status"] == "labelling" and page["total"] == 2
        assert "digest" not in page["pairs"][0] and "return" not in json.dumps(page)
        bad = [
            (b"not json", 400),
            (b'["pail/s0-q0", "left"]', 400),
            (b'{"id": "pail/s0-q0"}', 400),
            (b'{"id": "pail/s0-q0", "choice": "better"}', 400),
            (b'{"id": "pail/s9-q9", "choice": "left"}', 404),
        ]
        for body, code in bad:
            status, reply = _post(server.url, body)
            assert status == code and reply["error"].count(".") <= 1 and "\n" not in reply["error"]
        assert not store.path.exists()  # nothing written by a refused request
        assert _post(server.url, b'{"id": "pail/s0-q0", "choice": "left"}') == (
            200,
            {"answered": 1, "total": 2},
        )
        status, reply = _post(server.url, b'{"id": "pail/s0-q0", "choice": "right"}')
        assert status == 409 and "already answered (left)" in reply["error"]
        assert [r["choice"] for r in read_jsonl(store.path)] == ["left"]
        assert server.wait_round(lambda: True) is None  # still open: one pair left
        assert _post(server.url, b'{"id": "pail/s0-q1", "choice": "skip"}')[0] == 200
        assert server.wait_round(lambda: False) == {"pail/s0-q0": "left", "pail/s0-q1": "skip"}
        assert _get_round(server.url) == {"status": "waiting"}
        with urllib.request.urlopen(server.url, timeout=10) as r:
            html = r.read().decode()
        assert all(f'id="{b}"' in html for b in ("left", "right", "equal", "skip", "progress"))
    finally:
        server.close()


def test_a_taken_port_is_one_sentence():
    import socket

    from pail_jax.labelling.server import PortTaken, check_port

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen()
        port = sock.getsockname()[1]
        with pytest.raises(PortTaken, match=f"cannot listen on 127.0.0.1:{port}"):
            check_port(port)
        with pytest.raises(PortTaken, match="Choose another --port"):
            LabelServer(port=port)
    check_port(0)


def test_a_label_file_answers_its_own_pairs_only(tmp_path):
    """``--labels FILE``: ``record_round`` keeps a round's answers under the pairs' ids and
    digests, ``FileLabeller`` gives them back for that round, and a pair the file has no answer
    for, or whose segments differ, stops the run with one sentence naming the pair."""
    from experiments.bench_labelling import dataset_proposal
    from pail_jax.labelling import FileLabeller
    from pail_jax.labelling.labellers import LabelsMissing, record_round

    proposal, state = dataset_proposal("gridworld", "M", 4, 20, seed=1)
    label = np.array([[0.0, 1.0, 0.5, 0.0]], np.float32)
    answered = np.array([[True, True, True, False]])
    store = LabelStore(tmp_path / "labels.jsonl")
    assert record_round(store, proposal, state, label, answered, prefix="pail/") == 4
    assert record_round(store, proposal, state, label, answered, prefix="pail/") == 0  # kept once
    assert [r["choice"] for r in read_jsonl(store.path)] == ["left", "right", "equal", "skip"]
    got_label, got_answered = FileLabeller(store.path, prefix="pail/")(proposal, state)
    np.testing.assert_array_equal(got_label, label)
    np.testing.assert_array_equal(got_answered, answered)
    other, _ = dataset_proposal("gridworld", "M", 4, 20, seed=2)  # same ids, other segments
    with pytest.raises(LabelsMissing, match="an answer to another pair for pair pail/s0-q0"):
        FileLabeller(store.path, prefix="pail/")(other, state)
    with pytest.raises(LabelsMissing, match="no answer for pair sac/s0-q0"):
        FileLabeller(store.path, prefix="sac/")(proposal, state)


def _start(out: pathlib.Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "experiments.run", *RUN, "--out", str(out), *extra],
        cwd=ROOT,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _page_url(proc: subprocess.Popen) -> str:
    for line in proc.stderr:
        if line.startswith("labelling page: "):
            return line.split(": ", 1)[1].strip()
    raise AssertionError(f"no labelling page: {proc.communicate()}")


def _answer_by_http(url: str, oracle: dict[str, str], proc, n: int) -> list[str]:
    """Answer ``n`` pairs of the open round the oracle's way; the ids answered."""
    done, deadline = [], time.time() + 600
    while len(done) < n:
        assert proc.poll() is None and time.time() < deadline
        page = _get_round(url)
        todo = [p for p in page.get("pairs", []) if p["choice"] is None]
        if not todo:
            time.sleep(0.2)
            continue
        body = json.dumps({"id": todo[0]["id"], "choice": oracle[todo[0]["id"]]}).encode()
        assert _post(url, body)[0] == 200
        done.append(todo[0]["id"])
    return done


def _answer_in_browser(url: str, oracle: dict[str, str], proc) -> list[str]:
    """Headless Chromium clicks the oracle's button for each pair the page shows, until the
    run ends; the ids it was shown, in order."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"):
        opts.add_argument(arg)
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    shown, deadline = [], time.time() + 900
    try:
        driver.get(url)
        while proc.poll() is None:
            assert time.time() < deadline, "the run did not end"
            try:
                pair = driver.find_element(By.ID, "pair")
                pair_id = pair.get_attribute("data-id") if pair.is_displayed() else None
            except Exception:  # the page went away with the run
                break
            if pair_id is None or (shown and shown[-1] == pair_id):
                time.sleep(0.1)
                continue
            shown.append(pair_id)
            driver.find_element(By.ID, oracle[pair_id]).click()
    finally:
        driver.quit()
    return shown


def _metric_rows(out: pathlib.Path) -> list[dict]:
    return sorted(read_jsonl(out / "metrics.jsonl"), key=lambda r: (r["chunk"], r["seed"]))


@pytest.mark.skipif(
    (CHROMIUM is None or CHROMEDRIVER is None) and not os.environ.get("PAIL_JAX_REQUIRE_BROWSER"),
    reason="needs chromium and chromedriver (Debian: chromium chromium-driver; make test "
    "installs them as root)",
)
def test_a_person_killed_mid_round_resumes_without_asking_twice(tmp_path):
    """The reference: the scripted teacher on the host. Then the page: a bot answers 5 of the
    first round's 8 pairs and the runner is killed (SIGKILL); resumed, Chromium is shown only
    the pairs not answered yet and clicks the oracle's answers to the end. The run equals the
    reference (every metric, every chunk) and its label file holds each pair once."""
    ref = tmp_path / "oracle"
    proc = _start(ref, "--labeller", "oracle-host")
    assert proc.wait(timeout=900) == 0, proc.communicate()
    oracle = {r["id"]: r["choice"] for r in read_jsonl(ref / "labels.jsonl")}
    assert len(oracle) == 8 + 4  # the first round and the one after the first chunk

    human = tmp_path / "human"
    proc = _start(human, "--labeller", "human", "--port", "0")
    first = _answer_by_http(_page_url(proc), oracle, proc, 5)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    assert [r["id"] for r in read_jsonl(human / "labels.jsonl")] == first

    proc = _start(human, "--labeller", "human", "--port", "0", "--resume")
    shown = _answer_in_browser(_page_url(proc), oracle, proc)
    assert proc.wait(timeout=60) == 0, proc.communicate()
    assert not set(shown) & set(first) and len(shown) == len(oracle) - len(first)
    given = read_jsonl(human / "labels.jsonl")
    assert sorted(r["id"] for r in given) == sorted(oracle)  # each pair once, none lost
    assert {r["id"]: r["choice"] for r in given} == oracle
    assert _metric_rows(human) == _metric_rows(ref)


def _has_egl() -> bool:
    import ctypes.util

    return ctypes.util.find_library("EGL") is not None


@pytest.mark.skipif(
    not _has_egl() and not os.environ.get("PAIL_JAX_REQUIRE_BROWSER"),
    reason="needs EGL (Debian: libegl1 libegl-mesa0; make test installs them as root)",
)
def test_a_hopper_round_is_rendered_and_served():
    """Hopper's first round (15 pairs of 100 steps, here from its M dataset) is rendered on the
    CPU and served: a bot answers every pair after fetching its two clips (JPEG strips of
    every second step) and the answers come back as labels."""
    from PIL import Image

    from experiments.bench_labelling import label_round

    got = label_round("hopper", "M", n_pairs=15, length=100)
    assert got["label"].shape == (1, 15) and (got["label"] == 0).all() and got["answered"].all()
    assert len(got["lines"]) == 15 and len(got["clips"]) == 30
    for kind, body in got["clips"]:
        image = Image.open(io.BytesIO(body))
        assert kind == "image/jpeg" and image.format == "JPEG"
        assert image.height == 112 and image.width % 112 == 0 and image.width // 112 <= 50
        assert np.asarray(image).std() > 5  # not a blank frame
    assert got["ready_s"] < got["rendered_s"]  # the page opened before the last clip was drawn


def _dmc_episode(task: str, steps: int):
    """A dm_control episode of random actions: observations ``[T, O]`` (flattened in the
    suite's key order, as ours) and the states' qpos ``[T, nq]``, its model and step length."""
    from dm_control import suite

    from envs.dmc import suite_task

    env = suite.load(*suite_task(task), task_kwargs={"random": 0})
    env.reset()
    rng = np.random.default_rng(0)
    obs, qpos = [], []
    for _ in range(steps):
        ts = env.step(rng.uniform(-1, 1, env.action_spec().shape))
        obs.append(np.concatenate([np.ravel(v) for v in ts.observation.values()]))
        qpos.append(env.physics.data.qpos.copy())
    return np.array(obs), np.array(qpos), env.physics.model._model, env.control_timestep()


@pytest.mark.parametrize("task", ["cheetah_run", "walker_walk"])
def test_dmc_poses_are_read_back_from_their_observations(task):
    """The page's poses of a dm_control segment: every joint but the root's x as the state's
    (walker: from its bodies' orientations and the torso's height), the root's x integrated
    from its velocity to within 1 cm over 50 steps; a task the page cannot draw is refused in
    one sentence."""
    from types import SimpleNamespace

    from pail_jax.labelling.labellers import check_drawable
    from pail_jax.labelling.render import poses

    obs, qpos, model, dt = _dmc_episode(task, 50)
    got = poses(task, obs, model, dt)
    x = model.joint("rootx").qposadr[0]
    others = np.arange(model.nq) != x
    np.testing.assert_allclose(got[:, others], qpos[:, others], atol=1e-6)
    assert np.abs(got[:, x] - (qpos[:, x] - qpos[0, x])).max() < 0.01
    check_drawable(SimpleNamespace(name=task))
    with pytest.raises(ValueError, match="pendulum's observations do not give its poses"):
        check_drawable(SimpleNamespace(name="pendulum"))


def test_quadruped_poses_are_its_stored_root_and_observed_hinges():
    """quadruped_walk's segments come as ``[root qpos (7) | observation]`` (its trajectories
    store the root, ``DMCTask.pose``): the page's poses are the states' qpos exactly, and the
    camera's heading is the root's yaw."""
    from pail_jax.labelling.render import heading_degrees, poses

    obs, qpos, model, dt = _dmc_episode("quadruped_walk", 30)
    got = poses("quadruped_walk", np.concatenate([qpos[:, :7], obs], 1), model, dt, stored=7)
    np.testing.assert_allclose(got, qpos, atol=1e-6)
    yaw = np.radians(30.0)
    assert heading_degrees(np.array([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)])) == pytest.approx(30)


@pytest.mark.skipif(
    not _has_egl() and not os.environ.get("PAIL_JAX_REQUIRE_BROWSER"),
    reason="needs EGL (Debian: libegl1 libegl-mesa0; make test installs them as root)",
)
@pytest.mark.parametrize("task", ["walker_walk", "quadruped_walk"])
def test_a_dmc_clip_is_drawn(task):
    """dm_control's walker and quadruped (with its stored root) drawn by the page's renderer:
    one frame per second step of a 20-step segment, not blank."""
    from PIL import Image

    import envs
    from pail_jax.labelling.render import ClipRenderer

    obs, qpos, _, _ = _dmc_episode(task, 20)
    seg = obs if task == "walker_walk" else np.concatenate([qpos[:, :7], obs], 1)
    renderer = ClipRenderer(envs.make(task), workers=1)
    try:
        ((jpeg, frames),) = renderer.strips([seg.astype(np.float32)])
    finally:
        renderer.close()
    image = np.asarray(Image.open(io.BytesIO(jpeg)))
    assert frames == 10 and image.shape == (112, 1120, 3) and image.std() > 5
