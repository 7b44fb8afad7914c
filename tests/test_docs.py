"""The README is for users: short, current, and it points at nothing a user does not have."""

import json
import pathlib
import subprocess

from experiments import readme_tables

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_readme_results_block_is_generated_from_results():
    assert readme_tables.main(["--check", str(ROOT / "README.md")]) == 0
    block = readme_tables.tables()
    assert "| PAIL |" in block and "results/hopper-M/" in block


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
