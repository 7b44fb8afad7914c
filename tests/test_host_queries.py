"""Query rounds answered on the host (``host_queries``): the chunk cut into its steps, the
round and its end gives the same run as the round inside the step, when the scripted teacher
answers on the host with the same keys."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pail_jax.train import make_train
from tests.conftest import tiny_config


def test_host_rounds_with_the_scripted_teacher_equal_the_in_step_run(
    tiny_env, tiny_demos, tiny_hparams
):
    keys = jax.random.split(jax.random.PRNGKey(4), 2)
    step = make_train(tiny_config(), tiny_env, tiny_demos, tiny_hparams)
    s_init = jax.jit(jax.vmap(step.init))(keys)
    chunk = jax.jit(jax.vmap(step.chunk, in_axes=(0, None)))
    state, in_step = s_init, []
    for c in range(step.config.n_chunks):
        state, m = chunk(state, jnp.int32(c))
        in_step.append(m)

    host = make_train(tiny_config(host_queries=True), tiny_env, tiny_demos, tiny_hparams)
    vm = lambda f, *axes: jax.jit(jax.vmap(f, in_axes=axes or 0))
    steps_fn = vm(host.chunk_steps, 0, None)
    finish, propose_aug = vm(host.chunk_finish), vm(host.propose_augmentation)
    labels = vm(host.scripted_labels)
    incorporate = vm(host.incorporate)
    hs = jax.jit(jax.vmap(host.init))(keys)
    assert int(hs.pref.buffer.ptr[0]) == 0  # no round inside init
    proposal = vm(host.propose_initial)(hs, keys)
    hs = incorporate(hs, proposal, *labels(proposal, hs.hparams))
    asked = [True]
    for c in range(host.config.n_chunks):
        hs, steps = steps_fn(hs, jnp.int32(c))
        if host.round_due(c):
            hs, proposal = propose_aug(hs, steps.round_key)
            hs = incorporate(hs, proposal, *labels(proposal, hs.hparams))
            asked.append(True)
        m = finish(hs, steps)
        for k in in_step[c]:
            np.testing.assert_allclose(m[k], in_step[c][k], rtol=1e-5, atol=1e-6, err_msg=k)
    assert len(asked) == 1 + host.config.n_aug_rounds
    for a, b in zip(jax.tree_util.tree_leaves(hs), jax.tree_util.tree_leaves(state), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(hs.pref.buffer.pairs.label, state.pref.buffer.pairs.label)


def test_host_queries_refuse_the_in_step_paths(tiny_env, tiny_demos):
    host = make_train(tiny_config(host_queries=True), tiny_env, tiny_demos)
    with pytest.raises(ValueError, match="need the host loop"):
        jax.eval_shape(host.train, jax.random.PRNGKey(0))
    with pytest.raises(ValueError, match="PEBBLE's sessions"):
        tiny_config(method="pebble", host_queries=True, unsup_env_steps=40).validate()
