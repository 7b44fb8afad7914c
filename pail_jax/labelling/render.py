"""Clips of the MuJoCo tasks for the labelling page, rendered on the CPU.

A segment holds observations, not simulator states; for the brax tasks and dm_control's
cheetah the observation starts with ``qpos`` less the root's ground position (x, and y for ant
and humanoid) followed by ``qvel``, so the pose is read back from it and the ground position
integrated from the root's velocity (the camera tracks the torso, so only the floor's motion
shows it); dm_control's walker gives its bodies' orientations and the torso's height, from
which ``walker_qpos_from_obs`` reads the joint angles back; quadruped's observation has its
hinges but not its root, whose qpos its trajectories store per step. Frames come from
MuJoCo's renderer through EGL (Mesa's software renderer where there is no GPU: Debian's
``libegl1`` and ``libegl-mesa0``), every ``stride``-th step of a segment, one JPEG strip per
segment.

MuJoCo chooses its OpenGL platform when it is first imported, which in a training process is
long before a query round (by brax, without a platform: GLFW, which needs a display). So the
frames are drawn in worker processes started with ``MUJOCO_GL=egl``: ``python -m
pail_jax.labelling.render`` reads the model, then segments, and writes the JPEG strips, each
message a length-prefixed ``.npz`` on stdin or stdout; ``ClipRenderer`` starts ``workers`` of
them once and splits each round between them.
"""

import io
import os
import struct
import subprocess
import sys

import numpy as np

# Root coordinates that the observation leaves out: brax's exclude_current_positions, and
# dm_control's cheetah (its "position" is qpos[1:], then "velocity" qvel, as brax's).
EXCLUDED = {"hopper": 1, "walker2d": 1, "halfcheetah": 1, "ant": 2, "humanoid": 2, "cheetah_run": 1}
# The tasks the page draws: those above, dm_control's walker (``walker_qpos_from_obs``) and
# quadruped, whose observation gives the hinges but not the root: its trajectories store the
# root's qpos per step (``envs.dmc.DMCTask.pose``, ``envs.base.pose_size`` of them), and its
# segments come ``[pose | obs]``.
DRAWABLE = (*EXCLUDED, "walker_walk", "quadruped_walk")


def integrate(v: np.ndarray, dt: float) -> np.ndarray:
    """Positions ``[T, ...]`` from 0 of the velocities ``[T, ...]`` seen at each step, by the
    trapezoid rule (on a random dm_control walker episode its x drifted 0.4 cm in 50 steps
    against 2.8 cm by the velocity before each step)."""
    steps = 0.5 * (v[:-1] + v[1:]) * dt
    return np.concatenate([np.zeros_like(v[:1]), np.cumsum(steps, 0)])


def qpos_from_obs(obs: np.ndarray, nq: int, excluded: int, dt: float) -> np.ndarray:
    """``[T, nq]`` poses of a segment's observations ``[T, O]``: the root's ground position
    integrated from its velocity (from 0), the rest as observed."""
    k = excluded
    rest = obs[:, : nq - k]
    root_vel = obs[:, nq - k : nq]  # qvel's first k entries: the root's ground velocity
    return np.concatenate([integrate(root_vel, dt), rest], axis=1)


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2 * np.pi) - np.pi


def walker_qpos_from_obs(obs: np.ndarray, model, dt: float) -> np.ndarray:
    """``[T, nq]`` poses of dm_control walker observations ``[T, O]`` (``orientations``: the
    xx and xz entries of every body's rotation, bodies 1..nbody-1; ``height``: the torso's z;
    ``velocity``: qvel). The walker is planar: each body turns about the y axis by
    ``theta = atan2(xz, xx)``, so a hinge's angle is its axis sign times the turn of its body
    from its parent's (``rooty``'s parent is the world), ``rootz`` is the torso's height less
    its rest height, and ``rootx`` is integrated from its velocity (from 0)."""
    nb = model.nbody - 1
    theta = np.concatenate(
        [np.zeros((len(obs), 1)), np.arctan2(obs[:, 1 : 2 * nb : 2], obs[:, 0 : 2 * nb : 2])], 1
    )  # [T, nbody]: the world's, then each body's
    height, qvel = obs[:, 2 * nb], obs[:, 2 * nb + 1 :]
    qpos = np.zeros((len(obs), model.nq))
    for j in range(model.njnt):
        adr, name = model.jnt_qposadr[j], model.joint(j).name
        body = model.jnt_bodyid[j]
        if name == "rootz":
            qpos[:, adr] = height - model.body_pos[body, 2]
        elif name == "rootx":
            qpos[:, adr] = integrate(qvel[:, model.jnt_dofadr[j]], dt)
        else:  # a hinge about +-y
            turn = _wrap(theta[:, body] - theta[:, model.body_parentid[body]])
            qpos[:, adr] = np.sign(model.jnt_axis[j, 1]) * turn
    return qpos


def stored_root_qpos(seg: np.ndarray, nq: int, k: int) -> np.ndarray:
    """``[T, nq]`` poses of ``seg = [stored qpos[:k] | observation]`` ``[T, k + O]`` whose
    observation starts with the rest of qpos (quadruped's ``egocentric_state``: its 16 hinges
    in qpos order)."""
    return np.concatenate([seg[:, :k], seg[:, k : k + nq - k]], axis=1)


def heading_degrees(quat: np.ndarray) -> float:
    """The yaw (degrees) of a root quaternion ``(w, x, y, z)``: where the body's x axis points."""
    w, x, y, z = quat
    return float(np.degrees(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))))


def poses(task: str, obs: np.ndarray, model, dt: float, stored: int = 0) -> np.ndarray:
    """``[T, nq]`` poses of a segment of ``task`` (one of ``DRAWABLE``) from its observations;
    for a task that stores ``stored`` > 0 root coordinates, ``[stored root | observation]``."""
    if stored:
        return stored_root_qpos(obs, model.nq, stored)
    if task == "walker_walk":
        return walker_qpos_from_obs(obs, model, dt)
    return qpos_from_obs(obs, model.nq, EXCLUDED[task], dt)


def _send(stream, arrays: dict) -> None:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    payload = buf.getvalue()
    stream.write(struct.pack("<Q", len(payload)) + payload)
    stream.flush()


def _receive(stream) -> dict | None:
    head = stream.read(8)
    if len(head) < 8:
        return None
    (size,) = struct.unpack("<Q", head)
    return dict(np.load(io.BytesIO(stream.read(size))))


class ClipRenderer:
    """``workers`` rendering processes of one MuJoCo task (``env.name`` in ``DRAWABLE``), started
    once (their imports and OpenGL set-up take seconds), each drawing its share of a round."""

    def __init__(self, env, *, size: int = 112, stride: int = 2, workers: int = 2):
        from envs.base import pose_size

        self.size, self.stride = size, stride
        init = {
            "model": np.frombuffer(model_bytes(env), np.uint8),
            "meta": np.array([size, stride, pose_size(env)], np.int64),
            "task": np.frombuffer(env.name.encode(), np.uint8),
            "dt": np.float64(env.dt),
        }
        env_vars = {**os.environ, "MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl"}
        self.procs = []
        for _ in range(workers):
            proc = subprocess.Popen(
                [sys.executable, "-m", "pail_jax.labelling.render"],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL,
                env=env_vars,
            )
            _send(proc.stdin, init)
            self.procs.append(proc)

    def strips(self, segments: list[np.ndarray]) -> list[tuple[bytes, int]]:
        """Each segment's valid observations ``[T_i, O]`` as ``(JPEG strip, frame count)``."""
        shares = [list(range(w, len(segments), len(self.procs))) for w in range(len(self.procs))]
        for proc, idx in zip(self.procs, shares, strict=True):
            _send(proc.stdin, {f"seg{j}": segments[i] for j, i in enumerate(idx)})
        out: list = [None] * len(segments)
        for proc, idx in zip(self.procs, shares, strict=True):
            got = _receive(proc.stdout)
            if got is None:
                raise RuntimeError(
                    "a clip-rendering process ended (is EGL there? Debian: libegl1 libegl-mesa0)"
                )
            for j, i in enumerate(idx):
                out[i] = (got[f"jpeg{j}"].tobytes(), int(got[f"frames{j}"]))
        return out

    def close(self) -> None:
        for proc in self.procs:
            proc.stdin.close()
            proc.wait(timeout=30)


def _worker() -> int:
    """A rendering process: the model first, then segments in and JPEG strips out, each an
    ``.npz`` with a length in front, on stdin and stdout (MuJoCo's own prints go to stderr)."""
    proto_out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    proto_in = sys.stdin.buffer
    import mujoco
    from PIL import Image

    init = _receive(proto_in)
    size, stride, stored = (int(x) for x in init["meta"])
    task = init["task"].tobytes().decode()
    dt = float(init["dt"])
    path = f"/tmp/pail-jax-render-{os.getpid()}.mjb"
    with open(path, "wb") as f:
        f.write(init["model"].tobytes())
    try:
        model = mujoco.MjModel.from_binary_path(path)
    finally:
        os.remove(path)
    model.vis.quality.offsamples = 0  # no multisampling: about 3x faster in software
    mj = mujoco.MjData(model)
    renderer = mujoco.Renderer(model, size, size)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    camera.trackbodyid = 1
    camera.distance = 4.5 if EXCLUDED.get(task) == 2 else 3.0  # ant and humanoid from further
    camera.elevation = -12.0
    camera.azimuth = 90.0  # from the side: the tasks move along +x
    off = (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION,
           mujoco.mjtRndFlag.mjRND_SKYBOX, mujoco.mjtRndFlag.mjRND_HAZE)  # fmt: skip
    while (request := _receive(proto_in)) is not None:
        result = {}
        for j in range(len(request)):
            frames = []
            segment = poses(task, request[f"seg{j}"], model, dt, stored)
            # the quadruped walks the way it faces (its start heading is random): the camera
            # keeps to its side, at its heading halfway through the segment
            if stored:
                camera.azimuth = 90.0 + heading_degrees(segment[len(segment) // 2, 3:7])
            for q in segment[::stride]:
                mj.qpos[:] = q
                mujoco.mj_kinematics(model, mj)  # poses, then what the tracking camera and
                mujoco.mj_comPos(model, mj)  # the lights follow (mj_forward's first steps)
                mujoco.mj_camlight(model, mj)
                renderer.update_scene(mj, camera=camera)
                for flag in off:
                    renderer.scene.flags[flag] = 0
                frames.append(renderer.render())
            buf = io.BytesIO()
            Image.fromarray(np.concatenate(frames, axis=1)).save(buf, format="JPEG", quality=80)
            result[f"jpeg{j}"] = np.frombuffer(buf.getvalue(), np.uint8)
            result[f"frames{j}"] = np.int64(len(frames))
        _send(proto_out, result)
    renderer.close()
    return 0


def model_bytes(env) -> bytes:
    """A MuJoCo task's ``mujoco.MjModel`` as MJB bytes (for ``ClipRenderer``)."""
    import mujoco

    model = env.mj_model
    buf = np.zeros(mujoco.mj_sizeModel(model), np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    return buf.tobytes()


if __name__ == "__main__":
    sys.exit(_worker())
