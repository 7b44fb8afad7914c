"""Stored poses (``TrajectoryBatch.pose``): what a task's observation leaves out (quadruped's
root) goes with its trajectories from the env step to the labelling page's segments.

A GridWorld whose ``pose`` is ``[10 x position, t]`` stands in for quadruped_walk (compiling
quadruped's physics takes minutes here): every stored pose must be the one of its own step.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs.base import pose_size
from envs.gridworld import GridWorld
from pail_jax.rollout import rollout
from tests.conftest import TINY_ENV, tiny_config


class PosedGridWorld(GridWorld):
    pose_size = 3

    def pose(self, state):
        return jnp.concatenate([10.0 * state.obs[:2], state.t[None].astype(jnp.float32)])


def _check(obs, pose, mask, t0=None):
    """``pose [..., T, 3]`` is ``[10 x obs[:2], t]`` on the valid steps, zero after them."""
    mask = np.asarray(mask, bool)
    obs, pose = np.asarray(obs), np.asarray(pose)
    np.testing.assert_allclose(pose[..., :2][mask], 10.0 * obs[..., :2][mask], rtol=1e-6)
    assert (pose[~mask] == 0).all()
    if t0 is not None:  # whole trajectories: the step index
        t = np.broadcast_to(np.arange(pose.shape[-2]), mask.shape)
        np.testing.assert_array_equal(pose[..., 2][mask], t[mask])


@pytest.fixture(scope="module")
def posed_env():
    return PosedGridWorld(TINY_ENV)


def test_rollouts_store_each_steps_pose(posed_env, tiny_env):
    act = lambda obs, k: jax.random.uniform(k, (obs.shape[0], 2), minval=-1, maxval=1)
    trajs, _ = rollout(posed_env, act, jax.random.PRNGKey(0), 6)
    assert pose_size(posed_env) == 3 and pose_size(tiny_env) == 0
    assert trajs.pose.shape == (6, TINY_ENV.episode_length, 3)
    _check(trajs.obs, trajs.pose, trajs.step_mask(), t0=0)
    assert rollout(tiny_env, act, jax.random.PRNGKey(0), 6)[0].pose is None  # as it was


def test_poses_reach_the_proposal_of_a_host_round(posed_env):
    """PAIL on the posed env, query rounds on the host: the demonstrations' poses go into D^d,
    the collected episodes' into the ring and, by augmentation, D^d; the round's proposal cuts
    each segment's poses with its observations; the preference buffer keeps none; the page's
    drawer gets each segment's valid poses beside its observations."""
    from pail_jax.labelling.labellers import round_view
    from pail_jax.train import make_train

    act = lambda obs, k: jax.random.uniform(k, (obs.shape[0], 2), minval=-1, maxval=1)
    demos, _ = rollout(posed_env, act, jax.random.PRNGKey(1), 8)
    cfg = tiny_config(host_queries=True, total_env_steps=160, iterations_per_chunk=20)
    trainer = make_train(cfg, posed_env, demos)
    key = jax.random.PRNGKey(0)
    state = jax.jit(trainer.init)(key, trainer.default_hparams)
    store = state.demos.store
    _check(store.trajs.obs, store.trajs.pose, store.trajs.step_mask(), t0=0)
    proposal = jax.jit(trainer.propose_initial)(state, key)
    pairs = proposal.pairs
    assert pairs.pose0.shape == (*pairs.obs0.shape[:-1], 3)
    for side in "01":
        _check(getattr(pairs, "obs" + side), getattr(pairs, "pose" + side),
               getattr(pairs, "mask" + side))  # fmt: skip
    label, answered = trainer.scripted_labels(proposal, trainer.default_hparams)
    state = jax.jit(trainer.incorporate)(state, proposal, label, answered)
    assert state.pref.buffer.pairs.pose0 is None
    steps_fn = jax.jit(trainer.chunk_steps)
    for idx in range(2):  # 80 env steps: four finished episodes per env in the ring
        state, steps = steps_fn(state, jnp.asarray(idx))
    ring = state.collect.ring
    assert int(ring.valid.sum()) == cfg.aug_recent
    _check(ring.trajs.obs, ring.trajs.pose, ring.trajs.step_mask(), t0=0)
    state, proposal = jax.jit(trainer.propose_augmentation)(state, steps.round_key)
    store = state.demos.store
    assert int(store.valid.sum()) == cfg.n_demos + cfg.aug_m
    _check(store.trajs.obs, store.trajs.pose, store.trajs.step_mask(), t0=0)

    class Recorder:
        scene, seen = {}, []

        def segment(self, obs, url, pose=None):
            self.seen.append((obs, pose))
            return {}, None

    batched = jax.tree_util.tree_map(lambda x: x[None], (proposal, state))
    view = round_view(*batched, drawer=Recorder())
    assert len(view.pairs) == cfg.queries_per_round and len(Recorder.seen) == 2 * len(view.pairs)
    for obs, pose in Recorder.seen:
        assert pose.shape == (len(obs), 3)
        np.testing.assert_allclose(pose[:, :2], 10.0 * obs[:, :2], rtol=1e-6)
