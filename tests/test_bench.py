"""The benchmark's bookkeeping (no compile): variant configs and the phase split."""

import pytest

from experiments.bench import phase_split, variant_config, warm_chunks
from pail_jax.presets import locomotion_preset


@pytest.mark.parametrize("variant", ["env", "sac", "disc", "full"])
def test_variant_config_is_valid_and_warms_up_before_timing(variant):
    preset, _ = locomotion_preset("hopper", "pail", "M")
    cfg = variant_config(preset, variant, iterations=100, chunks=2)
    cfg.validate()
    method = {"env": "sac", "sac": "sac", "disc": "mce_irl", "full": "pail"}[variant]
    assert cfg.method == method
    assert (cfg.n_policy_updates == 0) == (variant == "env")
    assert cfg.n_disc_updates == preset.n_disc_updates
    # one augmentation per chunk; warm-up (5000 steps = 157 iterations) fills 2 chunks of 100
    assert cfg.aug_every_env_steps == cfg.n_envs * 100
    assert warm_chunks(cfg) == 2
    assert cfg.warmup_env_steps <= warm_chunks(cfg) * cfg.n_envs * 100
    assert cfg.n_iterations == 100 * (2 + 2 + 1)
    assert cfg.eval_points == 1  # as every row before --eval-points, whatever the preset's
    assert preset.eval_points == 5  # every 2e4 env steps of the 1e5-step chunk
    assert variant_config(preset, variant, 100, 2, eval_points=0).eval_points == 0


def test_phase_split_differences_and_amortised_reward_model():
    preset, _ = locomotion_preset("hopper", "pail", "M")
    steps = 3200
    rows = {
        v: {"seeds": 5, "env_steps_per_chunk": steps, "steady_s_per_chunk": t}
        for v, t in {"env": 1.0, "sac": 3.0, "disc": 7.0, "full": 9.0}.items()
    }
    split = phase_split(rows, preset)
    per = 1e5 / steps
    s = split["s_per_1e5_env_steps"]
    assert s["env"] == pytest.approx(1.0 * per, abs=1e-3)
    assert s["sac"] == pytest.approx(2.0 * per, abs=1e-3)
    assert s["disc"] == pytest.approx(4.0 * per, abs=1e-3)
    # 2 s per round, one round per 1e5 env steps in the preset
    assert s["reward_model_round_s"] == pytest.approx(2.0)
    assert s["reward_model"] == pytest.approx(2.0)
    total = 7.0 * per + 2.0
    assert split["preset_env_steps_per_s_per_seed"] == pytest.approx(1e5 / total, abs=0.1)
    assert split["preset_env_steps_per_s_total"] == pytest.approx(5e5 / total, abs=0.5)
    assert sum(split["fraction"].values()) == pytest.approx(1.0, abs=2e-3)
    assert split["not_measured"] == [] and split["within_noise"] == []
    # the full variant timed faster than the discriminator's: the round is not resolved
    rows["full"]["steady_s_per_chunk"] = 6.9
    assert phase_split(rows, preset)["within_noise"] == ["reward_model"]


def test_time_trainer_reports_each_timed_chunk(monkeypatch):
    """``time_trainer`` times the chunks after the warm-up one by one (``chunk_s``, whose spread
    is the timing's noise) and reports their mean; nothing compiles here."""
    import types

    import jax.numpy as jnp

    from experiments import bench
    from tests.conftest import tiny_config

    cfg = tiny_config()
    calls = []

    def fake_fns(trainer, **lanes):
        def chunk(state, c):
            calls.append(int(c))
            return state, jnp.float32(c)

        return (lambda keys, hp: jnp.zeros(len(keys))), chunk

    monkeypatch.setattr(bench, "compile_fns", fake_fns)
    row = bench.time_trainer(types.SimpleNamespace(config=cfg, default_hparams=None), 2, 3)
    start = warm_chunks(cfg)
    assert calls[-3:] == [start, start + 1, start + 2]  # the timed chunks follow the warm-up
    assert len(row["chunk_s"]) == 3 and row["seeds"] == row["lanes"] == 2
    assert row["steady_s_per_chunk"] == pytest.approx(sum(row["chunk_s"]) / 3, abs=1e-3)


def test_phase_split_without_the_disc_row_leaves_the_reward_model_out_and_says_so():
    # the census's env,sac,full: full - disc is the reward model's round, disc is not there
    preset, _ = locomotion_preset("hopper", "pail", "M")
    rows = {
        v: {"seeds": 1, "env_steps_per_chunk": 3200, "steady_s_per_chunk": t}
        for v, t in {"env": 1.0, "sac": 3.0, "full": 9.0}.items()
    }
    split = phase_split(rows, preset)
    assert set(split["s_per_1e5_env_steps"]) == {"env", "sac"}
    assert split["not_measured"] == ["disc", "reward_model"]
    assert split["preset_env_steps_per_s_per_seed"] == pytest.approx(3200 / 3.0, abs=0.1)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--task", "gridworld", "--set", "colour=red"], "unknown field 'colour'"),
        # a lever's row is the full variant with it: without full it has no row to compare with
        (
            ["--task", "gridworld", "--variants", "sac", "--levers", "critic_vmap"],
            "include full in --variants",
        ),
        # brax's reference is one seed beside our sac row at one seed (2026-12-25 ran neither)
        (["--task", "hopper", "--variants", "sac", "--seeds", "5", "--brax"], "1 in --seeds"),
        (["--task", "hopper", "--variants", "full", "--brax"], "include sac in --variants"),
    ],
)
def test_bench_refuses_bad_arguments_before_compiling(argv, message, capsys):
    from experiments import bench

    assert bench.main(argv) == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--task", "chess"], "unknown task 'chess'"),
        (["--modes", "cold,hot"], "unknown modes ['hot']"),
        (["--seeds", "0"], "--seeds must be >= 1"),
        (["--levers", "beta"], "'beta' is not a switch of TrainConfig"),
        (["--levers", "carried_metrics=true"], "is on in the code"),
    ],
)
def test_compile_bench_refuses_bad_arguments_before_compiling(argv, message, capsys):
    from experiments import bench_compile

    assert bench_compile.main(argv) == 2
    assert message in capsys.readouterr().err


def test_parse_lever_sets_a_switch_and_refuses_the_rest():
    from experiments.bench import parse_lever

    preset = locomotion_preset("hopper", "pail", "M")[0]
    assert preset.scan_updates and not preset.presample_batches
    assert parse_lever("presample_batches", preset) == {"presample_batches": True}
    assert parse_lever("scan_updates=false", preset) == {"scan_updates": False}
    for bad, message in [
        ("beta", "not a switch"),
        ("scan_updates=maybe", "true or false"),
        ("scan_updates=true", "the preset's own setting"),
    ]:
        with pytest.raises(ValueError, match=message):
            parse_lever(bad, preset)


def test_a_code_lever_is_off_only_inside_its_context():
    from experiments.bench import code_lever_off, parse_code_lever
    from pail_jax.buffers.trajectory import searchsorted_method

    assert parse_code_lever("compare_all_lookup=false") == "compare_all_lookup"
    assert parse_code_lever("presample_batches") is None  # TrainConfig's, parse_lever's
    with pytest.raises(ValueError, match="on in the code"):
        parse_code_lever("compare_all_lookup")
    assert searchsorted_method(19, 5000) == "compare_all"
    with code_lever_off("compare_all_lookup"):
        assert searchsorted_method(19, 5000) == "scan"  # the binary search, as before
    assert searchsorted_method(19, 5000) == "compare_all"
    from pail_jax.algorithms import phases

    assert parse_code_lever("carried_metrics=false") == "carried_metrics"
    with code_lever_off("carried_metrics"):
        assert phases.CARRY_LAST_METRICS is False  # every update's metrics stacked, as before
    assert phases.CARRY_LAST_METRICS is True
    # a+b: several levers as one row, the config's switches merged, the code's all off inside
    from experiments.bench import lever_change

    preset = locomotion_preset("hopper", "pail", "M")[0]
    both = "disc_one_pass+critic_vmap+carried_metrics=false+compare_all_lookup=false"
    change, code = lever_change(both, preset)
    assert change == {"disc_one_pass": True, "critic_vmap": True}
    assert code == ("carried_metrics", "compare_all_lookup")
    with code_lever_off(code):
        assert phases.CARRY_LAST_METRICS is False and searchsorted_method(19, 5000) == "scan"
    assert phases.CARRY_LAST_METRICS is True and searchsorted_method(19, 5000) == "compare_all"
    assert lever_change("presample_batches", preset) == ({"presample_batches": True}, ())
    for bad, message in [("critic_vmap+critic_vmap=true", "twice"), ("critic_vmap+beta", "not a")]:
        with pytest.raises(ValueError, match=message):
            lever_change(bad, preset)


HLO = """HloModule m

%ib (p: (s32[], f32[8])) -> (s32[], f32[8]) {
  %p = (s32[], f32[8]{0}) parameter(0)
  %i = s32[] get-tuple-element(%p), index=0
  %x = f32[8]{0} get-tuple-element(%p), index=1
  %f = f32[8]{0} fusion(%x), kind=kLoop, calls=%fused
  %c = f32[8]{0} copy(%f)
  ROOT %t = (s32[], f32[8]{0}) tuple(%i, %c)
}

%ic (p: (s32[], f32[8])) -> pred[] {
  %p = (s32[], f32[8]{0}) parameter(0)
  ROOT %lt = pred[] fusion(%p), kind=kLoop, calls=%fused_lt
}

%ob (p: (s32[], f32[8])) -> (s32[], f32[8]) {
  %p = (s32[], f32[8]{0}) parameter(0)
  %w = (s32[], f32[8]) while(%p), condition=%ic, body=%ib, TRIP4
  ROOT %d = (s32[], f32[8]{0}) custom-call(%w), custom_call_target="gemm"
}

%oc (p: (s32[], f32[8])) -> pred[] {
  %p = (s32[], f32[8]{0}) parameter(0)
  ROOT %lt = pred[] fusion(%p), kind=kLoop, calls=%fused_lt
}

ENTRY %main (a: (s32[], f32[8])) -> (s32[], f32[8]) {
  %a = (s32[], f32[8]{0}) parameter(0)
  ROOT %w = (s32[], f32[8]) while(%a), condition=%oc, body=%ob, TRIP3
}
"""
_TRIP = 'backend_config={"known_trip_count":{"n":"%d"}}'
HLO = HLO.replace("TRIP4", _TRIP % 4).replace("TRIP3", _TRIP % 3)


def test_hlo_census_counts_kernels_times_trips():
    from experiments.hlo_census import census

    c = census(HLO, iterations=3, updates=4)
    # an update: its fusion, its copy and the condition's fusion
    assert c["per_update"] == [
        {
            "kernels": 3,
            "loop_trips": 0,
            "conditionals": 0,
            "by_op": {"fusion": 2, "copy": 1},
            # the fusion and the copy each read and write f32[8] (32 bytes); the condition's
            # fusion reads the (s32[], f32[8]) state and writes a pred
            "bytes": 2 * (32 + 32) + (36 + 1),
            "bytes_by_kind": {"fusion": (32 + 32) + (36 + 1), "copy": 32 + 32},
        }
    ]
    # an iteration: 4 updates, the custom call, the outer condition
    assert c["per_iteration"]["kernels"] == 4 * 3 + 1 + 1
    assert c["per_iteration"]["bytes"] == 4 * 165 + (36 + 36) + (36 + 1)
    assert c["per_iteration"]["loop_trips"] == 4
    # no 5-trip loop inside (XLA unrolled the updates): the iteration is still counted
    unrolled = census(HLO, iterations=3, updates=5)
    assert unrolled["per_update"] == [] and unrolled["per_iteration"] == c["per_iteration"]
    assert census(HLO, iterations=7, updates=4) is None


# the updates behind a two-way conditional on a pred (a warm-up switch), as a GPU's dump prints it
HLO_PRED = HLO.replace(
    "  %w = (s32[], f32[8]) while(%p), condition=%ic, body=%ib, " + _TRIP % 4,
    "  %q = pred[] fusion(%p), kind=kLoop, calls=%fused_lt\n"
    "  %w = (s32[], f32[8]) conditional(%q, %p, %p), true_computation=%upd, "
    "false_computation=%skip",
).replace(
    "%ob (p:",
    "%upd (p: (s32[], f32[8])) -> (s32[], f32[8]) {\n"
    "  %p = (s32[], f32[8]{0}) parameter(0)\n"
    "  ROOT %w = (s32[], f32[8]) while(%p), condition=%ic, body=%ib, " + _TRIP % 4 + "\n}\n\n"
    "%skip (p: (s32[], f32[8])) -> (s32[], f32[8]) {\n"
    "  ROOT %p = (s32[], f32[8]{0}) parameter(0)\n}\n\n%ob (p:",
)


HLO_GATHER = """HloModule g

%fg (q: f32[1000,4], i: s32[10]) -> f32[10,4] {
  %q = f32[1000,4]{1,0} parameter(0)
  %i = s32[10]{0} parameter(1)
  ROOT %g = f32[10,4]{1,0} gather(%q, %i), offset_dims={1}
}

ENTRY %main (a: f32[1000,4], b: s32[10]) -> f32[10,4] {
  %a = f32[1000,4]{1,0} parameter(0)
  %b = s32[10]{0} parameter(1)
  ROOT %f = f32[10,4]{1,0} fusion(%a, %b), kind=kLoop, calls=%fg
}
"""


def test_hlo_census_counts_a_gathered_operand_at_the_rows_it_reads():
    from experiments.hlo_census import moved, parse_hlo

    # 10 rows of 4 floats from a 1 000-row buffer: 160 bytes read of it, not 16 000; the
    # indices 40 bytes, the result 160
    # a fusion XLA named for what it does is counted under that name, less "_fusion"
    text = HLO_GATHER.replace("%f = ", "%loop_gather_fusion.3 = ")
    assert moved(parse_hlo(text), "main", {}) == {"loop_gather": 160 + 40 + 160}


def test_hlo_census_follows_a_pred_conditional_and_recounts_kept_hlo(tmp_path, capsys):
    import gzip
    import json

    from experiments.hlo_census import census, main

    c = census(HLO_PRED, iterations=3, updates=4)
    assert len(c["per_update"]) == 1 and c["per_update"][0]["kernels"] == 3
    # the larger branch (4 updates), the predicate's fusion, the custom call, the condition
    assert c["per_iteration"]["kernels"] == 4 * 3 + 1 + 1 + 1
    assert c["per_iteration"]["conditionals"] == 1
    assert c["inner_loops"] == [[4, 3]]
    # a kept module is recounted without running anything
    name = "full--module_0001.jit_chunk.cpu_after_optimizations.txt.gz"  # as --keep-hlo names it
    (tmp_path / name).write_bytes(gzip.compress(HLO_PRED.encode()))
    out = tmp_path / "census.jsonl"
    argv = ["--recount", str(tmp_path), "--iterations", "3", "--out", str(out)]
    assert main(argv) == 2  # no --hardware
    assert main([*argv, "--hardware", "test device"]) == 0
    row = json.loads(out.read_text())
    assert row["program"] == "ours" and row["hardware"] == "test device"
    assert row["variant"] == "full" and row["module"] == "module_0001"
    assert row["per_iteration"] == c["per_iteration"]
    # a module kept unnamed is named from the last call's rows of --bench-out
    (tmp_path / name).rename(tmp_path / name.replace("full--", "unknown--"))
    bench = tmp_path / "bench.jsonl"
    rows = [{"variant": "sac", "hardware": "test device", "xla_flags": f} for f in ("a", "b")]
    bench.write_text("".join(json.dumps(r) + "\n" for r in rows))
    out.unlink()
    assert main([*argv, "--hardware", "test device", "--bench-out", str(bench)]) == 0
    assert json.loads(out.read_text())["variant"] == "sac"
    assert main([*argv, "--hardware", "another", "--bench-out", str(bench)]) == 2
    assert main([*argv, "--hardware", "test device", "--bench-out", str(tmp_path / "no")]) == 2
    # a GPU's hardware string leaves the CPU's module out (bench/hlo keeps both backends')
    out.unlink()
    assert main([*argv, "--hardware", "gpu:NVIDIA H200, 16 cpus"]) == 1  # none left to count
    assert "compiled for another backend than 'gpu' left out" in capsys.readouterr().err
    assert main([*argv, "--hardware", "cpu:cpu, 2 cpus"]) == 0
    assert json.loads(out.read_text())["backend"] == "cpu"


def test_label_variants_names_ours_in_the_bench_order_only_when_they_pair():
    from experiments.hlo_census import label_variants

    rows = [{"program": "ours"}, {"program": "brax_sac"}, {"program": "ours"}]
    bench = [{"variant": v} for v in ("sac", "split", "brax_sac")]
    bench.insert(1, {"variant": "full", "lever": "sac_fused"})  # a phase split times no program
    named = label_variants(rows, bench)
    assert [r["variant"] for r in named] == ["sac", "brax_sac", "full+lever=sac_fused"]
    # one of ours has no loop of the iterations' trips: which is which is not known
    named = label_variants(rows[:2], bench)
    assert [r["variant"] for r in named] == [None, "brax_sac"]
    # a kept file's name stands; only the unnamed are paired with the bench's rows
    kept = [{"program": "ours", "variant": "env"}, *rows]
    assert [r["variant"] for r in label_variants(kept, bench)] == [
        "env", "sac", "brax_sac", "full+lever=sac_fused"
    ]  # fmt: skip


def test_rows_of_call_keeps_only_the_call_that_compiled_the_modules():
    from experiments.hlo_census import rows_of_call

    # a --bench-out file that already held an earlier call's rows (the census of 2026-12-24
    # named none of its six modules: it paired them with nine rows)
    old = [{"variant": v, "xla_flags": "--xla_dump_to=/tmp/a/dump"} for v in ("env", "sac")]
    new = [{"variant": v, "xla_flags": "--xla_dump_to=/tmp/b/dump"} for v in ("sac", "full")]
    assert rows_of_call(old + new) == new
    assert rows_of_call(old + new, "--xla_dump_to=/tmp/a/dump") == old
    assert rows_of_call([]) == []


def test_hlo_census_finds_the_update_loop_of_a_compiled_program():
    import jax
    import jax.numpy as jnp

    from experiments.hlo_census import census

    def update(x, _):
        return jnp.tanh(x @ x.T) @ x, None

    def iteration(x, _):
        return jax.lax.scan(update, x * 2.0, None, length=4)[0], None

    f = jax.jit(lambda x: jax.lax.scan(iteration, x, None, length=3)[0])
    c = census(f.lower(jnp.ones((8, 8))).compile().as_text(), iterations=3, updates=4)
    assert c is not None and len(c["per_update"]) == 1
    assert c["per_update"][0]["kernels"] >= 2  # two matrix products at least
    assert c["per_iteration"]["kernels"] >= 4 * c["per_update"][0]["kernels"]


@pytest.mark.parametrize("dataset, weight", [("M", 10.0), ("H", 0.0)])
def test_each_bench_row_names_the_penalty_its_programs_carry(dataset, weight):
    # hopper M's preset has DAC's penalty, hopper H's not (NO_GRAD_PENALTY): rows of the two
    # time different discriminator updates and must say so
    import argparse

    from experiments.bench import row_meta

    preset = locomotion_preset("hopper", "pail", dataset)[0]
    args = argparse.Namespace(task="hopper", dataset=dataset, no_eval=True)
    meta = row_meta(args, preset, 100, ["--task", "hopper", "--dataset", dataset])
    assert meta["disc_grad_penalty"] == weight
    assert meta["evaluation"] == "none" and meta["iterations_per_chunk"] == 100
    assert meta["updates_per_iteration"] == {"disc": 16, "sac": 16}
    assert "set" not in meta  # the preset as it is: the README's speed table may take the row
    args.set = ["critic_vmap=true"]
    assert row_meta(args, preset, 100, None)["set"] == ["critic_vmap=true"]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--methods", "pail,mce_irl", "--variants", "env"], "include it in --variants"),
        (["--methods", "mce_irl,pail"], "pail first"),
        (["--methods", "pail,sail_sac"], "sail_sac is not a lane of PAIL's program"),
        (["--methods", "pail,nope"], "unknown method 'nope'"),
        (["--methods", "pail,mce_irl", "--datasets", "M"], "one kind of lanes at a time"),
    ],
)
def test_bench_refuses_bad_method_lanes_before_compiling(argv, message, capsys):
    from experiments import bench

    assert bench.main(["--task", "gridworld", *argv]) == 2
    assert message in capsys.readouterr().err


def test_method_lanes_take_each_guests_hyperparameters():
    """``--methods pail,mce_irl``: the first S lanes PAIL's preset, the next S MCE-IRL's run in
    PAIL's program (beta = inf, no augmentation), as the sweep gives them."""
    import math
    import types

    from experiments.bench import lane_hparams
    from pail_jax.presets import gridworld_preset

    _, hp = gridworld_preset("pail")
    hp_l = lane_hparams(types.SimpleNamespace(default_hparams=hp), ["pail", "mce_irl"], 2)
    assert hp_l.beta.tolist()[:2] == [float(hp.beta)] * 2
    assert all(math.isinf(b) for b in hp_l.beta.tolist()[2:])
    assert hp_l.augment.tolist() == [float(hp.augment)] * 2 + [0.0, 0.0]
    assert hp_l.lr_actor.shape == (4,)


def test_hlo_census_counts_an_async_start_at_its_callee():
    from experiments.hlo_census import count, moved, parse_hlo

    # the gather fusion run through an async pair (XLA's wrapping of a ring write): its bytes
    # are the callee's, not the start's or the done's tuple of operand copies; the done, a wait,
    # stays in the kernel count (as in the counts of 2026-12-22 on)
    callee = HLO_GATHER.replace("ENTRY %main", "%ac").replace("%f = ", "%loop_gather_fusion.3 = ")
    text = callee + (
        "\nENTRY %main (a: f32[1000,4], b: s32[10]) -> f32[10,4] {\n"
        "  %a = f32[1000,4]{1,0} parameter(0)\n"
        "  %b = s32[10]{0} parameter(1)\n"
        "  %s = ((f32[1000,4]{1,0}, s32[10]{0}), f32[10,4]{1,0}, u32[]) async-start(%a, %b), "
        "calls=%ac\n"
        "  ROOT %d = f32[10,4]{1,0} async-done(%s)\n}\n"
    )
    comps = parse_hlo(text)
    assert moved(comps, "main", {}) == {"loop_gather": 160 + 40 + 160}
    assert count(comps, "main", {}) == {"fusion": 1, "async-done": 1}


def test_hlo_census_counts_a_whole_module_from_its_entry():
    from experiments.hlo_census import module_census

    c = module_census(HLO_GATHER.replace("%f = ", "%loop_gather_fusion.3 = "))
    assert c["kernels"] == 1 and c["bytes"] == 160 + 40 + 160
    assert c["bytes_by_kind"] == {"loop_gather": 360}
    with pytest.raises(ValueError, match="no ENTRY"):
        module_census(HLO_GATHER.replace("ENTRY %main", "%main"))
