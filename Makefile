# pail-jax: every target creates .venv and installs the project (pip install -e .[dev], versions
# locked by constraints.txt) if needed.
PY      ?= python3
VENV    := .venv
PYTHON  := $(VENV)/bin/python
STAMP   := $(VENV)/.installed
CLI     := $(VENV)/bin/pail-jax
TASK    ?= gridworld
DATASET ?= M
SEEDS   ?= 5
METHOD  ?=
STEPS   ?=
RESUME  ?=
MAX_WALL ?=
LABELLER ?=
TEACHER ?=
LABELS  ?=
# DETERMINISTIC=1: on a GPU the same run from every fresh compile (--deterministic, ~1.5x slower)
DETERMINISTIC ?=
# NO_AUTOTUNE=1: on a GPU no autotuning (--no-autotune): repeated a run; 1.00x-2.37x slower
NO_AUTOTUNE ?=
TEST_WORKERS ?= 2

.PHONY: setup lock experiment experts demos table ablations test browser lint format bench bench-compile bench-envs bench-costs clean

# The MuJoCo stack of the committed GPU results; everything else as pip resolves it today.
LOCK_PINS ?= mujoco==4.0.1 mujoco-mjx==3.17.0 dm-control==1.0.52

$(STAMP): pyproject.toml constraints.txt
	test -x $(PYTHON) || $(PY) -m venv $(VENV)
	$(PYTHON) -m pip install -q --upgrade pip
	$(PYTHON) -m pip install -q -c constraints.txt -e '.[dev]'
	touch $(STAMP)

setup: $(STAMP)

# Re-resolve every dependency in a scratch venv and write constraints.txt (then commit it).
lock:
	rm -rf .lock-venv && $(PY) -m venv .lock-venv
	.lock-venv/bin/python -m pip install -q --upgrade pip
	.lock-venv/bin/python -m pip install -q -e '.[dev]' $(LOCK_PINS)
	{ sed -n '/^#/p' constraints.txt; .lock-venv/bin/python -m pip freeze --exclude-editable | \
		grep -v '^#'; } > constraints.new && mv constraints.new constraints.txt
	rm -rf .lock-venv

# A task that ships expert snapshots instead of datasets (experiments/data/experts/<task>) has
# its datasets rebuilt on CPU first.
experiment: $(STAMP)
	@if [ ! -f experiments/data/$(TASK)_$(DATASET).npz ] && [ -d experiments/data/experts/$(TASK) ]; then \
		echo "building experiments/data/$(TASK)_*.npz from experiments/data/experts/$(TASK)"; \
		$(CLI) demos --task $(TASK) || exit 1; fi
	$(CLI) run --task $(TASK) --dataset $(DATASET) --seeds $(SEEDS) \
		$(if $(METHOD),--methods $(METHOD)) $(if $(STEPS),--steps $(STEPS)) $(if $(RESUME),--resume) \
		$(if $(MAX_WALL),--max-wall $(MAX_WALL)) $(if $(LABELLER),--labeller $(LABELLER)) $(if $(TEACHER),--teacher $(TEACHER)) \
		$(if $(LABELS),--labels $(LABELS)) $(if $(DETERMINISTIC),--deterministic) $(if $(NO_AUTOTUNE),--no-autotune)

experts: $(STAMP)
	$(CLI) experts --task $(TASK) $(if $(STEPS),--steps $(STEPS)) \
		$(if $(RESUME),--resume) $(if $(MAX_WALL),--max-wall $(MAX_WALL))

demos: $(STAMP)
	$(CLI) demos --task $(TASK)

# Table 2: every cell and method (experiments.table); STATUS=1 only says what is done and left;
# LANES=1 runs a task's datasets of one method (MCE-IRL's beside PAIL's) as lanes of one program;
# QUERIES=1400 the paper's Table 3 (the methods that ask queries, into results/table2-queries1400/).
CELLS   ?=
STATUS  ?=
LANES   ?=
QUERIES ?=
# MAX_LANES=N (with LANES=1): no program of more than N lanes (runs x seeds), so each fits a machine
MAX_LANES ?=
table: $(STAMP)
	$(CLI) table $(if $(STATUS),--status) $(if $(CELLS),--cells $(CELLS)) \
		$(if $(METHOD),--methods $(METHOD)) $(if $(MAX_WALL),--max-wall $(MAX_WALL)) \
		$(if $(LANES),--datasets-as-lanes) $(if $(QUERIES),--queries $(QUERIES)) \
		$(if $(MAX_LANES),--max-lanes $(MAX_LANES)) $(if $(DETERMINISTIC),--deterministic) $(if $(NO_AUTOTUNE),--no-autotune)

# Figure 5: PAIL's ablations on walker2d M (experiments.ablations); STATUS=1 says what is done and
# left, REPORT=1 only redraws results/ablations/<task>-<dataset>/fig5.png and table.md.
REPORT  ?=
ablations: $(STAMP)
	$(CLI) ablations $(if $(STATUS),--status) $(if $(REPORT),--report) \
		$(if $(filter-out gridworld,$(TASK)),--task $(TASK)) --dataset $(DATASET) \
		$(if $(MAX_WALL),--max-wall $(MAX_WALL)) $(if $(DETERMINISTIC),--deterministic) $(if $(NO_AUTOTUNE),--no-autotune)

# pytest-xdist workers, one test file each at a time: XLA's CPU compiles (most of the suite's
# time) use about one core each, so two workers halve the wall time on the 2-core CI machine.
test: $(STAMP) browser
	$(PYTHON) -m pytest tests -n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder --durations=20

# The labelling page's tests drive Debian's Chromium through chromedriver and render MuJoCo
# clips through EGL (Mesa's software renderer): installed here when missing and apt-get is
# usable (root, or sudo without a password); otherwise those tests are skipped (unless PAIL_JAX_REQUIRE_BROWSER=1, as
# .ci/run sets it).
BROWSER_PKGS := chromium chromium-driver libegl1 libegl-mesa0 libgl1-mesa-dri
browser:
	@if ! command -v chromium >/dev/null || ! command -v chromedriver >/dev/null || \
		! { ldconfig -p 2>/dev/null || /sbin/ldconfig -p; } | grep -q libEGL_mesa; then \
		if [ "$$(id -u)" = 0 ]; then SUDO=; elif sudo -n true 2>/dev/null; then SUDO=sudo; \
		else SUDO=none; fi; \
		if [ "$$SUDO" != none ] && command -v apt-get >/dev/null; then \
			echo "installing $(BROWSER_PKGS) for the labelling page's tests"; \
			$$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install \
				-y -qq --no-install-recommends $(BROWSER_PKGS) >/dev/null; \
		else echo "note: no chromium/chromedriver/EGL ($(BROWSER_PKGS)): the page's tests are skipped"; fi; \
	fi

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: $(STAMP)
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

bench: $(STAMP)
	$(PYTHON) -m experiments.bench --task $(TASK) --brax

# A run's two programs compiled with no persistent cache, an empty one and a warm one.
bench-compile: $(STAMP)
	$(PYTHON) -m experiments.bench_compile --task $(TASK)

# One discriminator and one SAC update: XLA's flops and bytes against their time, 1 and 5 lanes.
bench-costs: $(STAMP)
	$(PYTHON) -m experiments.update_costs --task $(TASK)

# n = 4096 on one core: XLA's 2-thread CPU pool deadlocks there (experiments/bench_envs.py).
bench-envs: $(STAMP)
	$(PYTHON) -m experiments.bench_envs --n 1,16,256
	$(PYTHON) -m experiments.bench_envs --n 4096 --one-core

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
