"""``experiments.table`` (``make table``): the runs Table 2 needs, each run's state read from its
folder, the device time left, and the order and flags in which it runs what is left (with
``experiments.run.main`` standing in, so nothing trains here), and the README's table with a
baseline column once ``results/table2`` holds a finished baseline run."""

import dataclasses
import json
import pathlib

import numpy as np
import pytest

from experiments import readme_tables, run, sweep, table, table_figures
from pail_jax import cli
from pail_jax.config import run_record
from pail_jax.presets import locomotion_preset


def _shipped_demos(task: str, dataset: str) -> tuple[float, float]:
    """The shipped card's Demo (avg, best): a run's report of that build (else 0.5, 0.8)."""
    card = readme_tables.DATA / f"{task}_{dataset}.json"
    if not card.exists():
        return 0.5, 0.8
    c = json.loads(card.read_text())
    return c["demo_avg_first10"], c["demo_best_first10"]


def _summary(path: pathlib.Path, method: str, task: str, dataset: str, result=(0.5, 0.1), **kw):
    path.mkdir(parents=True, exist_ok=True)
    demo_avg, demo_best = kw.get("demos") or _shipped_demos(task, dataset)
    s = {
        "task": task,
        "dataset": dataset,
        "seeds": [0, 1, 2, 3, 4],
        "hardware": kw.get("hardware", "gpu:NVIDIA H100 80GB HBM3, 16 cpus, jax 0.10.2"),
        "date": "2026-12-17",
        "wall_s": kw.get("wall_s", 500.0),
        "timing": {method: {"compile_s": 100.0, "steady_env_steps_per_s": 12500.0}},
        "final": {method: {}},
        "run": {"methods": {method: {"config": {"total_env_steps": 1_000_000}}}},
        "results": {
            method: {"final_normalised_return": list(result)},
            "demo_avg": demo_avg,
            "demo_best": demo_best,
        },
        **kw.get("extra", {}),
    }
    (path / "summary.json").write_text(json.dumps(s))
    # the run's config: today's preset of the cell, with ``config`` (field -> value) changed
    cfg, hp = locomotion_preset(task, method, dataset)
    record = run_record(dataclasses.replace(cfg, **kw.get("config", {})), hp)
    (path / "run_config.json").write_text(json.dumps({"methods": {method: record}}))


NO_DATA = pathlib.Path("/nonexistent")  # no dataset cards: no cell's dataset is compared


def _readme_run(results: pathlib.Path, task: str, dataset: str) -> pathlib.Path:
    """Where the README's run of a PAIL cell is (``CANONICAL``, else ``<task>-<dataset>``)."""
    return results / readme_tables.CANONICAL.get((task, dataset), f"{task}-{dataset}")


def test_ssrr_runs_on_the_mujoco_cells_alone_as_table_10():
    runs = table.planned(
        ["hopper-M", "cheetah_run-M", "walker2d-L"], ["ssrr", "pail"], pathlib.Path("t")
    )
    assert [r.name for r in runs] == [
        "hopper-M/pail", "walker2d-L/pail", "cheetah_run-M/pail", "hopper-M/ssrr", "walker2d-L/ssrr"
    ]  # fmt: skip
    ssrr = [r for r in runs if r.method == "ssrr"]
    assert [len(u) for u in table.group_runs(ssrr, pathlib.Path("t"))] == [1, 1]
    # AIRL's stage and SAC's: twice a run's env steps
    assert table.estimates(ssrr[:1], factor=1.0)["hopper-M/ssrr"] == pytest.approx(
        2 * table.DEFAULT_RUN_S
    )


def test_the_runs_of_table_2():
    runs = table.planned(list(table.TABLE_CELLS), list(table.TABLE_METHODS), pathlib.Path("t"))
    assert len(table.TABLE_CELLS) == 18 and len(runs) == 18 * 5 + 8
    assert runs[0].name == "hopper-L/pail" and runs[0].path == pathlib.Path("t/hopper-L/pail")
    pebble = [r for r in runs if r.method == "pebble"]
    assert [r.name for r in pebble][:2] == ["hopper/pebble", "walker2d/pebble"]
    assert all(r.dataset == "M" and r.path == pathlib.Path("t", r.task, "pebble") for r in pebble)
    assert [r.method for r in runs[::18]][:3] == ["pail", "mce_irl", "pebble"]


def test_states_estimates_and_status(tmp_path):
    """Done (its own summary, or for PAIL the README's run of the cell), partial (chunks from
    its checkpoints), missing; the time left from the finished GPU runs' rate (a CPU run does
    not count), scaled for a partial run by the chunks it has left."""
    results, out = tmp_path / "results", tmp_path / "results" / "table2"
    _summary(_readme_run(results, "hopper", "M"), "pail", "hopper", "M", (0.87, 0.09))
    _summary(out / "hopper-L" / "mce_irl", "mce_irl", "hopper", "L", wall_s=600.0)
    _summary(out / "hopper-H" / "mce_irl", "mce_irl", "hopper", "H", hardware="cpu:cpu, 2 cpus")
    partial = out / "hopper-M" / "mce_irl"
    (partial / "checkpoints" / "mce_irl" / "4").mkdir(parents=True)
    config = {"total_env_steps": 1_000_000, "n_envs": 32, "iterations_per_chunk": 3125}
    record = {"methods": {"mce_irl": {"config": config}}}
    (partial / "run_config.json").write_text(json.dumps(record))
    # its chunks so far, on a CPU: the first of each invocation holds the compile
    cpu, gpu = "cpu:cpu, 2 cpus, jax 0.10.2", "gpu:NVIDIA H100"
    chunks = [(1, 0, 300.0, cpu), (1, 1, 420.0, cpu), (1, 2, 560.0, cpu), (2, 3, 90.0, cpu)]
    chunks += [(2, 4, 190.0, cpu), (3, 5, 50.0, gpu), (3, 6, 51.0, gpu)]  # fmt: skip
    (partial / "timing.jsonl").write_text(
        "".join(
            json.dumps(
                {"invocation": i, "chunk": c, "wall_s": w, "hardware": h, "method": "mce_irl"}
            )
            + "\n"
            for i, c, w, h in chunks
        )
    )
    cells, methods = ["hopper-L", "hopper-M", "hopper-H"], ["pail", "mce_irl"]
    runs = [table.inspect(r, results, data=NO_DATA) for r in table.planned(cells, methods, out)]
    states = {r.name: r.state for r in runs}
    assert states == {
        "hopper-L/pail": "missing", "hopper-M/pail": "done", "hopper-H/pail": "missing",
        "hopper-L/mce_irl": "done", "hopper-M/mce_irl": "partial", "hopper-H/mce_irl": "done",
    }  # fmt: skip
    assert next(r for r in runs if r.name == "hopper-M/mce_irl").chunks == (4, 10)
    left = table.estimates(runs)
    # PAIL's rate from its one GPU run: compile 100 s + 5e6 env steps at 12 500/s = 500 s
    assert left["hopper-L/pail"] == pytest.approx(500.0)
    # MCE-IRL's from hopper-L (no timing.jsonl: the same 500 s; the CPU run is left out)
    assert left["hopper-M/mce_irl"] == pytest.approx(500.0 * 6 / 10)
    text = table.status_text(runs)
    assert "3 of 6 runs done, 1 partial, 2 missing" in text
    assert "partial   4/10 chunks, ~5 min left" in text
    # the pace of its last device, a GPU: none shown; then on the CPU alone, 120 s a chunk
    assert table.own_pace(next(r for r in runs if r.name == "hopper-M/mce_irl"))[0] == gpu
    assert "so far on" not in text
    (partial / "timing.jsonl").write_text(
        "".join(line + "\n" for line in (partial / "timing.jsonl").read_text().splitlines()[:5])
    )
    text = table.status_text(runs)
    assert "~5 min left (so far on cpu:cpu: 120 s a chunk, ~0.2 h left at that pace)" in text
    assert "0.87 ± 0.09" in text


def test_a_readme_run_under_an_earlier_preset_leaves_its_cell_missing(tmp_path):
    """The README's run of a PAIL cell counts as done only if it ran today's preset; else the
    cell is run again, and the status says in what the README's run differs."""
    results, out = tmp_path / "results", tmp_path / "results" / "table2"
    m = _readme_run(results, "hopper", "M")
    _summary(m, "pail", "hopper", "M", config={"disc_grad_penalty": 0.0})
    _summary(_readme_run(results, "hopper", "H"), "pail", "hopper", "H", config={"eval_points": 1})
    planned = table.planned(["hopper-M", "hopper-H"], ["pail"], out)
    runs = [table.inspect(r, results, data=NO_DATA) for r in planned]
    assert [r.state for r in runs] == ["missing", "done"]
    assert runs[0].earlier == (m, "an earlier preset, disc_grad_penalty 0.0 (today 10.0)")
    line = table.status_text(runs).splitlines()[-2]
    assert line.endswith(f"({m}: an earlier preset, disc_grad_penalty 0.0 (today 10.0))")
    # a run on another build of the dataset than the shipped one is run again too
    data = tmp_path / "data"
    data.mkdir()
    (data / "hopper_H.json").write_text(json.dumps({"demo_avg_first10": 0.6,
                                                    "demo_best_first10": 0.8}))  # fmt: skip
    h = table.inspect(planned[1], results, data=data)
    assert h.state == "missing"
    assert h.earlier == (_readme_run(results, "hopper", "H"),
                         "an earlier build of its dataset (Demo now 0.60 / 0.80)")  # fmt: skip
    assert table.inspect(planned[1], results).state == "done"  # the shipped card's build


def test_it_runs_what_is_left_and_stops_at_the_first_failure(tmp_path, monkeypatch):
    """Missing runs fresh, partial ones with --resume, each with the wall time left; a run
    that stops (75, --max-wall) stops the table with its status; the README is regenerated
    after each finished run."""
    out = tmp_path / "table2"
    partial = out / "hopper-M" / "pail"
    partial.mkdir(parents=True)
    config = {"total_env_steps": 1_000_000, "n_envs": 32, "iterations_per_chunk": 3125}
    (partial / "run_config.json").write_text(json.dumps({"methods": {"pail": {"config": config}}}))
    calls, written = [], []

    def fake_run(argv):
        calls.append(argv)
        if len(calls) == 3:
            return 75
        a = dict(zip(argv[::2], argv[1::2], strict=False))
        _summary(pathlib.Path(a["--out"]), a["--methods"], a["--task"], a["--dataset"])
        return 0

    monkeypatch.setattr(run, "main", fake_run)
    monkeypatch.setattr(readme_tables, "main", lambda argv: written.append(argv) or 0)
    drawn = []
    monkeypatch.setattr(table_figures, "write_figures", lambda *a: drawn.append(a) or [])
    monkeypatch.setattr(table, "ROOT", tmp_path)
    common = ["--out", str(out), "--methods", "pail,mce_irl", "--readme", "R.md"]
    argv = ["--cells", "hopper-L,hopper-M", *common, "--max-wall", "3600"]
    assert table.main(argv) == 75
    assert [c[c.index("--out") + 1] for c in calls] == [
        str(out / "hopper-L" / "pail"), str(out / "hopper-M" / "pail"),
        str(out / "hopper-L" / "mce_irl"),
    ]  # fmt: skip
    assert "--resume" not in calls[0] and "--resume" in calls[1]
    assert all(float(c[c.index("--max-wall") + 1]) <= 3600 for c in calls)
    assert calls[0][calls[0].index("--seeds") + 1] == "5"
    assert written == [["--write", "R.md"]] * 2 and len(drawn) == 2
    calls.clear()
    flags = []  # --deterministic, --no-autotune: set once here (no backend may start first),
    # given to each run
    monkeypatch.setattr(cli, "xla_flag", lambda flag: flags.append(flag) or "")
    argv = ["--cells", "hopper-L,hopper-M", *common, "--deterministic", "--no-autotune"]
    assert table.main(argv) == 0  # goes on from there
    assert [c[c.index("--out") + 1] for c in calls] == [
        str(out / "hopper-L" / "mce_irl"), str(out / "hopper-M" / "mce_irl")
    ]  # fmt: skip
    assert flags == [cli.DETERMINISTIC_FLAG, cli.NO_AUTOTUNE_FLAG]
    assert all("--deterministic" in c and "--no-autotune" in c for c in calls)
    # a tree that tools/gpu_carry.py trimmed for a device call: the run, but no README or figures
    (tmp_path / table.TRIMMED).write_text("")
    calls.clear()
    assert table.main(["--cells", "hopper-H", *common]) == 0
    assert len(calls) == 2 and len(written) == 4 and len(drawn) == 4
    assert table.main(["--cells", "hopper-X"]) == 2  # not a cell: refused by the CLI


def test_another_query_budget_runs_the_methods_that_ask_queries_apart(
    tmp_path, monkeypatch, capsys
):
    """``--queries 1400`` (the paper's Table 3): PAIL, PEBBLE, BC-PEBBLE and AILP, each run
    given the budget; the README's 60-query PAIL run does not count and the README is left
    alone; a method that asks no queries is refused."""
    results, out = tmp_path / "results", tmp_path / "results" / "table3"
    slow = {"timing": {"pail": {"compile_s": 1100.0, "steady_env_steps_per_s": 12500.0}}}
    _summary(_readme_run(results, "hopper", "M"), "pail", "hopper", "M", extra=slow)  # 60 queries
    calls, written = [], []

    def fake_run(argv):
        calls.append(argv)
        a = dict(zip(argv[::2], argv[1::2], strict=False))
        _summary(pathlib.Path(a["--out"]), a["--methods"], a["--task"], a["--dataset"])
        return 0

    monkeypatch.setattr(run, "main", fake_run)
    monkeypatch.setattr(readme_tables, "main", lambda argv: written.append(argv) or 0)
    monkeypatch.setattr(table_figures, "write_figures", lambda *a: [])
    monkeypatch.setattr(table, "ROOT", tmp_path)
    argv = ["--cells", "hopper-M", "--out", str(out), "--queries", "1400"]
    monkeypatch.chdir(tmp_path)  # Table 2's folder, results/table2, is relative
    assert table.main([*argv, "--status"]) == 0
    status = capsys.readouterr().out
    assert "Table 2 at 1400 queries: 0 of 4 runs done" in status
    # until a run of its own finishes, its time is the README's 60-query run's: 1 100 s + 400 s
    assert "hopper-M/pail       missing   ~25 min" in status
    assert table.main(argv) == 0
    assert [(c[c.index("--methods") + 1], c[c.index("--queries") + 1]) for c in calls] == [
        ("pail", "1400"), ("pebble", "1400"), ("bc_pebble", "1400"), ("ailp", "1400")
    ]  # fmt: skip
    assert calls[0][calls[0].index("--out") + 1] == str(out / "hopper-M" / "pail")
    assert written == []
    assert table.main([*argv, "--methods", "mce_irl"]) == 2


def test_datasets_as_lanes_runs_a_tasks_cells_of_one_method_as_one_sweep(
    tmp_path, monkeypatch, capsys
):
    """``--datasets-as-lanes``: hopper's MCE-IRL L and M cells are one sweep (in its folder, the
    seeds as a list, each cell written by ``--cell-dirs``) and its H (no gradient penalty) a run
    alone, halfcheetah's M and H another sweep and its L (another configuration) a run alone,
    walker2d's L and H one while its M, begun as a run alone, goes on alone, and BC-PEBBLE's
    cells group as MCE-IRL's do (each lane writes its own demonstrations into its replay); a
    sweep that has started makes its cells partial and is resumed; the status names each run's
    sweep."""
    out = tmp_path / "table2"
    group, single = out / "hopper-LM" / "mce_irl", out / "walker2d-M" / "mce_irl"
    (group / "checkpoints" / "3").mkdir(parents=True)
    (single / "checkpoints" / "mce_irl" / "2").mkdir(parents=True)
    config = {"total_env_steps": 1_000_000, "n_envs": 32, "iterations_per_chunk": 3125}
    (group / "run_config.json").write_text(json.dumps({"config": config}))
    record = {"methods": {"mce_irl": {"config": config}}}
    (single / "run_config.json").write_text(json.dumps(record))
    calls = []

    def fake(kind):
        def main(argv):
            calls.append((kind, argv))
            at = lambda flag: argv[argv.index(flag) + 1]
            if kind == "run":
                _summary(pathlib.Path(at("--out")), at("--methods"), at("--task"), at("--dataset"))
            else:
                for d in at("--datasets").split(","):
                    cell = pathlib.Path(at("--cell-dirs").replace("{dataset}", d))
                    share = {"sweep": {"out": at("--out"), "share_s": 150.0}}
                    _summary(cell, at("--method"), at("--task"), d, extra=share)
            return 0

        return main

    monkeypatch.setattr(run, "main", fake("run"))
    monkeypatch.setattr(sweep, "main", fake("sweep"))
    monkeypatch.setattr(readme_tables, "main", lambda argv: 0)
    monkeypatch.setattr(table_figures, "write_figures", lambda *a: [])
    monkeypatch.setattr(table, "ROOT", tmp_path)
    cells = ",".join(f"{t}-{d}" for t in ("hopper", "walker2d", "halfcheetah") for d in "LMH")
    argv = ["--cells", cells, "--methods", "mce_irl,bc_pebble", "--out", str(out), "--readme",
            "R.md", "--datasets-as-lanes"]  # fmt: skip
    assert table.main([*argv, "--status"]) == 0
    runs_text, sweeps_text = capsys.readouterr().out.split("\n\nSweeps")
    lines = [line.split() for line in runs_text.splitlines()[2:]]
    state = {words[0]: " ".join(words[1:]) for words in lines}
    assert "table2/walker2d-LMH/bc_pebble: 3 runs, 15 lanes, ~" in sweeps_text
    assert state["hopper-M/mce_irl"] == (
        "partial 3/10 chunks, ~5 min left (lanes of table2/hopper-LM/mce_irl)"
    )
    assert state["hopper-H/mce_irl"] == "missing ~8 min"
    lanes = "(lanes of table2/halfcheetah-MH/mce_irl)"
    assert state["halfcheetah-H/mce_irl"] == f"missing ~8 min {lanes}"
    assert state["halfcheetah-L/mce_irl"] == "missing ~8 min"
    assert state["hopper-L/bc_pebble"] == "missing ~8 min (lanes of table2/hopper-LMH/bc_pebble)"
    assert state["walker2d-M/mce_irl"] == "partial 2/10 chunks, ~6 min left"
    assert table.main(argv) == 0
    assert [(kind, a[a.index("--task") + 1]) for kind, a in calls] == [
        ("sweep", "hopper"), ("run", "hopper"), ("sweep", "walker2d"), ("run", "walker2d"),
        ("run", "halfcheetah"), ("sweep", "halfcheetah"),
        # BC-PEBBLE's lanes each write their own demonstrations into the replay
        # (and its halfcheetah L, M and H share one configuration: no discriminator updates)
        ("sweep", "hopper"), ("sweep", "walker2d"), ("sweep", "halfcheetah"),
    ]  # fmt: skip
    first, hopper_h, pair, begun, alone, second = (argv for _, argv in calls[:6])
    assert first[first.index("--out") + 1] == str(group) and "--resume" in first
    assert first[first.index("--datasets") + 1] == "L,M"
    assert hopper_h[hopper_h.index("--dataset") + 1] == "H" and "--resume" not in hopper_h
    assert first[first.index("--seeds") + 1] == "0,1,2,3,4"
    assert first[first.index("--cell-dirs") + 1] == str(out / "hopper-{dataset}" / "mce_irl")
    assert pair[pair.index("--datasets") + 1] == "L,H"
    assert begun[begun.index("--out") + 1] == str(single) and "--resume" in begun
    assert second[second.index("--datasets") + 1] == "M,H" and "--resume" not in second
    assert alone[alone.index("--dataset") + 1] == "L"
    assert calls[-1][1][calls[-1][1].index("--datasets") + 1] == "L,M,H"
    assert table.main([*argv, "--status"]) == 0
    assert "18 of 18 runs done" in capsys.readouterr().out


def test_mce_irl_runs_in_pails_sweep_where_both_are_missing(tmp_path, monkeypatch):
    """``--datasets-as-lanes`` with PAIL and MCE-IRL (``methods.AS_LANE_OF``): the datasets both
    lack are one sweep of both methods (``--methods``, a cell folder per dataset and method),
    the rest each method's own; walker2d M's PAIL is done, so its MCE-IRL runs alone."""
    out = tmp_path / "table2"
    _summary(out / "walker2d-M" / "pail", "pail", "walker2d", "M")
    cells = ["walker2d-L", "walker2d-M", "walker2d-H"]
    runs = [table.inspect(r, tmp_path, readme_runs=False)
            for r in table.planned(cells, ["pail", "mce_irl"], out)]  # fmt: skip
    both, alone = table.group_runs(runs, out)
    assert [(r.method, r.dataset) for r in both] == [
        ("pail", "L"), ("pail", "H"), ("mce_irl", "L"), ("mce_irl", "H")
    ]  # fmt: skip
    assert {r.group for r in both} == {out / "walker2d-LH" / "pail+mce_irl"}
    assert [(r.method, r.dataset, r.group) for r in alone] == [("mce_irl", "M", None)]
    calls = []
    monkeypatch.setattr(sweep, "main", lambda argv: calls.append(argv) or 2)
    monkeypatch.setattr(table, "ROOT", tmp_path)
    argv = ["--cells", ",".join(cells), "--methods", "pail,mce_irl", "--out", str(out),
            "--datasets-as-lanes"]  # fmt: skip
    assert table.main(argv) == 2  # the fake sweep's status: the table stops there
    (first,) = calls
    at = lambda flag: first[first.index(flag) + 1]
    assert at("--methods") == "pail,mce_irl" and at("--datasets") == "L,H"
    assert at("--cell-dirs") == str(out / "walker2d-{dataset}" / "{method}")


def test_hoppers_three_datasets_are_one_unit_unless_a_sweep_of_two_was_begun(tmp_path):
    """hopper's H has no gradient penalty and its L and M one of 10: one unit all the same (the
    sweep runs H at a penalty scale of 0); a sweep of L and M begun earlier goes on as it began,
    with H apart."""
    runs = table.planned(["hopper-L", "hopper-M", "hopper-H"], ["mce_irl"], tmp_path)
    (unit,) = table.group_runs(runs, tmp_path)
    assert [r.dataset for r in unit] == ["L", "M", "H"]
    assert {r.group for r in unit} == {tmp_path / "hopper-LMH" / "mce_irl"}
    begun = tmp_path / "hopper-LM" / "mce_irl"
    begun.mkdir(parents=True)
    (begun / "run_config.json").write_text(json.dumps({"config": {
        "total_env_steps": 1_000_000, "n_envs": 32, "iterations_per_chunk": 3125}}))  # fmt: skip
    pair, alone = table.group_runs(runs, tmp_path)
    assert [r.dataset for r in pair] == ["L", "M"] and {r.group for r in pair} == {begun}
    assert [r.dataset for r in alone] == ["H"] and alone[0].group is None


def test_the_estimates_take_a_grouped_runs_rate_from_grouped_runs(tmp_path):
    """A run alone is estimated from the runs alone (compile 100 s + 5e6 steps at 12 500/s),
    lanes of a sweep from the lanes' share of their sweep's time."""
    _summary(tmp_path / "a", "mce_irl", "hopper", "L")
    _summary(tmp_path / "b", "mce_irl", "hopper", "M", extra={"sweep": {"share_s": 150.0}})
    done = [
        table.inspect(table.Run("hopper", d, "mce_irl", tmp_path / p), tmp_path)
        for d, p in (("L", "a"), ("M", "b"))
    ]
    alone = table.Run("walker2d", "M", "mce_irl", tmp_path / "c")
    lanes = table.Run("walker2d", "L", "mce_irl", tmp_path / "d", group=tmp_path / "g")
    left = table.estimates([*done, alone, lanes])
    assert left == {"walker2d-M/mce_irl": pytest.approx(500.0), "walker2d-L/mce_irl": 150.0}


def test_the_estimates_scale_the_other_kinds_rate_by_the_lanes_bench(tmp_path):
    """With no finished run of its own kind, lanes are estimated from the runs alone times the
    datasets-as-lanes bench's fraction (its newest GPU row: steady ratio over the datasets),
    and a run alone from lanes divided by it."""
    bench = tmp_path / "bench"
    bench.mkdir()
    row = {"datasets": "L,M,H", "wall_ratio_to_one_dataset": 1.5, "date": "2026-12-23"}
    rows = [{**row, "hardware": "gpu:NVIDIA H200"}, {**row, "hardware": "cpu:cpu, 2 cpus"}]
    rows += [{**row, "hardware": "gpu:NVIDIA H100", "date": "2026-12-01", "datasets": "L,M"}]
    rows += [{"hardware": "gpu:NVIDIA H200", "variant": "full"}]  # not a lanes row
    (bench / "hopper_datasets_gpu.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert table.lanes_factor(bench) == (0.5, "hopper_datasets_gpu.jsonl")
    assert table.lanes_factor(tmp_path / "none") == (1.0, None)
    _summary(tmp_path / "a", "mce_irl", "hopper", "L")  # 500 s alone
    _summary(tmp_path / "b", "ailp", "hopper", "M", extra={"sweep": {"share_s": 150.0}})
    done = [
        table.inspect(table.Run("hopper", d, m, tmp_path / p), tmp_path)
        for d, m, p in (("L", "mce_irl", "a"), ("M", "ailp", "b"))
    ]
    lanes = table.Run("walker2d", "L", "mce_irl", tmp_path / "d", group=tmp_path / "g")
    alone = table.Run("walker2d", "M", "ailp", tmp_path / "c")
    left = table.estimates([*done, lanes, alone], factor=0.5, methods_factor=0.8)
    assert left == {"walker2d-L/mce_irl": pytest.approx(250.0), "walker2d-M/ailp": 300.0}
    # MCE-IRL's lanes in PAIL's program (a folder of several methods): the methods bench's
    # fraction (1.6 for two methods: 0.8), from the run alone, or from the datasets' lanes
    row = {"methods": "pail,mce_irl", "wall_ratio_to_one_method": 1.6, "date": "2026-12-24"}
    (bench / "hopper_gpu_methods.jsonl").write_text(json.dumps(row | {"hardware": "gpu:H"}))
    assert table.lanes_factor(bench, kind="methods") == (0.8, "hopper_gpu_methods.jsonl")
    assert table.lanes_factor(bench) == (0.5, "hopper_datasets_gpu.jsonl")
    both = table.Run("walker2d", "H", "mce_irl", tmp_path / "e", group=tmp_path / "w-H" / "p+m")
    assert [table.run_kind(r) for r in (*done, lanes, both)] == [
        "alone", "datasets", "datasets", "methods"
    ]  # fmt: skip
    left = table.estimates([done[0], both], factor=0.5, methods_factor=0.8)
    assert left == {"walker2d-H/mce_irl": pytest.approx(400.0)}
    sweep = {"sweep": {"share_s": 150.0, "out": str(tmp_path / "hopper-LM" / "mce_irl")}}
    _summary(tmp_path / "f", "mce_irl", "hopper", "M", extra=sweep)
    lanes_done = table.inspect(table.Run("hopper", "M", "mce_irl", tmp_path / "f"), tmp_path)
    assert table.run_kind(lanes_done) == "datasets"
    left = table.estimates([lanes_done, both], factor=0.5, methods_factor=0.8)
    assert left == {"walker2d-H/mce_irl": pytest.approx(240.0)}  # 150 / 0.5 * 0.8


def test_the_readme_table_gains_a_column_per_finished_baseline(tmp_path):
    paper = json.loads(readme_tables.PAPER.read_text())
    results = tmp_path / "results"
    _summary(_readme_run(results, "hopper", "M"), "pail", "hopper", "M", (0.87, 0.09))
    before = readme_tables.locomotion_table(results, paper, NO_DATA)
    assert "MCE-IRL" not in before and "0.87 ± 0.09" in before
    _summary(results / "table2" / "hopper-M" / "mce_irl", "mce_irl", "hopper", "M", (0.4, 0.05))
    _summary(results / "table2" / "hopper" / "pebble", "pebble", "hopper", "M", (0.7, 0.1))
    after = readme_tables.locomotion_table(results, paper, NO_DATA).splitlines()
    assert "MCE-IRL (ours / paper)" in after[0] and "PEBBLE (ours / paper)" in after[0]
    assert "| 0.40 ± 0.05 / 0.45 ± 0.06 | 0.70 ± 0.10 / 0.78 ± 0.05 |" in after[2]
    # SSRR, the paper's Table 10: its paper number from there
    _summary(results / "table2" / "hopper-M" / "ssrr", "ssrr", "hopper", "M", (0.3, 0.02))
    last = readme_tables.locomotion_table(results, paper, NO_DATA).splitlines()
    assert last[0].endswith("| SSRR (ours / paper) | run |")
    assert "| 0.30 ± 0.02 / 0.32 ± 0.05 |" in last[2]


def test_the_readme_table_names_the_cells_run_under_an_earlier_preset(tmp_path):
    """A cell whose run's config differs from today's ``locomotion_preset`` (what ``make
    experiment`` runs now) is named under the table with the field, its value and today's;
    the evaluation points between chunk ends are not a difference."""
    paper = json.loads(readme_tables.PAPER.read_text())
    results = tmp_path / "results"
    run = lambda d, **config: _summary(
        _readme_run(results, "hopper", d), "pail", "hopper", d, config=config
    )
    run("L", eval_points=1)
    assert "earlier preset" not in readme_tables.locomotion_table(results, paper, NO_DATA)
    run("L", disc_grad_penalty=0.0)
    run("M", disc_grad_penalty=0.0)
    run("H", disc_grad_penalty=10.0)  # hopper H's preset has none (NO_GRAD_PENALTY)
    last = readme_tables.locomotion_table(results, paper, NO_DATA).splitlines()[-1]
    assert last == (
        "Run under an earlier preset, which differs from today's in: hopper L, hopper M: "
        "`disc_grad_penalty` 0.0 (today 10.0); hopper H: `disc_grad_penalty` 10.0 (today 0.0)."
    )


def test_the_readme_table_names_the_cells_run_on_an_earlier_build_of_their_dataset(tmp_path):
    """A cell's run that trained on another build of its dataset than the shipped one is named
    under the table with the two builds' Demo (avg / best): by the digest the run recorded
    (``demos_sha256``) against the shipped ``.npz``, else by its summary's Demo against the
    card's."""
    from experiments.demos import arrays_sha256

    paper = json.loads(readme_tables.PAPER.read_text())
    results, data = tmp_path / "results", tmp_path / "data"
    data.mkdir()
    card = {"demo_avg_first10": 0.5, "demo_best_first10": 0.8}
    arrays = {"obs": np.zeros((2, 3), np.float32)}
    for d in "LM":
        (data / f"hopper_{d}.json").write_text(json.dumps(card))
        np.savez(data / f"hopper_{d}.npz", **arrays)
    for d in "LMH":
        _summary(_readme_run(results, "hopper", d), "pail", "hopper", d, demos=(0.5, 0.8))
    assert "earlier build" not in readme_tables.locomotion_table(results, paper, data)
    # L: an older run (no digest) whose report saw another card; M: the digest of another build
    path = _readme_run(results, "hopper", "L") / "summary.json"
    s = json.loads(path.read_text())
    s["results"]["demo_avg"] = 0.4
    path.write_text(json.dumps(s))
    config = _readme_run(results, "hopper", "M") / "run_config.json"
    record = json.loads(config.read_text())
    config.write_text(json.dumps({**record, "demos_sha256": arrays_sha256(arrays)}))
    last = readme_tables.locomotion_table(results, paper, data).splitlines()[-1]
    assert last.endswith(": hopper L (0.40 / 0.80, now 0.50 / 0.80).")  # M's is the shipped file's
    config.write_text(json.dumps({**record, "demos_sha256": "0" * 64}))
    last = readme_tables.locomotion_table(results, paper, data).splitlines()[-1]
    assert last.endswith(
        "hopper L (0.40 / 0.80, now 0.50 / 0.80); hopper M (0.50 / 0.80, now 0.50 / 0.80)."
    )  # H has no card here: not compared
    # a run on the shipped build stopped before its last chunk is named beside the cell's
    progress = {"final_normalised_return": [0.61, 0.02], "env_steps": [1000, 9000],
                "total_env_steps": 10000, "complete": False}  # fmt: skip
    cut = results / "hopper-M-cut"
    cut.mkdir()
    shipped = {**record, "task": "hopper", "dataset": "M", "demos_sha256": arrays_sha256(arrays)}
    for name, config_of, progress_of in (
        ("another build", {"demos_sha256": "1" * 64}, {}),
        ("complete", {}, {"complete": True}),
        ("another task", {"task": "walker2d"}, {}),
    ):
        (cut / "run_config.json").write_text(json.dumps({**shipped, **config_of}))
        (cut / "progress.json").write_text(json.dumps({"pail": {**progress, **progress_of}}))
        last = readme_tables.locomotion_table(results, paper, data).splitlines()[-1]
        assert "unfinished" not in last, name
    (cut / "run_config.json").write_text(json.dumps(shipped))
    (cut / "progress.json").write_text(json.dumps({"pail": progress}))
    last = readme_tables.locomotion_table(results, paper, data).splitlines()[-1]
    assert last.endswith(
        "hopper M (0.50 / 0.80, now 0.50 / 0.80, unfinished on it: [`hopper-M-cut`]"
        "(results/hopper-M-cut/) 0.61 ± 0.02 at 9 000 of 10 000 env steps)."
    )


def test_iqm_and_its_stratified_bootstrap_interval():
    assert table_figures.iqm(np.arange(1.0, 9.0)) == 4.5  # mean of 3, 4, 5, 6
    assert table_figures.iqm([0.0, 1.0, 2.0, 3.0, 100.0]) == 2.0  # mean of 1, 2, 3
    assert table_figures.stratified_bootstrap_ci([np.full(5, 0.7), np.full(5, 0.7)]) == (
        pytest.approx(0.7),
        pytest.approx(0.7),
    )
    rng = np.random.default_rng(3)
    cells = [rng.normal(0.5, 0.2, 5), rng.normal(0.8, 0.1, 5), rng.normal(0.3, 0.3, 5)]
    lo, hi = table_figures.stratified_bootstrap_ci(cells, reps=500)
    assert lo < table_figures.iqm(np.concatenate(cells)) < hi
    assert (lo, hi) == table_figures.stratified_bootstrap_ci(cells, reps=500)  # seeded


def test_the_aggregate_counts_pebbles_run_in_each_cell_of_its_task(tmp_path):
    results, out = tmp_path / "results", tmp_path / "results" / "table2"
    _summary(out / "hopper-M" / "pail", "pail", "hopper", "M")
    _summary(out / "hopper" / "pebble", "pebble", "hopper", "M")
    for name in ("pail", "pebble"):
        for d in out.glob(f"*/{name}/summary.json"):
            s = json.loads(d.read_text())
            s["results"][name]["per_seed"] = [0.1, 0.2, 0.3, 0.4, 0.5]
            d.write_text(json.dumps(s))
    agg = table_figures.aggregate(table_figures.finished(results, out))
    assert agg["pail"]["cells"] == ["hopper-M"] and agg["pail"]["runs_of_seeds"] == 5
    assert agg["pebble"]["cells"] == ["hopper-H", "hopper-L", "hopper-M"]
    assert agg["pebble"]["runs_of_seeds"] == 15
    assert agg["pail"]["iqm"] == pytest.approx(0.3)


def test_max_lanes_splits_a_sweep_into_programs_that_fit(tmp_path, capsys):
    """``--max-lanes``: ant's L, M and H of PAIL and MCE-IRL (30 lanes at 5 seeds) become a
    sweep per dataset of both methods at 10 or 15, one method's runs apart where a dataset's
    two methods are already too many; a sweep begun whole goes on whole; the status sums each
    sweep's lanes and time; it is refused below 1 and without --datasets-as-lanes."""
    cells = ["ant-L", "ant-M", "ant-H"]
    runs = table.planned(cells, ["pail", "mce_irl"], tmp_path)
    (whole,) = table.group_runs(runs, tmp_path)
    assert len(whole) == 6 and whole[0].group == tmp_path / "ant-LMH" / "pail+mce_irl"
    for cap in (10, 15):
        parts = table.group_runs(runs, tmp_path, max_lanes=cap)
        assert [[(r.method, r.dataset) for r in p] for p in parts] == [
            [("pail", d), ("mce_irl", d)] for d in "LMH"
        ]  # fmt: skip
        assert [p[0].group.parent.name for p in parts] == ["ant-L", "ant-M", "ant-H"]
    parts = table.group_runs(runs, tmp_path, max_lanes=20, seeds=5)  # two datasets a part
    assert [table.unit_datasets(p) for p in parts] == [["L", "M"], ["H"]]
    parts = table.group_runs(runs, tmp_path, max_lanes=9)  # one method, one run a part
    assert [len(p) for p in parts] == [1] * 6 and all(p[0].group is None for p in parts)
    assert len(table.group_runs(runs, tmp_path, max_lanes=30)) == 1
    begun = tmp_path / "ant-LMH" / "pail+mce_irl"
    begun.mkdir(parents=True)
    (begun / "run_config.json").write_text(json.dumps({"config": {
        "total_env_steps": 1_000_000, "n_envs": 32, "iterations_per_chunk": 3125}}))  # fmt: skip
    (unit,) = table.group_runs(runs, tmp_path, max_lanes=10)
    assert len(unit) == 6 and unit[0].group == begun
    parts = table.group_runs(runs[:2] + runs[3:5], tmp_path / "x", max_lanes=10)
    text = table.status_text([r for p in parts for r in p], seeds=5)
    assert "Sweeps (one program each" in text and ": 2 runs, 10 lanes, ~" in text
    for argv, why in ((["--max-lanes", "0", "--datasets-as-lanes"], "at least 1"),
                      (["--max-lanes", "10"], "give both")):  # fmt: skip
        assert table.main(["--status", *argv]) == 2
        assert why in capsys.readouterr().err
