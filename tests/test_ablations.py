"""``experiments.ablations`` (``make ablations``): Figure 5's studies, their commands, states and
report, with ``experiments.run.main`` and ``experiments.sweep.main`` standing in (nothing
trains here)."""

import json
import math
import pathlib

from experiments import ablations, run, sweep


def _fake(calls: list, stop_at: str | None = None):
    """``main`` stand-ins that write what a finished run (``summary.json``) or sweep
    (``report.json``) writes, the normalised return a function of the setting; the study
    ``stop_at`` stops (75) the first time."""
    stopped = []

    def main(kind):
        def go(argv):
            calls.append((kind, argv))
            at = lambda flag: argv[argv.index(flag) + 1]
            out = pathlib.Path(at("--out"))
            out.mkdir(parents=True, exist_ok=True)
            (out / "run_config.json").write_text("{}")
            if out.name == stop_at and not stopped:
                stopped.append(out.name)
                return 75
            if kind == "run":
                x = float(out.name.removeprefix("queries").removeprefix("demos")) / 100
                result = {"final_normalised_return": [x, 0.01], "per_seed": [x] * 5}
                (out / "summary.json").write_text(json.dumps({"results": {"pail": result}}))
            else:
                betas = sorted({float(v) for v in at("--values").split(",")})
                rows = [
                    {"beta": b, "normalised return": [0.3 if math.isinf(b) else 0.9, 0.05],
                     "normalised return per seed": [0.9] * 5}
                    for b in betas
                ]  # fmt: skip
                (out / "report.json").write_text(json.dumps({"rows": rows}))
            return 0

        return go

    return main


def test_the_studies_run_in_order_resume_and_are_drawn(tmp_path, monkeypatch, capsys):
    """The two beta sweeps first (each value x each seed as lanes, the cell's beta 7 among
    them, ``noaug`` with ``aug_m=0``), then a run per query budget and per demonstration count;
    a study cut off (75) stops the call and is resumed by the next; the report's panels take the
    preset from the beta sweep's lane at the cell's beta."""
    calls: list = []
    fake = _fake(calls, stop_at="queries5")
    monkeypatch.setattr(run, "main", fake("run"))
    monkeypatch.setattr(sweep, "main", fake("sweep"))
    argv = ["--out", str(tmp_path), "--seeds", "2"]
    assert ablations.main(argv) == 75
    names = [pathlib.Path(a[a.index("--out") + 1]).name for _, a in calls]
    assert names == ["beta", "noaug", "queries2", "queries5"]
    beta = calls[0][1]
    assert beta[beta.index("--values") + 1] == "1,1,3,3,7,7,15,15,30,30,50,50,inf,inf"
    assert beta[beta.index("--seeds") + 1] == "0,1,0,1,0,1,0,1,0,1,0,1,0,1"
    noaug = calls[1][1]
    assert noaug[noaug.index("--values") + 1] == "7,7,inf,inf" and "aug_m=0" in noaug
    assert calls[3][1][calls[3][1].index("--queries") + 1] == "5"
    assert (tmp_path / "fig5.png").exists()  # drawn after each finished study
    status = ablations.status_text("walker2d", "M", 2, tmp_path)
    assert "3 of 10 studies done" in status and "queries5   run      2 lanes  partial" in status
    calls.clear()
    assert ablations.main(argv) == 0
    assert [(k, "--resume" in a) for k, a in calls][:2] == [("run", True), ("run", False)]
    assert calls[-1][1][calls[-1][1].index("--set") + 1] == "n_demos=30"
    drawn = json.loads((tmp_path / "fig5.json").read_text())
    assert [p[0] for p in drawn["components"]] == [
        "PAIL", "w/o reweighting", "w/o aug.", "w/o both"
    ]  # fmt: skip
    assert drawn["components"][1][1] == 0.3
    assert [p[0] for p in drawn["queries"]] == ["2", "5", "10", "20", "40", "60"]
    assert drawn["queries"][-1][1] == 0.9  # 60 queries: the preset, the beta sweep's lane at 7
    assert [p[0] for p in drawn["demos"]] == ["5", "10", "20", "30"]
    assert "| queries | 20 | 0.20 ± 0.01 |" in (tmp_path / "table.md").read_text()
    assert ablations.main([*argv, "--report"]) == 0
    assert ablations.main(["--task", "gridworld", "--out", str(tmp_path)]) == 2
    assert "locomotion cell" in capsys.readouterr().err


def test_the_beta_sweep_runs_in_parts_that_fit_a_machine(tmp_path, monkeypatch):
    """At 5 seeds beta's 7 values are 35 lanes: three sweeps of at most ``MAX_LANES`` (15), the
    cell's beta 7 in the first; the report merges the parts that finished."""
    names = [(s.name, s.values) for s in ablations.studies("walker2d", "M", 5)[:4]]
    assert names == [("beta-1", (1.0, 3.0, 7.0)), ("beta-2", (15.0, 30.0, 50.0)),
                     ("beta-3", (math.inf,)), ("noaug", (7.0, math.inf))]  # fmt: skip
    calls: list = []
    fake = _fake(calls, stop_at="beta-3")
    monkeypatch.setattr(run, "main", fake("run"))
    monkeypatch.setattr(sweep, "main", fake("sweep"))
    assert ablations.main(["--out", str(tmp_path)]) == 75
    assert [pathlib.Path(a[a.index("--out") + 1]).name for _, a in calls] == [
        "beta-1", "beta-2", "beta-3"
    ]  # fmt: skip
    first = calls[0][1]
    assert first[first.index("--values") + 1] == ",".join(["1"] * 5 + ["3"] * 5 + ["7"] * 5)
    found = ablations.results("walker2d", "M", tmp_path)
    assert sorted(found["beta"], key=float) == ["1", "3", "7", "15", "30", "50"]
    assert "inf" not in found["beta"]  # beta-3 was cut off
    assert ablations.panels("walker2d", "M", found)["components"][0][0] == "PAIL"
