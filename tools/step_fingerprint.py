"""``python tools/step_fingerprint.py OUT.json``: a fingerprint of the train step on tiny GridWorld
runs, to show that a refactor left the step bit for bit as it was.

Runs the tests' tiny config (``tests/conftest.py``: 3 chunks, 2 seeds vmapped) for ``pail``,
``mce_irl``, ``sac`` and ``pail`` with ``scan_updates``, ``disc_grad_penalty``, ``auto_alpha``,
``mean_action_envs`` and ``query_pool=augmented``, ``pebble`` and ``bc_pebble`` (since
2026-12-24) on a tiny session schedule, and writes every chunk's metrics and a hash
of the final state's leaves (as a sorted multiset, so a reordering of the state's fields does
not change it; a new leaf does). Run it in two checkouts on one install and compare the files:
``python -c "import json,sys; a,b=(json.load(open(f)) for f in sys.argv[1:]); print(a==b)" A B``.
Pass ``--set FIELD=VALUE`` to fix options whose defaults changed (``bt_epoch_steps=capacity``
for the step before 2026-12-16). Not a test: CPU results differ between installs.
"""

import argparse
import dataclasses
import hashlib
import json
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
# tests/test_pebble.py's tiny schedule: warm-up 40 + unsupervised 40 env steps, so the first
# session ends chunk 0, a later one at 160, a budget of 10
PEBBLE_SCHEDULE = dict(
    unsup_env_steps=40, query_every_env_steps=80, query_budget=10, reset_updates=3, knn_k=2
)
VARIANTS = [
    ("pail", {}),
    ("mce_irl", {}),
    ("sac", {}),
    (
        "pail",
        dict(
            scan_updates=True,
            disc_grad_penalty=1.0,
            auto_alpha=True,
            mean_action_envs=2,
            query_pool="augmented",
        ),
    ),
    ("pebble", PEBBLE_SCHEDULE),
    ("bc_pebble", {**PEBBLE_SCHEDULE, "replay_capacity": 400, "bc_steps": 20, "bc_batch": 16}),
]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("out")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE")
    args = p.parse_args(argv)
    sys.path[:0] = [str(ROOT), str(ROOT / "tests")]
    import jax
    import jax.numpy as jnp
    import numpy as np
    from conftest import TINY_ENV, tiny_config

    from envs.gridworld import GridWorld
    from pail_jax.config import Hyperparams, apply_overrides
    from pail_jax.rollout import rollout
    from pail_jax.runner import compile_fns
    from pail_jax.train import make_train

    env = GridWorld(TINY_ENV)
    act = lambda obs, k: jax.random.uniform(k, (obs.shape[0], 2), minval=-1, maxval=1)
    demos, _ = rollout(env, act, jax.random.PRNGKey(123), 8)
    out = {}
    for method, extra in VARIANTS:
        cfg, hp = apply_overrides(
            tiny_config(method=method, **extra),
            Hyperparams(beta=1.0, alpha=0.05, lr_reward=1e-3),
            args.set,
        )
        trainer = make_train(cfg, env, None if method == "sac" else demos, hp)
        init, chunk = compile_fns(trainer)
        state = init(
            jnp.stack([jax.random.PRNGKey(0), jax.random.PRNGKey(1)]), trainer.default_hparams
        )
        history = []
        for c in range(cfg.n_chunks):
            state, m = chunk(state, jnp.int32(c))
            history.append(jax.device_get(m))
        leaves = jax.tree_util.tree_leaves(jax.device_get(state))
        digest = hashlib.sha256()
        for h in sorted(hashlib.sha256(np.asarray(x).tobytes()).hexdigest() for x in leaves):
            digest.update(h.encode())
        name = method + ("+options" if extra else "")
        out[name] = {
            "state": digest.hexdigest(),
            "metrics": {
                k: [np.asarray(m[k]).tolist() for m in history] for k in sorted(history[0])
            },
            "config": {k: v for k, v in dataclasses.asdict(cfg).items() if k in extra},
        }
        print(name, digest.hexdigest()[:16], flush=True)
    pathlib.Path(args.out).write_text(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
