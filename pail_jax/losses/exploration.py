"""PEBBLE's unsupervised pre-training reward (Lee, Smith and Abbeel 2021, Sec. 4.1; B-Pref code).

``knn_state_entropy`` is the particle estimate of the state entropy: a state's reward is its
distance to its k-th nearest neighbour among the replay's observations. B-Pref divides it by a
running standard deviation (``running_moments``), with the update B-Pref's code computes, bug
included (see ``running_moments``).
"""

import flax.struct
import jax
import jax.numpy as jnp


@flax.struct.dataclass
class RunningMoments:
    """B-Pref's ``TorchRunningMeanStd`` state: scalars, initialised to ``(0, 1, 1e-4)``."""

    mean: jax.Array
    var: jax.Array
    count: jax.Array

    @classmethod
    def init(cls) -> "RunningMoments":
        return cls(jnp.zeros(()), jnp.ones(()), jnp.asarray(1e-4, jnp.float32))

    @property
    def std(self) -> jax.Array:
        return jnp.sqrt(self.var)


def knn_state_entropy(
    obs: jax.Array, reference: jax.Array, valid: jax.Array, k: int, block: int = 32
) -> jax.Array:
    """PEBBLE's intrinsic reward ``||s - s^{k-NN}||_2`` for a batch of states.

    ``obs [B, O]`` are drawn from ``reference [K, O]`` (the replay's observations; ``valid [K]``
    masks its unfilled rows), so each state is its own nearest neighbour at distance 0: as in
    B-Pref's ``compute_state_entropy`` the reward is the (k+1)-th smallest distance, each
    distance the norm of the difference. Returns ``[B]``.

    Two passes, so that the ``[B, K, O]`` differences are never formed: squared distances from
    one matrix product (centred on the batch's mean) rank the reference in blocks of ``block``
    rows, and the exact norms are taken over the ``k + 1`` blocks with the smallest minima only.
    Those blocks hold the ``k + 1`` nearest rows (a row outside them has ``k + 1`` blocks' minima
    at or below it), so the result is the brute force's up to rounding: the same norms, which
    XLA may round in another order (up to 3e-6 relative where duplicate states tie), and where
    two distances lie within the product's rounding across a block boundary, possibly the other
    of the two. On a 2-core CPU this is 5.6-11x faster than the brute force at ``B = 256`` and
    6 000 to 10 000 reference rows (``experiments.bench_knn``, ``bench/knn.jsonl``).
    """
    n_obs, n_ref = obs.shape[0], reference.shape[0]
    n_blocks = -(-n_ref // block)
    pad = n_blocks * block - n_ref
    reference = jnp.pad(reference, ((0, pad), (0, 0)))
    valid = jnp.pad(valid, (0, pad))
    if n_blocks > k + 1:
        centre = jnp.mean(obs, axis=0)
        x, y = obs - centre, reference - centre
        sq = jnp.sum(x**2, -1)[:, None] + jnp.sum(y**2, -1)[None, :] - 2.0 * x @ y.T
        sq = jnp.where(valid[None, :], sq, jnp.inf).reshape(n_obs, n_blocks, block)
        _, picks = jax.lax.top_k(-jnp.min(sq, axis=2), k + 1)  # [B, k+1], distinct blocks
        cand = reference.reshape(n_blocks, block, -1)[picks].reshape(n_obs, -1, obs.shape[1])
        cand_valid = valid.reshape(n_blocks, block)[picks].reshape(n_obs, -1)
    else:  # the whole reference is no more than the k + 1 blocks
        cand = jnp.broadcast_to(reference, (n_obs, *reference.shape))
        cand_valid = jnp.broadcast_to(valid, (n_obs, valid.shape[0]))
    d = jnp.linalg.norm(obs[:, None, :] - cand, axis=-1)
    return kth_smallest(jnp.where(cand_valid, d, jnp.inf), k)


def kth_smallest(d: jax.Array, k: int) -> jax.Array:
    """The (k+1)-th smallest entry of each row of ``d [B, N]`` (ties counted apart), ``[B]``:
    k passes that each strike out the row's smallest remaining entry, then a min. Exact, and on
    a CPU 13x faster than ``lax.top_k`` over the rows (which sorts every row)."""
    rows = jnp.arange(d.shape[0])
    for _ in range(k):
        d = d.at[rows, jnp.argmin(d, axis=1)].set(jnp.inf)
    return jnp.min(d, axis=1)


def running_moments(stats: RunningMoments, x: jax.Array) -> RunningMoments:
    """B-Pref's running mean and variance after the batch ``x [B]``, as its code computes them.

    Chan et al.'s parallel update with the unbiased batch variance, except that B-Pref's
    ``update_mean_var_count_from_moments`` writes ``mean + delta + B / (n + B)`` where Chan has
    ``mean + delta * B / (n + B)``. Only the std is used (the reward is ``r / std``); the wrong
    mean enters it through ``delta`` of the next batch. Kept as B-Pref runs it.
    """
    b = jnp.asarray(x.shape[0], jnp.float32)
    batch_mean, batch_var = jnp.mean(x), jnp.var(x, ddof=1)
    delta = batch_mean - stats.mean
    total = stats.count + b
    mean = stats.mean + delta + b / total
    m2 = stats.var * stats.count + batch_var * b + delta**2 * stats.count * b / total
    return RunningMoments(mean, m2 / total, total)
