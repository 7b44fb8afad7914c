"""Task, dataset and teacher names, importable without jax (for the CLI's choices and quick
``--help``).

``envs`` builds the tasks named here; ``pail_jax.presets`` has each one's configuration.
"""

MUJOCO_TASKS = ("hopper", "walker2d", "halfcheetah", "ant", "humanoid")
DMC_TASKS = ("cheetah_run", "walker_walk", "quadruped_walk")
TASKS = ("gridworld", *MUJOCO_TASKS, *DMC_TASKS)
# The imperfect-demonstration datasets each task has (``experiments.make_demos``): low, medium
# and high demonstrator quality as Table 2; GridWorld and the DMC tasks have M only.
DATASETS: dict[str, tuple[str, ...]] = {
    "gridworld": ("M",),
    **{t: ("L", "M", "H") for t in MUJOCO_TASKS},
    **{t: ("M",) for t in DMC_TASKS},
}
# B-Pref's named scripted teachers (Lee et al. 2021b, Section 3.3; ``teacher.bpref_teacher``).
TEACHERS = ("oracle", "stoc", "mistake", "skip", "equal", "myopic")
