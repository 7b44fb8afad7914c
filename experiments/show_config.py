"""``pail-jax config --task hopper [--method pail] [--dataset M] [--set F=V ...]``: every field
``--set`` takes, with the value the preset gives it (after the overrides) and its type.

The per-task defaults live in ``pail_jax.presets``, so a run's defaults depend on the task,
method and dataset; this prints them for one choice, in three groups: ``TrainConfig`` (static:
a change recompiles), ``Hyperparams`` (traced: ``pail-jax sweep`` vmaps them) and the teacher's
parameters (``teacher.<field>``); for ``--method ssrr`` also SSRR's stages 2-4
(``ssrr.<field>``, ``pail_jax.ssrr.SSRRConfig``).
"""

import dataclasses
import sys

from pail_jax.cli import ConfigArgs, module_main
from pail_jax.config import apply_overrides, apply_section_overrides, check_grad_penalty_scale
from pail_jax.presets import preset
from pail_jax.ssrr import SSRRConfig


def _rows(obj, prefix: str = "") -> list[tuple[str, str, str]]:
    rows = []
    for f in dataclasses.fields(obj):
        if f.name == "teacher":
            continue
        value = getattr(obj, f.name)
        value = float(value) if hasattr(value, "dtype") else value
        kind = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
        rows.append((prefix + f.name, repr(value), kind))
    return rows


def execute(args: ConfigArgs, argv: list[str]) -> int:
    """Print the configuration ``args`` names; 2 for an override that does not apply."""
    try:
        scfg, overrides = apply_section_overrides(SSRRConfig(), "ssrr", list(args.set))
        if scfg != SSRRConfig() and args.method != "ssrr":
            raise ValueError("--set ssrr.<field> sets SSRR's stages 2-4: give --method ssrr")
        base = preset(args.task, args.method, args.dataset, args.queries)
        cfg, hp = apply_overrides(*base, overrides)
        cfg.validate()
        hp.validate()
        check_grad_penalty_scale(cfg, [hp.disc_grad_penalty_scale])
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    groups = {
        "TrainConfig (static)": _rows(cfg),
        "Hyperparams (traced)": _rows(hp),
        "teacher": _rows(hp.teacher, "teacher."),
    }
    if args.method == "ssrr":
        groups["ssrr (stages 2-4, pail_jax.ssrr.SSRRConfig)"] = _rows(scfg, "ssrr.")
    width = max(len(name) for rows in groups.values() for name, _, _ in rows)
    print(f"# {args.task} {args.method} {args.dataset}" + "".join(f" --set {s}" for s in args.set))
    for title, rows in groups.items():
        print(f"\n{title}")
        for name, value, kind in rows:
            print(f"  {name:<{width}}  {value}  ({kind})")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m experiments.show_config``: the flags of ``pail-jax config``."""
    return module_main("config", argv, execute)


if __name__ == "__main__":
    sys.exit(main())
