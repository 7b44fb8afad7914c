"""The command line: ``pail-jax run | experts | sweep | demos | config`` (tyro over the
dataclasses below).

Each subcommand is also a module (``python -m experiments.run`` takes the same flags as
``pail-jax run``). This module imports neither jax nor the simulators: the arguments are parsed
first and the command's module is imported after, so ``--help`` and a bad flag answer at once.
Every value is typed: a task, dataset or method outside the lists, or a number that does not
parse, is an error (exit 2) before anything compiles. Configuration fields, including the
teacher's (``teacher.mistake_prob``) and SSRR's stages' (``ssrr.n_snippets``), are set with
``--set FIELD=VALUE``, typed by the field (``pail_jax.config.apply_overrides``);
``pail-jax config --task T`` lists them with the preset's values.
"""

import dataclasses
import importlib
import inspect
import os
import sys
from collections.abc import Callable, Sequence
from typing import Annotated, Literal, TypeVar

import tyro
from tyro.constructors import PrimitiveConstructorSpec

from pail_jax.algorithms.methods import METHOD_SPECS
from pail_jax.tasks import DMC_TASKS, MUJOCO_TASKS, TASKS, TEACHERS

METHODS = tuple(METHOD_SPECS)
Task = Literal[TASKS]  # type: ignore[valid-type]
ExpertTask = Literal[(*MUJOCO_TASKS, *DMC_TASKS)]  # type: ignore[valid-type]
Method = Literal[METHODS]  # type: ignore[valid-type]
Dataset = Literal["L", "M", "H"]


def comma_list(item: Callable[[str], object], choices: Sequence[str] | None = None, what=""):
    """A tyro constructor for ``A,B,C`` (or ``A B C``): a tuple of ``item(x)``, each in
    ``choices`` when given; an unknown or unparsable entry is an error naming the valid ones."""

    def parse(args: list[str]) -> tuple:
        parts = [p for a in args for p in a.split(",") if p]
        if choices is not None:
            bad = [p for p in parts if p not in choices]
            if bad:
                raise ValueError(
                    f"unknown {what} {', '.join(bad)}; valid {what}s: {', '.join(choices)}"
                )
        return tuple(item(p) for p in parts)

    return PrimitiveConstructorSpec(
        nargs="*",
        metavar="{" + ",".join(choices) + "},..." if choices else "X,Y,...",
        instance_from_str=parse,
        is_instance=lambda x: isinstance(x, tuple),
        str_from_instance=lambda x: [",".join(map(str, x))],
    )


# ``--set a=1 --set b=2``: repeated, applied in order.
Overrides = Annotated[
    tuple[str, ...], tyro.conf.UseAppendAction, tyro.conf.arg(metavar="FIELD=VALUE")
]


@dataclasses.dataclass
class RunControl:
    """Start afresh or go on, when to checkpoint and stop, how to report (run, sweep, experts)."""

    resume: bool = False
    """continue the run in --out from its latest checkpoint (same arguments otherwise)"""
    overwrite: bool = False
    """move a run already in --out aside (to <out>.old-<date>-<time>) instead of refusing"""
    checkpoint_every: int = 1
    """chunks between checkpoints (one is also written after the last and on an early stop)"""
    max_wall: float | None = None
    """seconds: stop (checkpointed, exit 75) before a chunk that would end past this"""
    no_progress: bool = False
    """a line per chunk instead of the progress bar (a log cut short still shows progress)"""
    deterministic: bool = False
    """on a GPU, the same run from every fresh compile (XLA's --xla_gpu_deterministic_ops:
    no autotuning, deterministic kernels; 1.50x the chunk time at 5 seeds on one H200,
    2026-12-25); without it a fresh compile may pick other kernels and the run differs in its
    last bits, then beyond"""
    no_autotune: bool = False
    """on a GPU, XLA's --xla_gpu_autotune_level=0 alone: no autotuning, so a fresh compile
    picks the same kernels; two fresh compiles of hopper M repeated the run byte for byte at
    the same chunk time and 19 s less compile (one H200, 2026-12-25, results/gpu-repeat/), a
    measured repeat, not XLA's guarantee (that is --deterministic); but walker2d M's 10 lanes
    took 2.37x the chunk time with it on one H100 (bench/walker2d_gpu_flags.jsonl)"""

    def validate(self, keep: int = 1) -> None:
        """``ValueError`` (one sentence) for a checkpoint interval or ``keep`` (the command's
        ``--keep``) below 1 or a negative ``--max-wall``."""
        if self.checkpoint_every < 1:
            raise ValueError(f"--checkpoint-every must be at least 1, got {self.checkpoint_every}")
        if keep < 1:
            raise ValueError(f"--keep must be at least 1, got {keep}")
        if self.max_wall is not None and self.max_wall < 0:
            raise ValueError(f"--max-wall must be at least 0 seconds, got {self.max_wall}")


@dataclasses.dataclass
class RunArgs:
    """Train PAIL and its baselines on a task, all seeds of a method in one compiled program;
    writes results/<task>[-<dataset>]/. Exit 0 done, 2 bad input, 3 a non-finite loss, 4 rows
    missing for the summary, 75 stopped by --max-wall, 128+N after signal N (checkpointed:
    rerun with --resume)."""

    task: Task
    """the task"""
    dataset: Dataset = "M"
    """demonstration quality (GridWorld and the DMC tasks have M only)"""
    demos: str | None = None
    """a demonstration .npz instead of the dataset"""
    methods: Annotated[tuple[str, ...], comma_list(str, METHODS, "method")] = ()
    """methods, each its own program (default: pail,mce_irl on gridworld, else pail)"""
    seeds: int = 5
    """seeds 0..N-1, vmapped"""
    steps: int | None = None
    """env steps per seed (None: the preset's)"""
    queries: int | None = None
    """the preference-query budget, the preset's schedule scaled to it (the paper's Table 3:
    1400; None: the preset's, 60 on locomotion, 500 on GridWorld)"""
    out: str | None = None
    """results directory (None: results/<task> or results/<task>-<dataset>)"""
    keep: int = 3
    """checkpoints kept per method"""
    save_actors: bool = False
    """save every seed's actor after each chunk to <out>/actors/<method>/<env_steps>/"""
    save_rewards: bool = False
    """at the run's end, save each preference method's reward ensemble (every seed) to
    <out>/rewards/<method>/: what experiments.reward_correlation scores without the checkpoints
    (the paper's Table 4)"""
    replay_sample: int = 0
    """at the run's end, save this many uniformly drawn replay transitions a seed (obs, action,
    oracle reward) to <out>/replay/<method>.npz, for Table 4's "R.B." columns (0: none)"""
    set: Overrides = ()
    """FIELD=VALUE, e.g. beta=10, teacher.mistake_prob=0.1 or (SSRR) ssrr.n_snippets=1000
    (pail-jax config lists them)"""
    wandb: str | None = None
    """also log to this Weights & Biases project (needs the wandb package)"""
    teacher: Literal[TEACHERS] | None = None  # type: ignore[valid-type]
    """one of B-Pref's scripted teachers (thresholds relative to the demonstrations; None:
    the preset's oracle, or --set teacher.*)"""
    labeller: Literal["step", "oracle-host", "human"] = "step"
    """the scripted teacher in the step or on the host, or a person on the page (GridWorld)"""
    labels: str | None = None
    """answer every query from this labels.jsonl of an earlier run (rerun it without the person)"""
    port: int = 8765
    """--labeller human: the labelling page's port on 127.0.0.1 (0: any free one)"""
    solver: str | None = None
    """MJX solver caps ITER:LS, or 'model' (None: the task's)"""
    control: Annotated[RunControl, tyro.conf.OmitArgPrefixes] = dataclasses.field(
        default_factory=RunControl
    )
    """start, checkpoint, stop"""


@dataclasses.dataclass
class ExpertsArgs:
    """Train SAC experts on a locomotion task's true reward, saving policy snapshots for the
    demonstration datasets; writes experts/<task>/. Exit codes as run's."""

    task: ExpertTask
    """a locomotion task (GridWorld's demonstrations are scripted)"""
    steps: int | None = None
    """env steps (None: the preset's)"""
    seed: int = 0
    """the first seed"""
    seeds: int = 1
    """train seeds --seed .. --seed+N-1 together (vmapped); each in <out>/seed<s>/"""
    out: str | None = None
    """run directory (None: experts/<task>)"""
    chunk: int | None = None
    """iterations per chunk (one snapshot each)"""
    solver: str | None = None
    """MJX solver caps ITER:LS, or 'model'"""
    set: Overrides = ()
    """FIELD=VALUE: override a field of the expert preset, e.g. target_entropy_per_dim=-0.5"""
    control: Annotated[RunControl, tyro.conf.OmitArgPrefixes] = dataclasses.field(
        default_factory=RunControl
    )
    """start, checkpoint, stop"""


@dataclasses.dataclass
class SweepArgs:
    """Sweep one traced hyperparameter, the dataset, B-Pref's teachers and/or the methods that
    share a program, every value, dataset, teacher, method and seed vmapped in one program;
    writes results/sweeps/<task>-<method>-<field, teachers, methods or datasets>/
    (checkpointed like run: --resume, --max-wall).
    Exit 0 done, 2 bad input, 75 stopped by --max-wall, 128+N after signal N."""

    field: str | None = None
    """a traced Hyperparams field, e.g. beta, or a teacher parameter, e.g.
    teacher.mistake_prob (None: only --datasets and --seeds vary)"""
    values: Annotated[tuple[float, ...], comma_list(float)] = ()
    """the field's values, e.g. 3,10,30"""
    task: Task = "gridworld"
    method: Method = "pail"
    dataset: Dataset = "M"
    datasets: Annotated[tuple[str, ...], comma_list(str, ("L", "M", "H"), "dataset")] = ()
    """several datasets as lanes of the one program, e.g. L,M,H (each with every value and
    seed; empty: --dataset alone)"""
    teachers: Annotated[tuple[str, ...], comma_list(str, TEACHERS, "teacher")] = ()
    """B-Pref's scripted teachers as lanes, e.g. oracle,stoc,mistake,skip,equal,myopic (each
    with every dataset, value and seed; empty: the preset's teacher)"""
    methods: Annotated[tuple[str, ...], comma_list(str, METHODS, "method")] = ()
    """methods as lanes of one program, e.g. pail,mce_irl (MCE-IRL is a lane of PAIL's program
    at beta = inf without augmentation, its own run bit for bit; each with every dataset and
    seed; empty: --method alone)"""
    seeds: Annotated[tuple[int, ...], comma_list(int)] = ()
    """one seed per value, or without --field the seeds (empty: 0 for each value, or 0)"""
    queries: int | None = None
    """the preference-query budget, the preset's schedule scaled to it (the paper's Table 3:
    1400; None: the preset's, 60 on locomotion, 500 on GridWorld)"""
    set: Overrides = ()
    """FIELD=VALUE: override a config or hyperparameter field"""
    out: str | None = None
    """results directory (None: results/sweeps/<task>-<method>-<field, teachers or
    datasets>)"""
    cell_dirs: str | None = None
    """lanes of datasets and seeds alone: also write each dataset's lanes, at the end, as
    experiments.run writes a run, into this folder ({dataset} replaced by the dataset's
    name), e.g. results/table2/hopper-{dataset}/pail"""
    keep: int = 3
    """checkpoints kept"""
    control: Annotated[RunControl, tyro.conf.OmitArgPrefixes] = dataclasses.field(
        default_factory=RunControl
    )
    """start, checkpoint, stop"""


@dataclasses.dataclass
class DemosArgs:
    """Build a task's L/M/H demonstration datasets (GridWorld: scripted; the others: from
    expert snapshots); writes experiments/data/<task>_<dataset>.npz and their cards."""

    task: Task
    seed: int = 0
    experts: str | None = None
    """expert run directory (None: the shipped snapshots, else experts/<task>)"""
    episodes: int | None = None
    """episodes per snapshot (None: 16, or the cards' count for shipped snapshots)"""
    pool: int = 30
    """trajectories kept per dataset"""
    solver: str | None = None
    """MJX solver caps ITER:LS, or 'model'"""
    ship_every: int | None = None
    """ship every K-th snapshot of --experts to experiments/data/experts/<task>, build from it"""


@dataclasses.dataclass
class ConfigArgs:
    """Print the configuration a run would use: every TrainConfig, Hyperparams and teacher
    field (and SSRR's stages 2-4 for --method ssrr), with the preset's value and type, after
    --set."""

    task: Task
    method: Method = "pail"
    dataset: Dataset = "M"
    queries: int | None = None
    """the preference-query budget, the preset's schedule scaled to it (the paper's Table 3:
    1400; None: the preset's, 60 on locomotion, 500 on GridWorld)"""
    set: Overrides = ()
    """FIELD=VALUE overrides, as run takes them"""


TABLE_METHODS = ("pail", "mce_irl", "pebble", "bc_pebble", "sail_sac", "ailp")
# The paper's Table 10, asked for by name: SSRR (AIRL, then SAC on its learned reward) on the
# MuJoCo cells.
TABLE_EXTRA_METHODS = ("ssrr",)
TABLE_ALL_METHODS = TABLE_METHODS + TABLE_EXTRA_METHODS
# The paper's Table 3 (1 400 queries): the methods that ask preference queries.
QUERY_METHODS = ("pail", "pebble", "bc_pebble", "ailp")
# Table 2's 18 cells, ``<task>-<dataset>``: the MuJoCo tasks x L/M/H, the DMC tasks x M.
TABLE_CELLS = (
    *(f"{t}-{d}" for t in MUJOCO_TASKS for d in ("L", "M", "H")),
    *(f"{t}-M" for t in DMC_TASKS),
)


@dataclasses.dataclass
class TableArgs:
    """Run Table 2's missing runs (one per cell and method, 5 seeds each; PEBBLE one per task)
    and resume those cut off, into results/table2/, then regenerate the README's tables; or,
    with --status, say what is done and what is left with the device time it needs. Exit 0
    done, 75 stopped by --max-wall (rerun to go on), else the failing run's status."""

    status: bool = False
    """print what is done and what is left (with its estimated device time), run nothing"""
    cells: Annotated[tuple[str, ...], comma_list(str, TABLE_CELLS, "cell")] = ()
    """cells <task>-<dataset> (default: all 18)"""
    methods: Annotated[tuple[str, ...], comma_list(str, TABLE_ALL_METHODS, "method")] = ()
    """methods (default: Table 2's six; ssrr, the paper's Table 10, runs on the MuJoCo cells
    when named)"""
    seeds: int = 5
    """seeds per run"""
    max_wall: float | None = None
    """seconds for the whole call: the run in flight stops checkpointed (exit 75) before it
    would pass them"""
    out: str = "results/table2"
    """where the runs go: <out>/<task>-<dataset>/<method>/ (PEBBLE: <out>/<task>/pebble/)"""
    readme: str | None = "README.md"
    """the file whose results block is regenerated after a run finishes (None: none)"""
    queries: int | None = None
    """another preference-query budget (the paper's Table 3: 1400), each preset's schedule
    scaled to it: the methods that ask queries (pail, pebble, bc_pebble, ailp), into
    <out>-queries<N>/ (for the default --out), the README's runs and tables left alone"""
    deterministic: bool = False
    """every run with --deterministic (on a GPU the same run from every fresh compile)"""
    no_autotune: bool = False
    """every run with --no-autotune (GPU: no autotuning; repeated a run, up to 2.37x slower)"""
    datasets_as_lanes: bool = False
    """run a task's missing cells of one method whose presets agree (walker2d L, M and H) as
    lanes of one program, an experiments.sweep into <out>/<task>-<datasets>/<method>/ that
    writes each cell's run in its own folder at the end; MCE-IRL's cells join PAIL's where
    both are missing (<out>/<task>-<datasets>/pail+mce_irl/)"""
    max_lanes: int | None = None
    """with --datasets-as-lanes: split a program of more lanes (runs x seeds) than this into
    several, so that each fits a machine's time (none: no limit; a sweep begun goes on whole)"""


@dataclasses.dataclass
class AblationsArgs:
    """Run the paper's Figure 5 (ablations and sensitivities of PAIL on walker2d M, 5 seeds
    each: without reweighting and without augmentation, beta, the number of queries and of
    initial demonstrations) into results/ablations/<task>-<dataset>/, resuming what was cut
    off, then draw fig5.png and table.md from what has finished; or, with --status, say what is
    done and left. Exit 0 done, 75 stopped by --max-wall (rerun to go on), else the failing
    run's status."""

    status: bool = False
    """print each study's state, run nothing"""
    report: bool = False
    """only draw fig5.png and table.md from the finished studies"""
    task: Task = "walker2d"
    dataset: Dataset = "M"
    seeds: int = 5
    """seeds per study (0..N-1)"""
    max_wall: float | None = None
    """seconds for the whole call: the study in flight stops checkpointed (exit 75) before it
    would pass them"""
    out: str | None = None
    """where the studies go (None: results/ablations/<task>-<dataset>)"""
    deterministic: bool = False
    """every study with --deterministic (on a GPU the same run from every fresh compile)"""
    no_autotune: bool = False
    """every study with --no-autotune (GPU: no autotuning; repeated a run, to 2.37x slower)"""


# subcommand -> (arguments, the module whose ``execute(args, argv)`` runs it)
COMMANDS: dict[str, tuple[type, str]] = {
    "run": (RunArgs, "experiments.run"),
    "experts": (ExpertsArgs, "experiments.experts"),
    "sweep": (SweepArgs, "experiments.sweep"),
    "demos": (DemosArgs, "experiments.make_demos"),
    "config": (ConfigArgs, "experiments.show_config"),
    "table": (TableArgs, "experiments.table"),
    "ablations": (AblationsArgs, "experiments.ablations"),
}
_TYRO_CONFIG = (tyro.conf.FlagCreatePairsOff,)
A = TypeVar("A")


def parse(cls: type[A], argv: Sequence[str] | None, prog: str) -> A:
    """``argv`` (default ``sys.argv[1:]``) parsed into ``cls``; a bad value raises
    ``SystemExit(2)`` after printing why, ``--help`` raises ``SystemExit(0)``."""
    return tyro.cli(
        cls,
        args=list(sys.argv[1:] if argv is None else argv),
        prog=prog,
        description=inspect.cleandoc(cls.__doc__ or ""),
        config=_TYRO_CONFIG,
    )


def compile_cache(environ: dict[str, str] | None = None) -> str:
    """Turn on jax's persistent compilation cache for a command, before jax is imported: a run
    of shapes compiled before then loads its programs instead of compiling them
    (``python -m experiments.bench_compile`` times both). The folder is
    ``$JAX_COMPILATION_CACHE_DIR`` where set (set it empty for no cache), else
    ``$XDG_CACHE_HOME/pail-jax/xla`` (default ``~/.cache/pail-jax/xla``; it grows with every
    new shape, and can be deleted at any time). Returns the folder (empty: no cache).
    ``environ`` defaults to ``os.environ``."""
    env = os.environ if environ is None else environ
    if "JAX_COMPILATION_CACHE_DIR" in env:
        return env["JAX_COMPILATION_CACHE_DIR"]
    home = env.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    env["JAX_COMPILATION_CACHE_DIR"] = folder = os.path.join(home, "pail-jax", "xla")
    if environ is None and "jax" in sys.modules:  # python -m experiments.run: jax read its
        sys.modules["jax"].config.update("jax_compilation_cache_dir", folder)  # env at import
    return folder


DETERMINISTIC_FLAG = "--xla_gpu_deterministic_ops=true"
NO_AUTOTUNE_FLAG = "--xla_gpu_autotune_level=0"
# a command's option (its field) -> the XLA flag it adds before jax starts a backend
XLA_OPTIONS = {"deterministic": DETERMINISTIC_FLAG, "no_autotune": NO_AUTOTUNE_FLAG}


def xla_flag(flag: str, environ: dict[str, str] | None = None) -> str:
    """``--deterministic`` or ``--no-autotune``: add ``flag`` (``XLA_OPTIONS``' value) to
    ``XLA_FLAGS`` before jax starts a backend (it reads them then). On a GPU a fresh compile
    autotunes its kernels again and may pick others, so two processes of one command differ
    unless their programs come from one compilation cache; with either flag they agreed
    (``results/gpu-repeat/``). On the CPU neither changes anything. Returns the flags;
    ``ValueError`` (one sentence) where a backend has started without it (``environ`` defaults
    to ``os.environ``)."""
    env = os.environ if environ is None else environ
    flags = env.get("XLA_FLAGS", "")
    if flag in flags.split():
        return flags
    if environ is None and "jax" in sys.modules:
        from jax._src import xla_bridge

        if xla_bridge.backends_are_initialized():
            option = next(k for k, v in XLA_OPTIONS.items() if v == flag).replace("_", "-")
            raise ValueError(
                f"--{option} must come before jax starts its backend: set "
                f"XLA_FLAGS={flag} in the environment instead"
            )
    env["XLA_FLAGS"] = f"{flags} {flag}".strip()
    return env["XLA_FLAGS"]


def xla_options_argv(args: object) -> list[str]:
    """The ``--deterministic`` / ``--no-autotune`` options set on ``args`` (a table's or an
    ablations' arguments), as the command line of each run they start."""
    return [f"--{k.replace('_', '-')}" for k in XLA_OPTIONS if getattr(args, k, False)]


def _setup(args: object) -> int | None:
    """What every command does before it runs: the compilation cache, and ``--deterministic``
    and ``--no-autotune`` (``RunControl``'s or the command's own); 2 where one is refused."""
    compile_cache()
    control = getattr(args, "control", args)
    for field, flag in XLA_OPTIONS.items():
        if getattr(control, field, False):
            try:
                xla_flag(flag)
            except ValueError as e:
                print(f"error: {e}", file=sys.stderr)
                return 2
    return None


def module_main(name: str, argv: Sequence[str] | None, execute: Callable[..., int]) -> int:
    """A command module's ``main``: parse ``argv`` as ``pail-jax <name>`` does, then
    ``execute(args, argv)``; returns the exit status (2 for arguments that do not parse)."""
    cls, module = COMMANDS[name]
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = parse(cls, argv, f"python -m {module}")
    except SystemExit as e:
        return int(e.code or 0)
    if (refused := _setup(args)) is not None:
        return refused
    return execute(args, argv)


def main(argv: Sequence[str] | None = None) -> int:
    """``pail-jax <command> ...``: the ``[project.scripts]`` entry point."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in COMMANDS:
        try:  # the top-level help, or the error for an unknown command
            tyro.extras.subcommand_cli_from_dict(
                {name: cls for name, (cls, _) in COMMANDS.items()},
                args=argv,
                prog="pail-jax",
                description="PAIL and its baselines in JAX: " + ", ".join(COMMANDS),
                config=_TYRO_CONFIG,
            )
        except SystemExit as e:
            return int(e.code or 0)
        return 2
    name, rest = argv[0], argv[1:]
    cls, module = COMMANDS[name]
    try:
        args = parse(cls, rest, f"pail-jax {name}")
    except SystemExit as e:
        return int(e.code or 0)
    if (refused := _setup(args)) is not None:
        return refused
    return importlib.import_module(module).execute(args, rest)


if __name__ == "__main__":
    sys.exit(main())
