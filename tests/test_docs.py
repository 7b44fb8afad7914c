"""The README is for users: short, current, and it points at nothing a user does not have."""

import json
import pathlib
import subprocess

import pytest

from experiments import readme_tables

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_readme_results_block_is_generated_from_results():
    assert readme_tables.main(["--check", str(ROOT / "README.md")]) == 0
    assert readme_tables.main(["--check", str(ROOT / "docs" / "tasks.md")]) == 0
    block = readme_tables.tables()
    assert "| PAIL |" in block and "results/hopper-H/" in block
    for (task, dataset), run in readme_tables.CANONICAL.items():  # a cell's run stands for it
        assert f"| {task}, {dataset} |" in block and f"results/{run}/" in block


def test_replace_block_needs_the_markers(tmp_path):
    text = f"a\n{readme_tables.BEGIN}\nold\n{readme_tables.END}\nb\n"
    new = readme_tables.replace_block(text, "new")
    assert new == f"a\n{readme_tables.BEGIN}\nnew\n{readme_tables.END}\nb\n"
    (tmp_path / "x.md").write_text("no markers")
    assert readme_tables.main(["--check", str(tmp_path / "x.md")]) == 2


def test_readme_is_short_and_no_file_points_outside_the_project():
    assert len((ROOT / "README.md").read_text().splitlines()) <= 200
    tracked = subprocess.run(
        ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    outside = "../" + "shared"
    hits = [
        f
        for f in tracked
        if f.endswith((".py", ".md", ".toml", ".txt", ".sh", "Makefile"))
        and outside in (ROOT / f).read_text(errors="ignore")
    ]
    assert hits == []


def test_readme_example_traces():
    """The README's Python example, traced (``jax.eval_shape``) instead of run: its names and
    calls are those of the library."""
    text = (ROOT / "README.md").read_text()
    code = text.split("```python\n", 1)[1].split("```", 1)[0]
    call = "jax.jit(jax.vmap(trainer.train))(keys)"
    assert call in code
    code = code.replace(call, "jax.eval_shape(jax.vmap(trainer.train), keys)")
    code = "\n".join(line for line in code.splitlines() if not line.startswith("print("))
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    assert scope["metrics"]["eval/arrival_rate"].shape == (5, scope["cfg"].n_chunks)


def test_a_methods_wall_time_sums_its_own_chunks_over_invocations(tmp_path):
    """``wall_s`` counts from each invocation's start across the methods it ran in turn."""
    rows = [
        (1, "pail", 10.0),
        (1, "pail", 30.0),
        (1, "mce_irl", 45.0),
        (1, "mce_irl", 70.0),
        (2, "mce_irl", 20.0),  # resumed: the rest of mce_irl
    ]
    lines = [json.dumps({"invocation": i, "method": m, "wall_s": w}) for i, m, w in rows]
    (tmp_path / "timing.jsonl").write_text("\n".join(lines) + "\n")
    assert readme_tables.method_wall_s(tmp_path, "pail") == 30.0
    assert readme_tables.method_wall_s(tmp_path, "mce_irl") == 40.0 + 20.0
    assert readme_tables.method_wall_s(tmp_path, "sac") == 0.0


def test_speed_tables_take_each_devices_newest_run(tmp_path):
    """The README's speed block: per device the newest ``experiments.bench`` run with all
    four variants (a lever's, an eval-points or a non-default ``XLA_FLAGS`` row is not a
    variant's), brax's SAC from the last row of that device and date; compile rows from the newest
    ``bench_compile`` invocation."""
    gpu, cpu = "gpu:NVIDIA H100 80GB HBM3, 16 cpus, jax 0.11.2", "cpu:cpu, 2 cpus, jax 0.10.2"

    def run(hardware, date, command, per_s, seeds=(1,)):
        rows = [{"task": "hopper", "hardware": hardware, "date": date, "command": command,
                 "variant": v, "seeds": s, "iterations_per_chunk": 500,
                 "env_steps_per_s_per_seed": per_s + i}
                for s in seeds for i, v in enumerate(readme_tables.BENCH_VARIANTS)]  # fmt: skip
        return rows

    rows = run(gpu, "2026-12-13", "old", 100.0) + run(gpu, "2026-12-14", "new", 200.0, (1, 5))
    rows += [rows[-1] | {"lever": "presample_batches", "env_steps_per_s_per_seed": 9e9}]
    # a newer full run under other XLA flags (``xla_flags`` is in every row) is a lever's too
    rows += [r | {"xla_flags": "--xla_gpu_enable_command_buffer="}
             for r in run(gpu, "2026-12-15", "flags", 7e9)]  # fmt: skip
    rows += run(cpu, "2026-12-13", "c", 10.0)
    brax = {"task": "hopper", "hardware": cpu, "date": "2026-12-13", "command": "b",
            "variant": "brax_sac", "seeds": 1, "env_steps_per_s_per_seed": 50.0}  # fmt: skip
    rows += [brax, brax | {"env_steps_per_s_per_seed": 60.0}]
    # a later day's brax row (a run of its own) is not that day's reference for the CPU row
    rows += [brax | {"date": "2026-12-18", "command": "b2", "env_steps_per_s_per_seed": 70.0}]
    (tmp_path / "hopper.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    lines = readme_tables.speed_table(tmp_path).splitlines()
    assert (
        lines[2] == "| NVIDIA H100 80GB HBM3 (2026-12-14) | 1 | 200 | 201 | 202 | 203 | - | 500 |"
    )
    assert lines[3].startswith("| NVIDIA H100 80GB HBM3 (2026-12-14) | 5 | 200 |")
    assert lines[4] == "| 2-core CPU (2026-12-13) | 1 | 10 | 11 | 12 | 13 | 60 | 500 |"
    assert len(lines) == 5 and "9,000" not in "".join(lines) and "7,000" not in "".join(lines)

    stage = {"trace_s": 1.0, "lower_s": 0.5, "compile_s": 10.0}
    row = {"hardware": cpu, "task": "hopper", "method": "pail", "seeds": 5, "date": "d",
           "init": stage, "chunk": stage, "total_s": 30.0}  # fmt: skip
    old = [row | {"mode": m, "started": "t0"} for m in ("none", "cold", "warm")]
    new = [row | {"mode": m, "started": "t1", "total_s": 20.0} for m in ("cold", "warm")]
    # a newer invocation with a lever traced (``--levers``) is not the preset's compile time
    lever = [r | {"started": "t2", "total_s": 99.0, "levers": ["carried_metrics=false"]}
             for r in new]  # fmt: skip
    rows = old + new + lever
    (tmp_path / "compile.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    lines = readme_tables.compile_table(tmp_path).splitlines()
    assert lines[2:] == [
        f"| 2-core CPU (d) | hopper pail, 5 seeds | {m} | 3.0 | 20.0 | 20.0 |"
        for m in ("cold", "warm")
    ]


def test_brax_table_takes_one_process_runs_that_trained_alone(tmp_path):
    """Goal 2's block: our SAC (and PAIL) against brax's SAC from one ``--no-eval`` run that
    timed both, the newest per device and ``--set``; HLO-dump flags are allowed, other flags,
    evaluation and lever rows are not."""
    gpu = "gpu:NVIDIA H200, 16 cpus, jax 0.11.2"

    def run(date, command, per_s, variants=("sac", "full", "brax_sac"), **extra):
        return [{"task": "hopper", "hardware": gpu, "date": date, "command": command,
                 "variant": v, "seeds": 1, "evaluation": "none", "xla_flags": "",
                 "env_steps_per_s_per_seed": per_s[i]} | extra
                for i, v in enumerate(variants)]  # fmt: skip

    rows = run("2026-12-20", "old", (1.0, 1.0, 1.0))
    rows += run("2026-12-22", "dump", (500.0, 300.0, 1000.0), xla_flags="--xla_dump_to=/tmp/d")
    vmap = ["critic_vmap=true"]
    rows += run("2026-12-24", "set", (1100.0, 1000.0), ("sac", "brax_sac"), set=vmap)
    rows += run("2026-12-25", "flags", (9e9, 9e9, 1.0), xla_flags="--xla_gpu_enable_command=")
    rows += run("2026-12-25", "eval", (8e9, 8e9, 1.0), evaluation="chunk")
    rows += [r | {"lever": "x"} for r in run("2026-12-25", "lever", (7e9, 7e9, 1.0))]
    rows += run("2026-12-25", "no brax", (6e9, 6e9), ("sac", "full"))
    (tmp_path / "hopper_gpu.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    lines = readme_tables.brax_table(tmp_path).splitlines()
    assert lines[2:] == [
        "| NVIDIA H200 (2026-12-22) | preset | 500 | 300 | 1,000 | 0.50 | 0.30 |",
        "| NVIDIA H200 (2026-12-24) | `critic_vmap=true` | 1,100 | - | 1,000 | 1.10 | - |",
    ]


def test_dataset_table_rows_come_from_the_cards(tmp_path):
    import json

    card = {"pool": 28, "candidates_in_bin": 28, "demo_avg_first10": 0.584}
    card["demo_best_first10"] = 0.8
    (tmp_path / "humanoid_M.json").write_text(json.dumps(card))
    (tmp_path / "ant_L.json").write_text(json.dumps({**card, "pool": 0}))  # an empty bin: no row
    rows = readme_tables.dataset_table(tmp_path).splitlines()
    assert rows[2:] == ["| humanoid M | 28 (pool 28) | 0.58 | 0.80 | 0.59 / 0.82 |"]


def test_a_controlled_pair_can_be_two_lane_groups_of_one_sweep(tmp_path):
    """A traced change as lanes of one program: each side ``sweeps/<run>:<field>=<value>``, its
    number the mean ± std over its seeds of each seed's mean of the last 3 evaluations; a pair
    from two folders or fields, a change other than the swept field, a value without its lanes,
    other seeds or one value twice are refused."""
    from experiments.locomotion_report import normalisation

    lo, hi = normalisation("hopper")
    final = [
        {"lane": n, "pref_discount": v, "seed": seed, "eval/return_last3": lo + r * (hi - lo)}
        for n, (v, seed, r) in enumerate(
            [(1.0, 0, 0.8), (1.0, 1, 0.6), (0.99, 0, 0.9), (0.99, 1, 0.7), (0.9, 0, 0.5)]
        )
    ]
    summary = {"task": "hopper", "dataset": "M", "field": "pref_discount", "final": final,
               "hardware": "gpu:NVIDIA H200, 16 cpus, jax 0.11.2", "date": "d"}  # fmt: skip
    (tmp_path / "sweeps" / "w").mkdir(parents=True)
    (tmp_path / "sweeps" / "w" / "summary.json").write_text(json.dumps(summary))
    pair = lambda a, b, changed=("pref_discount",): readme_tables.controlled_table(
        tmp_path, [("Eq. 5's discount", changed, f"sweeps/w:{a}", f"sweeps/w:{b}")]
    )
    row = pair("pref_discount=1", "pref_discount=0.99").splitlines()[-1]
    assert row == (
        "| Eq. 5's discount | hopper M, 2 seeds: normalised return | 0.70 ± 0.10 | 0.80 ± 0.10 "
        "| [`sweeps/w`](results/sweeps/w/), `pref_discount` 1 and 0.99 as lanes of one program "
        "(NVIDIA H200, d) |"
    )
    for a, b, changed, why in [
        ("pref_discount=1", "beta=1", ("pref_discount",), "not two lane groups"),
        ("pref_discount=1", "pref_discount=0.99", ("beta",), "the change must be that field"),
        ("pref_discount=1", "pref_discount=0.5", ("pref_discount",), "0 lane groups at"),
        ("pref_discount=1", "pref_discount=0.9", ("pref_discount",), "not the same seeds"),
        ("pref_discount=1", "pref_discount=1.0", ("pref_discount",), "do not differ"),
        ("pref_discount", "pref_discount=1", ("pref_discount",), "a sweep's side is"),
    ]:
        with pytest.raises(ValueError, match=why):
            pair(a, b, changed)


def test_a_controlled_pair_is_one_change_on_the_same_seeds(tmp_path):
    def run(name, seeds=(0, 1), drop=None, demos=None, digest=None, **fields):
        config = {"n_disc_updates": 16, "obs_norm": False, "new_field": 1} | fields
        config.pop(drop, None)  # a field the earlier run did not record yet
        (tmp_path / name).mkdir()
        final = {"env_steps": [1, 1]}
        summary = {"task": "hopper", "dataset": "M", "seeds": list(seeds), "date": "d",
                   "hardware": "gpu:NVIDIA H200, 16 cpus, jax 0.11.2", "final": final,
                   "results": {"pail": {"final_normalised_return": [0.5, 0.1]}}}  # fmt: skip
        if demos is not None:  # the Demo (avg, best) its report saw
            summary["results"] |= {"demo_avg": demos[0], "demo_best": demos[1]}
        (tmp_path / name / "summary.json").write_text(json.dumps(summary))
        cfg = {"methods": {"pail": {"config": config, "hparams": {"teacher": {"skip": 0.0}}}}}
        if digest is not None:
            cfg["demos_sha256"] = digest
        (tmp_path / name / "run_config.json").write_text(json.dumps(cfg))

    run("a")
    run("b", n_disc_updates=8)
    run("old", drop="new_field", n_disc_updates=8)
    run("two", n_disc_updates=8, obs_norm=True)
    run("seeds", seeds=(0, 2), n_disc_updates=8)
    table = lambda before, after, changed=("n_disc_updates",): readme_tables.controlled_table(
        tmp_path, [("ratio", changed, before, after)]
    )
    row = table("a", "b").splitlines()[-1]
    assert "hopper M, 2 seeds: normalised return | 0.50 ± 0.10 | 0.50 ± 0.10 |" in row
    assert "(NVIDIA H200, d)" in row
    assert len(table("a", "old").splitlines()) == 3  # unknown to the config: not compared
    # a config field the older run lacks is compared at the value the older code ran with
    run("legacy", drop="obs_norm")  # obs_norm came in with its old behaviour, False
    run("old_bt", drop="bt_epoch_steps")
    run("new_bt", n_disc_updates=8, bt_epoch_steps="labelled")
    assert len(table("legacy", "b").splitlines()) == 3
    run("norm", n_disc_updates=8, obs_norm=True)
    with pytest.raises(ValueError, match="also differ in obs_norm"):
        table("legacy", "norm")
    # bt_epoch_steps's old behaviour was 'capacity': a difference, unless the row names it
    with pytest.raises(ValueError, match="also differ in bt_epoch_steps"):
        table("old_bt", "new_bt")
    same = {"bt_epoch_steps": "one step either way"}
    text = readme_tables.controlled_table(
        tmp_path, [("ratio", ("n_disc_updates",), "old_bt", "new_bt", same)]
    )
    assert "`bt_epoch_steps` 'capacity' → 'labelled' (old_bt → new_bt): one step either" in text
    with pytest.raises(ValueError, match="do not differ in bt_epoch_steps"):
        readme_tables.controlled_table(tmp_path, [("ratio", ("n_disc_updates",), "a", "b", same)])
    # float32 values stored by a newer run equal the old float; more evaluation points are named
    run("f32", n_disc_updates=8, alpha=0.20000000298023224, eval_points=5)
    run("f64", alpha=0.2)
    text = readme_tables.controlled_table(tmp_path, [("ratio", ("n_disc_updates",), "f64", "f32")])
    assert "`eval_points` 1 → 5 (f64 → f32)" in text
    for before, after, changed, why in [
        ("a", "two", ("n_disc_updates",), "also differ in obs_norm"),
        ("a", "seeds", ("n_disc_updates",), "not the same seeds"),
        ("a", "b", ("obs_norm",), "also differ in n_disc_updates"),
        ("a", "a", ("n_disc_updates",), "do not differ in n_disc_updates"),
    ]:
        with pytest.raises(ValueError, match=why):
            table(before, after, changed)
    # the pair trained on one build of the dataset: by the digests, else by the Demo they saw
    run("d1", demos=(0.61, 0.71))
    run("d2", demos=(0.70, 0.80), n_disc_updates=8)
    run("h1", digest="1" * 64)
    run("h2", digest="2" * 64, n_disc_updates=8)
    run("h3", digest="1" * 64, n_disc_updates=8, demos=(0.70, 0.80))
    for before, after in (("d1", "d2"), ("h1", "h2")):
        with pytest.raises(ValueError, match="not the same build of the dataset"):
            table(before, after)
    assert len(table("h1", "h3").splitlines()) == 3
    assert len(table("d1", "h3").splitlines()) == 3  # recorded two ways: not compared
