"""``python tools/label_screenshot.py --task hopper``: a screenshot of the labelling page, for
the docs (``docs/img/labelling_<task>.png``).

Serves the first pair of a round made from the task's shipped dataset
(``experiments.bench_labelling.dataset_proposal``: no training, the page is the same as a
run's) and photographs it with headless Chromium mid-animation. Needs chromium and
chromedriver (``make browser``), and EGL for the MuJoCo tasks.
"""

import argparse
import pathlib
import shutil
import sys
import tempfile
import time

import envs
from experiments.bench_labelling import dataset_proposal
from pail_jax.labelling import LabelServer, LabelStore
from pail_jax.labelling.labellers import make_drawer, round_view


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--task", default="gridworld")
    p.add_argument("--dataset", default="M")
    p.add_argument("--out", default=None, help="default docs/img/labelling_<task>.png")
    p.add_argument("--seed", type=int, default=3, help="which dataset segments are shown")
    p.add_argument("--wait", type=float, default=2.5, help="seconds of animation before the shot")
    args = p.parse_args(argv)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    out = pathlib.Path(args.out or f"docs/img/labelling_{args.task}.png")
    env = envs.make(args.task)
    drawer = make_drawer(env, workers=1)
    view = round_view(
        *dataset_proposal(args.task, args.dataset, 10, 100, args.seed), drawer, "pail/"
    )
    server = LabelServer(port=0)
    opts = webdriver.ChromeOptions()
    opts.binary_location = shutil.which("chromium")
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars"):
        opts.add_argument(a)
    driver = webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=opts)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            store = LabelStore(pathlib.Path(tmp) / "labels.jsonl")
            server.open_round(1, view, {}, store, drawer.render(view.todo[:2]))
            driver.set_window_size(720, 640)
            driver.get(server.url)
            time.sleep(args.wait)
            out.parent.mkdir(parents=True, exist_ok=True)
            driver.save_screenshot(str(out))
    finally:
        driver.quit()
        server.close()
        drawer.close()
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
