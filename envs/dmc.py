"""DeepMind Control tasks in MJX: cheetah_run, walker_walk, quadruped_walk.

The models are dm_control's own (``dm_control.suite.<domain>``), loaded into MJX; each task's
initial-state distribution, observation and reward are re-implemented in ``jax.numpy`` from the
suite's Python code, including ``rewards.tolerance``. ``tests/test_dmc_equivalence.py`` checks
reward and observation against dm_control's task on the same physics states.

Stepping follows dm_control's ``Physics.step`` (its "legacy step"): ``n_substeps`` MuJoCo steps
of the control timestep, after which position- and velocity-dependent quantities (including
position/velocity sensors) are brought up to date with the new state, while acceleration
sensors (quadruped's accelerometer and force/torque) keep the values of the last substep, as
``mj_step2`` + ``mj_step1`` leave them. DMC tasks never terminate; episodes are 1000 control
steps (the suite's time limit / control timestep) and end by truncation.
"""

import dataclasses
from collections.abc import Callable

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from envs.base import EnvState
from envs.mujoco import Solver, episode_returns

EPISODE_LENGTH = 1000

_HINGE, _SLIDE, _BALL, _FREE = (
    mujoco.mjtJoint.mjJNT_HINGE,
    mujoco.mjtJoint.mjJNT_SLIDE,
    mujoco.mjtJoint.mjJNT_BALL,
    mujoco.mjtJoint.mjJNT_FREE,
)


# ----------------------------------------------------------------------------------------------
# dm_control.utils.rewards.tolerance in jax.numpy
# ----------------------------------------------------------------------------------------------


def _sigmoid(x: jax.Array, value_at_1: float, sigmoid: str) -> jax.Array:
    """1 at ``x = 0``, ``value_at_1`` at ``x = 1`` (dm_control's ``_sigmoids``)."""
    if sigmoid == "gaussian":
        scale = np.sqrt(-2 * np.log(value_at_1))
        return jnp.exp(-0.5 * (x * scale) ** 2)
    if sigmoid == "hyperbolic":
        return 1 / jnp.cosh(x * np.arccosh(1 / value_at_1))
    if sigmoid == "long_tail":
        return 1 / ((x * np.sqrt(1 / value_at_1 - 1)) ** 2 + 1)
    if sigmoid == "reciprocal":
        return 1 / (jnp.abs(x) * (1 / value_at_1 - 1) + 1)
    if sigmoid == "cosine":
        sx = x * np.arccos(2 * value_at_1 - 1) / np.pi
        return jnp.where(jnp.abs(sx) < 1, (1 + jnp.cos(np.pi * sx)) / 2, 0.0)
    if sigmoid == "linear":
        sx = x * (1 - value_at_1)
        return jnp.where(jnp.abs(sx) < 1, 1 - sx, 0.0)
    if sigmoid == "quadratic":
        sx = x * np.sqrt(1 - value_at_1)
        return jnp.where(jnp.abs(sx) < 1, 1 - sx**2, 0.0)
    if sigmoid == "tanh_squared":
        return 1 - jnp.tanh(x * np.arctanh(np.sqrt(1 - value_at_1))) ** 2
    raise ValueError(f"unknown sigmoid {sigmoid!r}")


def tolerance(
    x: jax.Array,
    bounds: tuple[float, float] = (0.0, 0.0),
    margin: float = 0.0,
    sigmoid: str = "gaussian",
    value_at_margin: float = 0.1,
) -> jax.Array:
    """1 inside ``bounds``, falling off over ``margin`` outside (dm_control ``rewards.tolerance``).

    Same arguments and values as dm_control's; ``x`` may have any shape.
    """
    lower, upper = bounds
    if lower > upper:
        raise ValueError("lower bound must be <= upper bound")
    if margin < 0:
        raise ValueError("margin must be non-negative")
    in_bounds = (lower <= x) & (x <= upper)
    if margin == 0:
        return jnp.where(in_bounds, 1.0, 0.0)
    d = jnp.where(x < lower, lower - x, x - upper) / margin
    return jnp.where(in_bounds, 1.0, _sigmoid(d, value_at_margin, sigmoid))


# ----------------------------------------------------------------------------------------------
# Tasks
# ----------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _Spec:
    domain: str
    control_timestep: float
    model: Callable[[], tuple[str, dict]]
    init: Callable[["DMCTask", jax.Array, mjx.Data], mjx.Data]
    observation: Callable[["DMCTask", mjx.Data], jax.Array]
    reward: Callable[["DMCTask", mjx.Data], jax.Array]
    # qpos[:pose_size]: what the observation leaves out of the pose (the labelling page's clips)
    pose_size: int = 0


def _randomize_joints(task: "DMCTask", key: jax.Array, qpos: jax.Array) -> jax.Array:
    """``randomizers.randomize_limited_and_rotational_joints`` on a ``[nq]`` qpos."""
    m = task.mj_model
    keys = jax.random.split(key, m.njnt)
    for j in range(m.njnt):
        adr, typ, limited = int(m.jnt_qposadr[j]), m.jnt_type[j], bool(m.jnt_limited[j])
        lo, hi = (float(v) for v in m.jnt_range[j])
        if limited and typ in (_HINGE, _SLIDE):
            qpos = qpos.at[adr].set(jax.random.uniform(keys[j], (), minval=lo, maxval=hi))
        elif limited and typ == _BALL:
            raise NotImplementedError("limited ball joints are not used by our DMC tasks")
        elif not limited and typ == _HINGE:
            qpos = qpos.at[adr].set(jax.random.uniform(keys[j], (), minval=-np.pi, maxval=np.pi))
        elif not limited and typ == _BALL:
            q = jax.random.normal(keys[j], (4,))
            qpos = qpos.at[adr : adr + 4].set(q / jnp.linalg.norm(q))
        elif not limited and typ == _FREE:
            q = jax.random.uniform(keys[j], (4,))
            qpos = qpos.at[adr + 3 : adr + 7].set(q / jnp.linalg.norm(q))
    return qpos


def _cheetah_model():
    from dm_control.suite import cheetah

    return cheetah.get_model_and_assets()


def _cheetah_init(task: "DMCTask", key: jax.Array, data: mjx.Data) -> mjx.Data:
    """Limited joints uniform in range, then 200 physics steps to settle (``Cheetah``)."""
    m = task.mj_model
    lim = np.nonzero(m.jnt_limited == 1)[0]
    lo, hi = m.jnt_range[lim].T
    qpos = data.qpos.at[m.jnt_qposadr[lim]].set(
        jax.random.uniform(key, (len(lim),), minval=lo, maxval=hi)
    )
    data = data.replace(qpos=qpos)
    data = jax.lax.fori_loop(0, 200, lambda _, d: mjx.step(task.model, d), data)
    return data.replace(time=jnp.zeros_like(data.time))


def _cheetah_obs(task: "DMCTask", data: mjx.Data) -> jax.Array:
    return jnp.concatenate([data.qpos[1:], data.qvel])


def _cheetah_reward(task: "DMCTask", data: mjx.Data) -> jax.Array:
    speed = task.sensor(data, "torso_subtreelinvel")[0]
    return tolerance(
        speed, bounds=(10.0, float("inf")), margin=10.0, value_at_margin=0.0, sigmoid="linear"
    )


def _walker_model():
    from dm_control.suite import walker

    return walker.get_model_and_assets()


def _walker_init(task: "DMCTask", key: jax.Array, data: mjx.Data) -> mjx.Data:
    return data.replace(qpos=_randomize_joints(task, key, data.qpos))


def _walker_obs(task: "DMCTask", data: mjx.Data) -> jax.Array:
    xmat = data.xmat.reshape(-1, 3, 3)
    orientations = xmat[1:][:, 0, jnp.array([0, 2])].ravel()  # xx, xz of every body
    height = data.xpos[task.body("torso"), 2]
    return jnp.concatenate([orientations, height[None], data.qvel])


def _walker_reward(task: "DMCTask", data: mjx.Data) -> jax.Array:
    torso = task.body("torso")
    height = data.xpos[torso, 2]
    upright_zz = data.xmat.reshape(-1, 3, 3)[torso, 2, 2]
    standing = tolerance(height, bounds=(1.2, float("inf")), margin=0.6)
    stand = (3 * standing + (1 + upright_zz) / 2) / 4
    speed = task.sensor(data, "torso_subtreelinvel")[0]
    move = tolerance(
        speed, bounds=(1.0, float("inf")), margin=0.5, value_at_margin=0.5, sigmoid="linear"
    )
    return stand * (5 * move + 1) / 6


_QUADRUPED_WALK_SPEED = 0.5


def _quadruped_model():
    from dm_control.suite import common, quadruped

    xml = quadruped.make_model(
        floor_size=quadruped._DEFAULT_TIME_LIMIT * quadruped._WALK_SPEED,
        terrain=False,
        rangefinders=False,
        walls_and_ball=False,
    )
    return xml, common.ASSETS


def _has_contact(task: "DMCTask", data: mjx.Data) -> jax.Array:
    data = mjx.kinematics(task.model, data)
    data = mjx.com_pos(task.model, data)
    data = mjx.collision(task.model, data)
    c = data._impl.contact
    return jnp.any(c.dist < c.includemargin)


def _quadruped_init(task: "DMCTask", key: jax.Array, data: mjx.Data) -> mjx.Data:
    """Random orientation, then the lowest height on a 1 cm grid without contacts (``Move``)."""
    q = jax.random.normal(key, (4,))
    q = q / jnp.linalg.norm(q)
    adr = task.mj_model.joint("root").qposadr[0]

    def at(k):
        root = jnp.concatenate([jnp.array([0.0, 0.0]), 0.01 * k[None], q])
        return data.replace(qpos=data.qpos.at[adr : adr + 7].set(root))

    k = jax.lax.while_loop(
        lambda k: _has_contact(task, at(k)) & (k < 10_000),
        lambda k: k + 1,
        jnp.zeros((), jnp.float32),
    )
    return at(k)


def _quadruped_obs(task: "DMCTask", data: mjx.Data) -> jax.Array:
    m = task.mj_model
    hinges = np.nonzero(m.jnt_type == _HINGE)[0]
    ego = jnp.concatenate(
        [data.qpos[m.jnt_qposadr[hinges]], data.qvel[m.jnt_dofadr[hinges]], data.act]
    )
    upright = data.xmat.reshape(-1, 3, 3)[task.body("torso"), 2, 2]
    imu = task.sensors_of_type(
        data, mujoco.mjtSensor.mjSENS_GYRO, mujoco.mjtSensor.mjSENS_ACCELEROMETER
    )
    ft = task.sensors_of_type(data, mujoco.mjtSensor.mjSENS_FORCE, mujoco.mjtSensor.mjSENS_TORQUE)
    velocity = task.sensor(data, "velocimeter")
    return jnp.concatenate([ego, velocity, upright[None], imu, jnp.arcsinh(ft)])


def _quadruped_reward(task: "DMCTask", data: mjx.Data) -> jax.Array:
    upright_zz = data.xmat.reshape(-1, 3, 3)[task.body("torso"), 2, 2]
    upright = tolerance(
        upright_zz, bounds=(1.0, float("inf")), sigmoid="linear", margin=2.0, value_at_margin=0.0
    )
    speed = task.sensor(data, "velocimeter")[0]
    move = tolerance(
        speed,
        bounds=(_QUADRUPED_WALK_SPEED, float("inf")),
        margin=_QUADRUPED_WALK_SPEED,
        value_at_margin=0.5,
        sigmoid="linear",
    )
    return upright * move


SPECS = {
    "cheetah_run": _Spec(
        "cheetah", 0.01, _cheetah_model, _cheetah_init, _cheetah_obs, _cheetah_reward
    ),
    "walker_walk": _Spec("walker", 0.025, _walker_model, _walker_init, _walker_obs, _walker_reward),
    # quadruped's observation has its hinges, not its root's position and quaternion (qpos[:7])
    "quadruped_walk": _Spec(
        "quadruped", 0.02, _quadruped_model, _quadruped_init, _quadruped_obs, _quadruped_reward, 7
    ),
}


def suite_task(name: str) -> tuple[str, str]:
    """dm_control's ``(domain, task)`` for our task ``name``, e.g. ``("quadruped", "walk")``."""
    domain = SPECS[name].domain
    return domain, name.removeprefix(domain + "_")


# Solver caps (None: the suite's own Newton settings, 100 iterations / 50 line search).
FAST_SOLVER = {name: Solver() for name in SPECS}


class DMCTask:
    """A dm_control suite task, simulated in MJX, behind the ``Env`` protocol.

    Observation ``[O]``: the suite's observation dict flattened in its own key order. Action
    ``[A]`` in ``[-1, 1]`` is mapped linearly onto the actuators' ctrlrange (identity for
    cheetah and walker, whose ranges are [-1, 1]).
    """

    reset_pool = 256

    def __init__(
        self, name: str, solver: Solver | None = None, episode_length: int = EPISODE_LENGTH
    ):
        if name not in SPECS:
            raise ValueError(f"unknown DMC task {name!r}; valid: {', '.join(SPECS)}")
        spec = SPECS[name]
        xml, assets = spec.model()
        m = mujoco.MjModel.from_xml_string(xml, assets)
        solver = FAST_SOLVER[name] if solver is None else solver
        if solver.iterations is not None:
            m.opt.iterations = solver.iterations
        if solver.ls_iterations is not None:
            m.opt.ls_iterations = solver.ls_iterations
        self.spec, self.mj_model, self.name = spec, m, name
        self.model = mjx.put_model(m)
        # dm_control's ``Physics.after_reset`` runs ``mj_forward`` with actuation disabled, so
        # the first observation's acceleration sensors see no actuator force.
        m_noact = mujoco.MjModel.from_xml_string(xml, assets)
        m_noact.opt.iterations, m_noact.opt.ls_iterations = m.opt.iterations, m.opt.ls_iterations
        m_noact.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_ACTUATION
        self._model_noact = mjx.put_model(m_noact)
        self.solver = Solver(int(m.opt.iterations), int(m.opt.ls_iterations))
        self.n_substeps = round(spec.control_timestep / m.opt.timestep)
        self.dt = float(spec.control_timestep)  # seconds per env step
        self.episode_length = episode_length
        self.action_size = int(m.nu)
        lo, hi = m.actuator_ctrlrange.T
        self._ctrl_lo, self._ctrl_hi = jnp.asarray(lo), jnp.asarray(hi)
        # the observation's shape, traced on a fresh state: tracing ``reset`` (quadruped's contact
        # search and forward) took 7 s more
        obs_shape = jax.eval_shape(lambda: self.observe(mjx.make_data(self.model))[0]).shape
        self.obs_size = int(obs_shape[-1])
        self.pose_size = spec.pose_size

    # Lookups (static, from the MuJoCo model).
    def body(self, name: str) -> int:
        return int(self.mj_model.body(name).id)

    def sensor(self, data: mjx.Data, name: str) -> jax.Array:
        s = self.mj_model.sensor(name)
        return data.sensordata[int(s.adr[0]) : int(s.adr[0]) + int(s.dim[0])]

    def sensors_of_type(self, data: mjx.Data, *types) -> jax.Array:
        """Readings of every sensor of ``types``, in sensor-id order (dm_control's order)."""
        m = self.mj_model
        ids = np.nonzero(np.isin(m.sensor_type, types))[0]
        idx = np.concatenate(
            [np.arange(m.sensor_adr[i], m.sensor_adr[i] + m.sensor_dim[i]) for i in ids]
        )
        return data.sensordata[idx]

    def sync(self, data: mjx.Data) -> mjx.Data:
        """Position/velocity quantities and sensors of the current state (``mj_step1``)."""
        for fn in (mjx.kinematics, mjx.com_pos, mjx.sensor_pos, mjx.com_vel, mjx.sensor_vel):
            data = fn(self.model, data)
        return data

    def observe(self, data: mjx.Data) -> tuple[jax.Array, jax.Array]:
        """``(observation [O], reward [])`` of a synced state."""
        obs = self.spec.observation(self, data).astype(jnp.float32)
        return obs, self.spec.reward(self, data).astype(jnp.float32)

    def pose(self, state: EnvState) -> jax.Array:
        """``[pose_size]``: the coordinates ``qpos[:pose_size]`` the observation leaves out."""
        return state.internal.qpos[: self.pose_size]

    def _wrap(self, data, t, reward) -> EnvState:
        obs, _ = self.observe(data)
        zero = jnp.zeros((), jnp.float32)
        return EnvState(
            obs=obs,
            reward=reward,
            terminated=zero,
            truncated=(t >= self.episode_length).astype(jnp.float32),
            t=t,
            metrics={},
            internal=data,
        )

    def reset(self, key: jax.Array) -> EnvState:
        data = mjx.make_data(self.model)
        data = self.spec.init(self, key, data)
        data = mjx.forward(self._model_noact, data)
        return self._wrap(data, jnp.zeros((), jnp.int32), jnp.zeros((), jnp.float32))

    def step(self, state: EnvState, action: jax.Array) -> EnvState:
        a = jnp.clip(action, -1.0, 1.0)
        ctrl = self._ctrl_lo + (a + 1.0) * 0.5 * (self._ctrl_hi - self._ctrl_lo)
        data = state.internal.replace(ctrl=ctrl)
        data = jax.lax.fori_loop(0, self.n_substeps, lambda _, d: mjx.step(self.model, d), data)
        data = self.sync(data)
        _, reward = self.observe(data)
        return self._wrap(data, state.t + 1, reward)

    def episode_metrics(
        self, metrics: dict[str, jax.Array], rewards: jax.Array, mask: jax.Array
    ) -> dict[str, jax.Array]:
        return episode_returns(rewards, mask)
