"""The seed axis sharded over 2 (forced host) devices gives the unsharded run's results."""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np

SCRIPT = textwrap.dedent(
    """
    import json, sys
    import jax, numpy as np
    sys.path.insert(0, "tests")
    from conftest import TINY_ENV, tiny_config
    from envs.gridworld import GridWorld
    from pail_jax.config import Hyperparams
    from pail_jax.rollout import rollout
    from pail_jax.runner import run_seeds
    from pail_jax.train import make_train

    assert jax.device_count() == 2, jax.devices()
    env = GridWorld(TINY_ENV)
    act = lambda obs, k: jax.random.uniform(k, (obs.shape[0], 2), minval=-1, maxval=1)
    demos, _ = rollout(env, act, jax.random.PRNGKey(123), 8)
    trainer = make_train(tiny_config(), env, demos, Hyperparams(beta=1.0, alpha=0.05))
    out = {}
    for shard in (True, False):
        state, hist, timing = run_seeds(trainer, [0, 1], progress=False, shard=shard)
        leaf = state.sac.actor
        out[str(shard)] = {
            "devices": timing["devices"],
            "placement": len(jax.tree_util.tree_leaves(leaf)[0].sharding.device_set),
            "metrics": {k: np.stack([h[k] for h in hist]).tolist() for k in hist[0]},
        }
    print(json.dumps(out))
    """
)


def test_sharded_equals_unsharded():
    env = {
        **os.environ,
        "XLA_FLAGS": "--xla_force_host_platform_device_count=2",
        "JAX_PLATFORMS": "cpu",
    }
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, timeout=900
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    sharded, plain = res["True"], res["False"]
    assert sharded["devices"] == 2 and sharded["placement"] == 2
    assert plain["devices"] == 1
    # Same computation per seed; a device holding 1 seed instead of 2 may pick other CPU kernels
    # (float summation order), so values agree to float precision, as vmapped vs sequential
    # seeds do in test_train.py.
    for k, v in plain["metrics"].items():
        np.testing.assert_allclose(sharded["metrics"][k], v, rtol=2e-3, atol=1e-5, err_msg=k)
