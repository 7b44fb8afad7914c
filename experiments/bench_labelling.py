"""``python -m experiments.bench_labelling --task hopper``: how soon a real-sized query round
is on the labelling page.

Makes a round of ``--pairs`` segment pairs (hopper's first round: 15 pairs of 100 steps) from
the task's shipped dataset (what a first round asks about: D^d), hands it to the
``HumanLabeller`` with the page on 127.0.0.1, and answers it by HTTP as a person would, one
pair at a time. Appends to ``bench/labelling.jsonl``: the seconds from the round in hand to
the first pair on the page (``ready_s``; the goal is at most 10 s) and to every clip rendered
(``rendered_s``), the clip-rendering processes' start-up apart (``startup_s``: paid once per
run, before the first round), with the machine and date.
"""

import argparse
import datetime
import json
import os
import pathlib
import platform
import sys
import tempfile
import threading
import time
import types
import urllib.request

import numpy as np

import envs
from experiments.demos import dataset_path
from pail_jax.labelling import HumanLabeller, LabelServer, LabelStore
from pail_jax.labelling.labellers import make_drawer


def dataset_proposal(task: str, dataset: str, n_pairs: int, length: int, seed: int = 0):
    """``(proposal, state)`` stand-ins of one seed's query round: ``n_pairs`` pairs of
    ``length``-step segments at random offsets of random trajectories of the dataset (leaves
    ``[1, n, H, ...]`` as ``phases.Proposal``'s, query numbers from 0)."""
    data = np.load(dataset_path(task, dataset))
    rng = np.random.default_rng(seed)
    obs, lengths = data["obs"], data["length"]
    pose = data.get("pose")  # the tasks that store poses (quadruped)
    out = {}
    for side in ("0", "1"):
        seg, mask, seg_pose = [], [], []
        for _ in range(n_pairs):
            i = rng.integers(len(obs))
            start = rng.integers(0, max(1, int(lengths[i]) - length + 1))
            seg.append(obs[i, start : start + length])
            mask.append(np.arange(start, start + length) < lengths[i])
            if pose is not None:
                seg_pose.append(pose[i, start : start + length])
        out["obs" + side], out["mask" + side] = np.stack(seg)[None], np.stack(mask)[None]
        out["pose" + side] = None if pose is None else np.stack(seg_pose)[None]
    proposal = types.SimpleNamespace(pairs=types.SimpleNamespace(**out))
    state = types.SimpleNamespace(
        pref=types.SimpleNamespace(buffer=types.SimpleNamespace(ptr=np.zeros(1, np.int32)))
    )
    return proposal, state


def answer_all(url: str, choose, stop: threading.Event, clips: list | None = None) -> None:
    """Answer every pair the page shows, one at a time, ``choose(pair) -> choice``, fetching
    each shown pair's clips first (into ``clips``), until ``stop`` is set."""
    while not stop.is_set():
        with urllib.request.urlopen(url + "api/round", timeout=10) as r:
            page = json.loads(r.read())
        todo = [p for p in page.get("pairs", []) if p["choice"] is None and p["ready"]]
        if not todo:
            time.sleep(0.05)
            continue
        pair = todo[0]
        for side in ("left", "right"):
            if "sprite" in pair[side]:
                with urllib.request.urlopen(url + pair[side]["sprite"].lstrip("/")) as r:
                    body = r.read()
                if clips is not None:
                    clips.append((r.headers["Content-Type"], body))
        body = json.dumps({"id": pair["id"], "choice": choose(pair)}).encode()
        req = urllib.request.Request(url + "api/label", data=body, method="POST")
        with urllib.request.urlopen(req, timeout=10):
            pass


def label_round(task: str, dataset: str, n_pairs: int, length: int, workers: int = 2) -> dict:
    """One round through the page, answered by ``answer_all``; its timings and what came back."""
    env = envs.make(task)
    t = time.perf_counter()
    drawer = make_drawer(env, workers=workers)
    if hasattr(drawer, "clips"):
        drawer.render([])  # wait for the processes to be up (one empty request each)
    startup = time.perf_counter() - t
    server = LabelServer(port=0)
    clips: list = []
    stop = threading.Event()
    with tempfile.TemporaryDirectory() as tmp:
        labeller = HumanLabeller(drawer, server, LabelStore(pathlib.Path(tmp) / "labels.jsonl"),
                                 log=lambda line: None)  # fmt: skip
        bot = threading.Thread(
            target=answer_all, args=(server.url, lambda p: "left", stop, clips), daemon=True
        )
        bot.start()
        try:
            label, answered = labeller(*dataset_proposal(task, dataset, n_pairs, length))
        finally:
            stop.set()
            bot.join()
            labeller.close()
            server.close()
        lines = (pathlib.Path(tmp) / "labels.jsonl").read_text().splitlines()
    return {
        "startup_s": startup,
        "ready_s": labeller.ready_s[0],
        "rendered_s": labeller.rendered_s[0] if labeller.rendered_s else None,
        "label": np.asarray(label),
        "answered": np.asarray(answered),
        "clips": clips,
        "lines": lines,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--task", default="hopper")
    p.add_argument("--dataset", default="M")
    p.add_argument("--pairs", type=int, default=15, help="pairs in the round (hopper: 15)")
    p.add_argument("--length", type=int, default=100, help="segment length (hopper: 100)")
    p.add_argument("--workers", type=int, default=2, help="clip-rendering processes")
    p.add_argument("--out", default="bench/labelling.jsonl")
    args = p.parse_args(argv)
    got = label_round(args.task, args.dataset, args.pairs, args.length, args.workers)
    row = {
        "task": args.task,
        "pairs": args.pairs,
        "segment_length": args.length,
        "workers": args.workers,
        "startup_s": round(got["startup_s"], 2),
        "ready_s": round(got["ready_s"], 2),
        "rendered_s": round(got["rendered_s"], 2),
        "clip_mb": round(sum(len(b) for _, b in got["clips"]) / 1e6, 2),
        "machine": f"{platform.machine()}, {os.cpu_count()} cpus, {platform.platform()}",
        "load_avg_1min": round(os.getloadavg()[0], 2),  # other work on the machine
        "date": datetime.date.today().isoformat(),
    }
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("a") as f:
        f.write(json.dumps(row) + "\n")
    print(json.dumps(row))
    return 0


if __name__ == "__main__":
    sys.exit(main())
