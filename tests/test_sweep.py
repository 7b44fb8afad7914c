"""``experiments.sweep``'s lanes and bad input, built but not compiled (its runs:
``test_resume.py``, against a run there)."""

import dataclasses

import numpy as np
import pytest

from experiments.demos import dataset_path, dataset_sha256
from experiments.sweep import build, main
from pail_jax.cli import SweepArgs, parse
from pail_jax.presets import PRESETS


def _build(*argv: str):
    return build(parse(SweepArgs, list(argv), "sweep"))


def test_sweep_rejects_untraced_field(capsys):
    assert main(["--field", "n_envs", "--values", "1,2"]) == 2
    assert "not a traced hyperparameter" in capsys.readouterr().err


def test_sweep_needs_a_seed_per_value(capsys):
    assert main(["--field", "beta", "--values", "1,2", "--seeds", "0"]) == 2
    assert "one seed per value" in capsys.readouterr().err


def test_sweep_refuses_a_value_the_field_cannot_take(capsys):
    assert main(["--field", "beta", "--values", "1,0"]) == 2
    assert "beta must be > 0" in capsys.readouterr().err


def test_sweep_takes_a_teacher_parameter_as_its_field(capsys):
    """``--field teacher.mistake_prob`` (the paper's Figure 8): each lane's teacher at its
    value, the rest of the teacher the preset's; a value the teacher cannot take, or beside
    ``--teachers``, is refused before anything compiles."""
    sweep = _build("--field", "teacher.mistake_prob", "--values", "0,0.2", "--seeds", "3,3")
    np.testing.assert_allclose(sweep.hparams.teacher.mistake_prob, [0.0, 0.2])
    np.testing.assert_array_equal(sweep.hparams.teacher.rationality, [np.inf, np.inf])
    assert [r["teacher.mistake_prob"] for r in sweep.lanes] == [0.0, 0.2]
    assert sweep.run["field"] == "teacher.mistake_prob"
    assert main(["--field", "teacher.mistake_prob", "--values", "0,1.5"]) == 2
    assert "teacher.mistake_prob must be in [0, 1]" in capsys.readouterr().err
    argv = ["--field", "teacher.mistake_prob", "--values", "0.1", "--teachers", "stoc"]
    assert main(argv) == 2
    assert "--teachers sets every teacher field" in capsys.readouterr().err
    assert main(["--field", "teacher.wisdom", "--values", "1"]) == 2
    assert "not a traced hyperparameter" in capsys.readouterr().err


def test_sweep_refuses_a_penalty_scale_where_no_penalty_is_computed(capsys):
    """GridWorld's preset has no gradient penalty (weight 0: not computed), so a traced factor
    on it would change nothing: refused, before anything compiles. With a static weight the
    scale is a lane's own (hopper M's preset: 10)."""
    assert main(["--field", "disc_grad_penalty_scale", "--values", "0,1"]) == 2
    assert "set disc_grad_penalty to the weight it scales" in capsys.readouterr().err
    sweep = _build("--task", "hopper", "--field", "disc_grad_penalty_scale", "--values", "0,1",
                   "--seeds", "0,0")  # fmt: skip
    assert sweep.trainer.config.disc_grad_penalty == 10.0
    np.testing.assert_array_equal(sweep.hparams.disc_grad_penalty_scale, [0.0, 1.0])


def test_datasets_with_and_without_the_penalty_share_one_program():
    """hopper's L takes the gradient penalty (10) and its H none: as lanes of one program both
    run at weight 10, H's lanes at a scale of 0 (the update without it, bit for bit)."""
    sweep = _build("--task", "hopper", "--datasets", "L,H", "--seeds", "0")
    assert sweep.trainer.config.disc_grad_penalty == 10.0
    assert [r["dataset"] for r in sweep.lanes] == ["L", "H"]
    np.testing.assert_array_equal(sweep.hparams.disc_grad_penalty_scale, [1.0, 0.0])


def test_sweep_refuses_ssrr(capsys):
    assert main(["--field", "beta", "--values", "1", "--method", "ssrr"]) == 2
    assert "sweep airl instead" in capsys.readouterr().err


def test_datasets_are_lanes_with_their_own_hyperparameters():
    """hopper L and M and halfcheetah M and H x 2 seeds: lanes of one program, each with its
    dataset's demonstrations and its preset's traced hyperparameters (the betas differ)."""
    sweep = _build("--task", "halfcheetah", "--datasets", "M,H", "--seeds", "3,4")
    assert [(r["lane"], r["dataset"]) for r in sweep.lanes] == [
        (0, "M"), (1, "M"), (2, "H"), (3, "H")
    ]  # fmt: skip
    assert sweep.seeds == [3, 4] * 2
    n = sweep.trainer.config.n_demos
    assert sweep.demos.obs.shape[:2] == (4, n)
    assert not np.array_equal(sweep.demos.obs[0], sweep.demos.obs[2])
    np.testing.assert_array_equal(sweep.demos.obs[2], sweep.demos.obs[3])
    betas = [PRESETS["halfcheetah"]("pail", d)[1].beta for d in "MH"]
    np.testing.assert_allclose(sweep.hparams.beta, np.repeat(betas, 2), rtol=1e-6)
    assert betas[1] != betas[0]
    assert sweep.run["datasets"] == ["M", "H"] and sweep.run["field"] is None
    digests = sweep.run["demos_sha256"]  # each dataset's build, as a card's arrays_sha256
    assert sorted(digests) == ["H", "M"] and digests["M"] != digests["H"]
    assert digests["H"] == dataset_sha256(dataset_path("halfcheetah", "H"))
    # with a field: every dataset with every value
    both = _build("--task", "hopper", "--datasets", "L,M", "--field", "beta", "--values", "3,30",
                  "--seeds", "0,0")  # fmt: skip
    assert [(r["dataset"], r["beta"]) for r in both.lanes] == [
        ("L", 3.0), ("L", 30.0), ("M", 3.0), ("M", 30.0)
    ]  # fmt: skip
    np.testing.assert_allclose(both.hparams.beta, [3, 30, 3, 30])
    # hopper H runs without the gradient penalty (NO_GRAD_PENALTY): one --set gives every lane
    # the penalty (without it, H's lanes run at a scale of 0: the test below)
    penalty = _build("--task", "hopper", "--datasets", "M,H", "--seeds", "0",
                     "--set", "disc_grad_penalty=10")  # fmt: skip
    assert penalty.trainer.config.disc_grad_penalty == 10.0 and len(penalty.lanes) == 2


def test_bc_pebbles_datasets_are_lanes():
    """BC-PEBBLE writes each lane's own demonstrations into its replay (their count is traced:
    tests/test_pebble.py), so its datasets are lanes like PAIL's."""
    sweep = _build("--task", "hopper", "--method", "bc_pebble", "--datasets", "L,M",
                   "--seeds", "0")  # fmt: skip
    assert [r["dataset"] for r in sweep.lanes] == ["L", "M"]
    assert not np.array_equal(sweep.demos.length[0], sweep.demos.length[1])


def test_methods_of_one_program_are_lanes():
    """``--methods pail,mce_irl``: MCE-IRL's lanes in PAIL's program at beta = inf without
    augmentation (``methods.AS_LANE_OF``; the program's equality with MCE-IRL's run:
    tests/test_train.py), with every dataset and seed."""
    sweep = _build("--task", "hopper", "--methods", "pail,mce_irl", "--datasets", "L,M",
                   "--seeds", "0,1")  # fmt: skip
    assert sweep.trainer.config.method == "pail"
    assert [(r["dataset"], r["method"]) for r in sweep.lanes] == [
        ("L", "pail"), ("L", "pail"), ("L", "mce_irl"), ("L", "mce_irl"),
        ("M", "pail"), ("M", "pail"), ("M", "mce_irl"), ("M", "mce_irl"),
    ]  # fmt: skip
    beta = float(PRESETS["hopper"]("pail", "L")[1].beta)
    np.testing.assert_allclose(sweep.hparams.beta[:4], [beta, beta, np.inf, np.inf])
    np.testing.assert_array_equal(sweep.hparams.augment, [1, 1, 0, 0] * 2)
    assert sweep.run["methods"] == ["pail", "mce_irl"] and sweep.seeds == [0, 1] * 4


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--values", "1,2"], "--values needs --field"),
        (["--field", "beta"], "at least one value"),
        ([], "nothing to sweep"),
        (["--datasets", "M,M", "--method", "sac"], "'sac' takes no demonstrations"),
        (["--datasets", "M,M", "--method", "pebble"], "'pebble' takes no demonstrations"),
        (["--task", "halfcheetah", "--datasets", "L,M"], "another configuration"),
        # hopper's H (no penalty) joins M at a scale of 0, unless a scale is given by hand
        (
            ["--task", "hopper", "--datasets", "M,H", "--set", "disc_grad_penalty_scale=0.5"],
            "disc_grad_penalty 0.0 against 10.0",
        ),
        (["--datasets", "L,M"], "unknown dataset 'L' for gridworld"),
        (["--teachers", "oracle,oracle"], "each teacher once"),
        (["--field", "beta", "--values", "1,2", "--seeds", "0,-1"], "seeds >= 0, got -1"),
        (["--teachers", "stoc", "--method", "mce_irl"], "asks no queries"),
        (["--teachers", "stoc", "--set", "teacher.mistake_prob=0.2"], "leave --set teacher"),
        (["--methods", "pail,sail_sac"], "no one program runs them all"),
        (["--methods", "mce_irl,mce_irl"], "each method once"),
        (["--methods", "pail,mce_irl", "--method", "mce_irl"], "--method pail"),
        (["--methods", "pail,mce_irl", "--field", "beta", "--values", "1"], "leave --field"),
        (["--methods", "pail,mce_irl", "--cell-dirs", "c"], "put {method} in it"),
    ],
)
def test_sweep_lanes_refuse_bad_input(argv, message, capsys):
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_a_datasets_lanes_become_its_runs_rows():
    """``--cell-dirs``: each dataset's lanes and their rows, ``method`` for ``lane``/``dataset``."""
    from experiments.sweep import dataset_rows

    lanes = [{"lane": i, "dataset": d} for i, d in enumerate("LLMM")]
    rows = [
        {"chunk": c, "lane": i, "dataset": lanes[i]["dataset"], "seed": i % 2, "eval/return": c + i}
        for c in range(2)
        for i in range(4)
    ]
    mine, got = dataset_rows(rows, lanes, "M", "pail")
    assert mine == [2, 3]
    assert got == [
        {"chunk": c, "seed": s, "method": "pail", "eval/return": c + 2 + s}
        for c in range(2)
        for s in range(2)
    ]
    assert dataset_rows(rows, [{"lane": i} for i in range(4)], "M", "pail")[0] == [0, 1, 2, 3]


def test_teachers_are_lanes_with_b_prefs_parameters():
    """hopper M x B-Pref's six teachers x 2 seeds: 12 lanes of one program, each lane's
    teacher as B-Pref's experiments set it, the skip and equal thresholds 0.1 of the segment
    margin of the dataset's demonstrations (mean oracle return per step x segment length)."""
    from pail_jax.tasks import TEACHERS

    sweep = _build("--task", "hopper", "--teachers", ",".join(TEACHERS), "--seeds", "0,1")
    assert [(r["lane"], r["teacher"]) for r in sweep.lanes][:4] == [
        (0, "oracle"), (1, "oracle"), (2, "stoc"), (3, "stoc")
    ]  # fmt: skip
    assert sweep.seeds == [0, 1] * 6 and sweep.run["teachers"] == list(TEACHERS)
    t = sweep.hparams.teacher
    margin = sweep.run["teacher_margin"]["M"]
    d = sweep.trainer.config
    assert margin > 0 and d.segment_length == 100
    expect = {  # field: value of each teacher's two lanes, the rest at the oracle's
        "rationality": dict(stoc=1.0),
        "mistake_prob": dict(mistake=0.1),
        "skip_threshold": dict(skip=0.1 * margin),
        "equal_threshold": dict(equal=0.1 * margin),
        "myopic_gamma": dict(myopic=0.9),
    }
    oracle = {"rationality": np.inf, "mistake_prob": 0.0, "skip_threshold": -np.inf,
              "equal_threshold": 0.0, "myopic_gamma": 1.0}  # fmt: skip
    for field, special in expect.items():
        want = [special.get(name, oracle[field]) for name in TEACHERS for _ in (0, 1)]
        np.testing.assert_allclose(getattr(t, field), want, rtol=1e-6, err_msg=field)
    np.testing.assert_allclose(sweep.hparams.beta, PRESETS["hopper"]("pail", "M")[1].beta)


def test_segment_margin_is_the_mean_return_per_step_times_the_segment():
    import jax.numpy as jnp

    from pail_jax.buffers import TrajectoryBatch
    from pail_jax.teacher import bpref_teacher, segment_margin

    rewards = jnp.array([[1.0, 1.0, 9.0], [2.0, 4.0, 6.0]])  # the first has 2 valid steps
    trajs = TrajectoryBatch(obs=jnp.zeros((2, 3, 1)), action=jnp.zeros((2, 3, 1)),
                            oracle_reward=rewards, length=jnp.array([2, 3]))  # fmt: skip
    margin = segment_margin(trajs, segment_length=10)
    np.testing.assert_allclose(margin, (1 + 1 + 2 + 4 + 6) / 5 * 10, rtol=1e-6)
    with pytest.raises(ValueError, match="valid teachers: oracle, stoc"):
        bpref_teacher("lazy", 1.0)


def test_sweep_report_groups_lanes_and_normalises(tmp_path, capsys):
    """A sweep's table: lanes grouped by teacher, mean ± std over seeds of the last-3 mean,
    normalised by the task's expert and random returns (no compile: a written summary)."""
    import json

    from experiments.locomotion_report import normalisation
    from experiments.sweep_report import main as report_main

    lo, hi = normalisation("hopper")
    final = [
        {"lane": i, "teacher": t, "seed": s, "eval/return_last3": lo + f * (hi - lo)}
        for i, (t, s, f) in enumerate([("oracle", 0, 0.8), ("oracle", 1, 0.6), ("skip", 0, 0.5),
                                       ("skip", 1, 0.5)])
    ]  # fmt: skip
    summary = {"task": "hopper", "method": "pail", "field": None, "final": final,
               "command": "c", "hardware": "h", "date": "d"}  # fmt: skip
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    assert report_main(["--run", str(tmp_path)]) == 0
    rows = json.loads((tmp_path / "report.json").read_text())["rows"]
    assert [(r["teacher"], r["seeds"]) for r in rows] == [("oracle", [0, 1]), ("skip", [0, 1])]
    np.testing.assert_allclose(rows[0]["normalised return"], [0.7, 0.1], rtol=1e-6)
    np.testing.assert_allclose(rows[1]["normalised return"], [0.5, 0.0], atol=1e-9)
    assert "| oracle | 0, 1 | 0.70 ± 0.10 |" in capsys.readouterr().out
    assert report_main(["--run", str(tmp_path), "--per-seed"]) == 0  # printed; table.md as before
    assert "| 0.70 ± 0.10 | 0.80, 0.60 |" in capsys.readouterr().out
    assert "per seed" not in (tmp_path / "table.md").read_text()
    assert report_main(["--run", str(tmp_path / "none")]) == 2
    # --methods: grouped by method too, the title naming them
    for row, m in zip(final, ["pail", "pail", "mce_irl", "mce_irl"], strict=True):
        row.pop("teacher")
        row["method"] = m
    summary |= {"final": final, "methods": ["pail", "mce_irl"]}
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    # such a sweep's run_config.json lists its methods: still a sweep's folder, not a run's
    config = {"task": "hopper", "method": "pail", "methods": ["pail", "mce_irl"], "hparams": {}}
    (tmp_path / "run_config.json").write_text(json.dumps(config))
    from experiments.sweep_report import is_run_folder, is_run_record

    assert not is_run_folder(tmp_path) and is_run_record({"methods": {"pail": {}}})
    from experiments.eval_actor import main as eval_actor_main  # these read a run's folder
    from experiments.inspect_demos import main as inspect_main

    for config["methods"] in (["pail", "mce_irl"], None):  # a methods sweep's, a field sweep's
        (tmp_path / "run_config.json").write_text(json.dumps(config))
        assert eval_actor_main(["--run", str(tmp_path)]) == 2  # crashed before 2026-12-25
        assert inspect_main(["--run", str(tmp_path)]) == 2
        assert "experiments.sweep output" in capsys.readouterr().err
    config["methods"] = ["pail", "mce_irl"]
    (tmp_path / "run_config.json").write_text(json.dumps(config))
    assert report_main(["--run", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("hopper, pail, mce_irl: ") and "| mce_irl | 0, 1 | 0.50 ± 0.00 |" in out


def test_sweep_report_partial_reads_the_chunks_every_lane_reached(tmp_path, capsys):
    """``--partial``: a cut-off sweep's table from ``metrics.jsonl``, over the chunks every
    lane reached (lane 1 lacks chunk 3), the last-3 mean of those; it writes nothing."""
    import json

    from experiments.locomotion_report import normalisation
    from experiments.sweep_report import main as report_main

    lo, hi = normalisation("hopper")
    returns = {0: [0.1, 0.2, 0.3, 0.4, 0.9], 1: [0.5, 0.5, 0.2, 0.5]}  # normalised, per chunk
    rows = [
        {"chunk": c, "lane": lane, "teacher": "oracle", "seed": lane, "env_steps": (c + 1) * 10,
         "eval/return": lo + f * (hi - lo)}
        for lane, fs in returns.items() for c, f in enumerate(fs)
    ]  # fmt: skip
    (tmp_path / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    (tmp_path / "run_config.json").write_text(
        json.dumps({"task": "hopper", "method": "pail", "field": None})
    )
    timing = [{"invocation": i, "command": f"c{i}", "hardware": "h", "date": "d"} for i in (1, 2)]
    (tmp_path / "timing.jsonl").write_text("".join(json.dumps(r) + "\n" for r in timing))
    assert report_main(["--run", str(tmp_path)]) == 2  # not finished: no summary.json
    capsys.readouterr()
    assert report_main(["--run", str(tmp_path), "--partial"]) == 0
    out = capsys.readouterr().out
    assert "cut off at 40 env steps a seed (c1; h; d)" in out
    assert "| oracle | 0, 1 | 0.35 ± 0.05 |" in out  # (0.2+0.3+0.4)/3 and (0.5+0.2+0.5)/3
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "metrics.jsonl", "run_config.json", "timing.jsonl"
    ]  # fmt: skip
    assert report_main(["--run", str(tmp_path / "none"), "--partial"]) == 2
    assert report_main(["--run", str(tmp_path), "--partial", "--weights"]) == 2  # none logged
    assert "no pref/weight_entropy" in capsys.readouterr().err
    # --weights: exp of each lane's weight entropy at the table's last chunk (chunk 3 here)
    for r in rows:
        r["pref/weight_entropy"] = np.log(2.0 + r["lane"] + r["chunk"])
    (tmp_path / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert report_main(["--run", str(tmp_path), "--partial", "--weights", "--per-seed"]) == 0
    assert "| 0.35 ± 0.05 | 5.50 ± 0.50 | 0.30, 0.40 | 5.00, 6.00 |" in capsys.readouterr().out


def test_sweep_report_merges_runs_apart_into_one_table(tmp_path, capsys):
    """Several ``--run``s (Appendix E.1's teachers one call each): one table with a ``run``
    column; an ``experiments.run`` folder's PAIL named by its teacher's fields, MCE-IRL (no
    queries) without one; each run's command follows, with the fields its configuration differs
    in from the first's (the teacher aside); nothing is written."""
    import json

    from experiments.locomotion_report import normalisation
    from experiments.sweep_report import main as report_main
    from experiments.sweep_report import teacher_name

    oracle = {"equal_threshold": 0.0, "mistake_prob": 0.0, "myopic_gamma": 1.0,
              "rationality": float("inf"), "skip_threshold": float("-inf")}  # fmt: skip
    assert teacher_name(oracle) == "oracle"
    assert teacher_name(oracle | {"mistake_prob": 0.1}) == "mistake"
    assert teacher_name(oracle | {"skip_threshold": 32.5}) == "skip"  # any margin
    assert teacher_name(oracle | {"mistake_prob": 0.3}) == "custom"
    assert teacher_name(oracle | {"mistake_prob": 0.1, "myopic_gamma": 0.9}) == "custom"
    lo, hi = normalisation("hopper")
    sweep, run = tmp_path / "sweep-stoc", tmp_path / "run-mistake"
    sweep.mkdir()
    run.mkdir()
    final = [{"lane": i, "teacher": "stoc", "seed": i, "eval/return_last3": lo + f * (hi - lo)}
             for i, f in enumerate([0.6, 0.8])]  # fmt: skip
    (sweep / "summary.json").write_text(json.dumps(
        {"task": "hopper", "method": "pail", "field": None, "final": final, "command": "cs",
         "hardware": "h", "date": "d"}))  # fmt: skip
    record = {"config": {"n_envs": 32}, "hparams": {"beta": 7.0, "teacher": oracle}}
    (sweep / "run_config.json").write_text(json.dumps({"task": "hopper", **record}))
    mistake = {"config": {"n_envs": 16}, "hparams": {"beta": 7.0, "teacher": oracle | {
        "mistake_prob": 0.1}}}  # fmt: skip
    methods = {"pail": mistake, "mce_irl": {"config": {"n_envs": 16}, "hparams": {}}}
    (run / "run_config.json").write_text(json.dumps({"task": "hopper", "methods": methods}))
    per = (("pail", 0.5), ("mce_irl", 0.25))
    rows = [{"chunk": c, "seed": sd, "method": m, "env_steps": (c + 1) * 10,
             "eval/return": lo + f * (hi - lo)}
            for m, f in per for sd in (0, 1) for c in range(3)]  # fmt: skip
    (run / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    (run / "summary.json").write_text(json.dumps({"command": "cr", "hardware": "g",
                                                  "date": "e"}))  # fmt: skip
    before = sorted(p.name for p in tmp_path.rglob("*"))
    assert report_main(["--run", str(sweep), "--run", str(run)]) == 0
    out = capsys.readouterr().out
    assert "| run | method | teacher | seeds | normalised return |" in out
    assert "| sweep-stoc | pail | stoc | 0, 1 | 0.70 ± 0.10 |" in out
    assert "| run-mistake | pail | mistake | 0, 1 | 0.50 ± 0.00 |" in out
    assert "| run-mistake | mce_irl |  | 0, 1 | 0.25 ± 0.00 |" in out
    assert "- sweep-stoc: cs; h; d\n" in out
    assert "- run-mistake: cr; g; e; differs from sweep-stoc in n_envs" in out
    assert sorted(p.name for p in tmp_path.rglob("*")) == before
    assert report_main(["--run", str(run)]) == 0  # a run folder alone: printed, not written
    assert "| run-mistake | pail | mistake |" in capsys.readouterr().out
    assert not (run / "table.md").exists()
    # a sweep without --teachers: its one teacher from its record, its dataset from its summary
    summary = json.loads((sweep / "summary.json").read_text())
    summary["dataset"] = "M"
    for row in summary["final"]:
        row.pop("teacher")
    (sweep / "summary.json").write_text(json.dumps(summary))
    assert report_main(["--run", str(sweep), "--run", str(run)]) == 0
    out = capsys.readouterr().out
    assert "| run | dataset | method | teacher | seeds |" in out
    assert "| sweep-stoc | M | pail | oracle | 0, 1 | 0.70 ± 0.10 |" in out


def test_sweep_report_pools_the_seeds_of_runs_of_one_configuration(tmp_path, capsys):
    """``--pool``: two sweeps of one configuration, seeds 0-1 and 2-3, give one row per teacher
    over the four seeds; a repeated seed, another configuration or one --run is refused."""
    import json

    from experiments.locomotion_report import normalisation
    from experiments.sweep_report import main as report_main

    lo, hi = normalisation("hopper")
    record = {"task": "hopper", "config": {"n_envs": 32}, "hparams": {"beta": 7.0}}

    def sweep(name, seeds, fs, config=record):
        folder = tmp_path / name
        folder.mkdir()
        final = [{"lane": i, "teacher": "stoc", "seed": sd, "eval/return_last3": lo + f * (hi - lo)}
                 for i, (sd, f) in enumerate(zip(seeds, fs, strict=True))]  # fmt: skip
        (folder / "summary.json").write_text(json.dumps(
            {"task": "hopper", "method": "pail", "field": None, "final": final,
             "command": name, "hardware": "h", "date": "d"}))  # fmt: skip
        (folder / "run_config.json").write_text(json.dumps(config))
        return str(folder)

    a, b = sweep("a", [0, 1], [0.5, 0.7]), sweep("b", [2, 3], [0.6, 0.6])
    assert report_main(["--run", a, "--run", b, "--pool"]) == 0
    out = capsys.readouterr().out
    assert "the runs' seeds pooled" in out and "| M |" not in out
    assert "| pail | stoc | 0, 1, 2, 3 | 0.60 ± 0.07 |" in out
    # --per-seed and --out: every seed's number in the seeds' order, the same table in the file
    table = tmp_path / "e1.md"
    assert report_main(["--run", a, "--run", b, "--pool", "--per-seed", "--out", str(table)]) == 0
    out = capsys.readouterr().out
    assert "| 0.60 ± 0.07 | 0.50, 0.70, 0.60, 0.60 |" in out and table.read_text() == out
    assert report_main(["--run", a, "--run", b, "--out", str(tmp_path / "no" / "e1.md")]) == 2
    assert "--out" in capsys.readouterr().err
    assert report_main(["--run", a, "--run", sweep("c", [1], [0.1]), "--pool"]) == 2
    assert "a seed repeats in [0, 1, 1]" in capsys.readouterr().err
    other = record | {"config": {"n_envs": 16}}
    assert report_main(["--run", a, "--run", sweep("d", [5], [0.1], other), "--pool"]) == 2
    assert "--pool: d differs from a in n_envs" in capsys.readouterr().err
    assert report_main(["--run", a, "--pool"]) == 2


def test_run_takes_one_named_teacher(capsys):
    """``experiments.run --teacher mistake``: PAIL's trainer gets B-Pref's teacher (its run
    record too), MCE-IRL (no queries) keeps the oracle; beside ``--set teacher.*`` or a
    person it is refused (nothing compiles here)."""
    from experiments import run
    from pail_jax.teacher import bpref_teacher

    args = run.RunArgs(task="gridworld", methods=("pail", "mce_irl"), teacher="skip", steps=5000)
    trainers, record = run.build(args)
    got = trainers["pail"].default_hparams.teacher
    assert record["methods"]["pail"]["hparams"]["teacher"]["skip_threshold"] == float(
        got.skip_threshold
    )
    assert float(got.skip_threshold) != bpref_teacher("oracle", 1.0).skip_threshold
    assert float(trainers["mce_irl"].default_hparams.teacher.skip_threshold) == -np.inf
    assert (
        run.main(["--task", "gridworld", "--teacher", "stoc", "--set", "teacher.mistake_prob=0.2"])
        == 2
    )
    assert "leave --set teacher" in capsys.readouterr().err
    assert run.main(["--task", "gridworld", "--teacher", "stoc", "--labeller", "human"]) == 2
    assert "a person or --labels answers" in capsys.readouterr().err


def test_run_and_sweep_take_a_query_budget(capsys):
    """``--queries N``: the methods that ask queries get the preset's schedule scaled to N
    (their run record too), the others their preset; a budget no method can use is refused
    (nothing compiles here)."""
    from experiments import run

    args = run.RunArgs(task="gridworld", methods=("pail", "mce_irl"), queries=100)
    trainers, record = run.build(args)
    assert trainers["pail"].config.total_queries == 100
    assert record["methods"]["pail"]["config"]["queries_initial"] == 100 - 9 * 8
    assert (
        trainers["mce_irl"].config
        == run.build(dataclasses.replace(args, queries=None))[0]["mce_irl"].config
    )
    assert run.main(["--task", "gridworld", "--methods", "mce_irl", "--queries", "100"]) == 2
    assert "asks preference queries" in capsys.readouterr().err
    assert run.main(["--task", "gridworld", "--queries", "100", "--steps", "5000"]) == 2
    assert "pail would ask 28 " in capsys.readouterr().err  # 28 + 0 rounds of 8
    assert run.main(["--task", "gridworld", "--replay-sample", "-1"]) == 2
    assert "--replay-sample must be >= 0" in capsys.readouterr().err
    assert run.main(["--task", "gridworld", "--steps", "-5"]) == 2
    assert "--steps must be at least 1, got -5" in capsys.readouterr().err
    sweep = _build("--task", "hopper", "--field", "beta", "--values", "10,20", "--queries", "1400")
    assert sweep.trainer.config.total_queries == 1400
