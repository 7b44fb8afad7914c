"""``python tools/label_screenshot.py --out docs/img/labelling_gridworld.png``: a screenshot of
the labelling page, for the docs.

Serves one round made of two trajectories of the shipped GridWorld dataset (no training: the
page is the same as a run's) and photographs it with headless Chromium mid-animation. Needs
chromium and chromedriver (``make browser``).
"""

import argparse
import pathlib
import shutil
import sys
import time

import numpy as np

import envs
from experiments.demos import dataset_path
from pail_jax.labelling import LabelServer, LabelStore, RoundView
from pail_jax.labelling.labellers import gridworld_scene, gridworld_segment


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", default="docs/img/labelling_gridworld.png")
    p.add_argument("--pairs", default="3,250", help="the two dataset trajectories shown")
    p.add_argument("--wait", type=float, default=2.5, help="seconds of animation before the shot")
    args = p.parse_args(argv)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    env = envs.make("gridworld")
    data = np.load(dataset_path("gridworld", "M"))
    i, j = (int(x) for x in args.pairs.split(","))
    mask = np.ones(data["obs"].shape[1], bool)
    pairs = [
        {
            "id": "pail/s0-q0",
            "seed": 0,
            "query": 0,
            "digest": "",
            "left": gridworld_segment(data["obs"][i], mask),
            "right": gridworld_segment(data["obs"][j], mask),
        },
        *({"id": f"pail/s0-q{q}", "seed": 0, "query": q, "digest": ""} for q in range(1, 10)),
    ]
    server = LabelServer(port=0)
    store = LabelStore(pathlib.Path(args.out).with_suffix(".unused.jsonl"))
    server.open_round(1, RoundView(gridworld_scene(env), pairs, (1, len(pairs))), {}, store)
    opts = webdriver.ChromeOptions()
    opts.binary_location = shutil.which("chromium")
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars"):
        opts.add_argument(a)
    driver = webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=opts)
    try:
        driver.set_window_size(720, 640)
        driver.get(server.url)
        time.sleep(args.wait)
        pathlib.Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        driver.save_screenshot(args.out)
    finally:
        driver.quit()
        server.close()
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
