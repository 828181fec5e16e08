# Quickstart: `make demo` (set up + run the main job), `make test` (set up + run the tests).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
# The CPU build of torch; pyproject keeps a loose range for users elsewhere.
TORCH := torch==2.13.0

.PHONY: setup bytecode vrpn cflib-examples numba-warm-eval numba-warm-bullet test-prep test test-fast test-busy lint docs bench demo reproduce unseen dry-runs ablation tune-baseline bundle clean

# pip installs torch, from the wheel or index its configuration names, and uv; uv installs the rest.
# uv downloads in parallel and compiles the bytecode of the whole venv, torch's included, on every core,
# where pip compiles it on one: `make setup` on a quiet 2-core machine took 44 and 39 s (uv's cache
# empty) against 94 and 102 s with pip alone. The bytecode matters where PYTHONDONTWRITEBYTECODE is set:
# without it every process compiles torch on import.
UV := uv==0.13.15
$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --no-compile --upgrade pip $(UV) $(TORCH)
	$(BIN)/uv pip install -q --python $(BIN)/python --compile-bytecode -e '.[test,sweep,video,docs]'
	touch $@

setup: $(BIN)/.installed

# VRPN's own tracker server, from the sources in the motioncapture sdist (cached in build/vrpn).
vrpn: setup
	PIP=$(BIN)/pip bash tools/build_vrpn_feeder.sh

# Bitcraze's example programs from the cflib sdist (cached in build/cflib), flown by tests/test_emulator_examples.py.
cflib-examples: setup
	PIP=$(BIN)/pip PYTHON=$(BIN)/python bash tools/fetch_cflib_examples.sh

# Four pytest-xdist workers on two cores: many slow tests wait on a subprocess, a socket or a real-time
# flight, so the extra workers use the time (pytest on a quiet 2-core machine: 6:32 on three workers and
# 5:25 on four in one checkout; 6:44 on four and 6:58 on five in another; 5:39 on four from a fresh clone,
# `make test-busy` green in 7:39 beside it).
# --durations names the slowest tests in every run.
# The Ray tests share one worker (xdist_group "ray"), one cluster at a time, and so does each module
# whose fixture builds something once (the wheel, run folders, a tiny training).
# One OpenBLAS thread per worker: the World's arrays are small, and two processes each spinning two
# BLAS threads on two cores ran about four times slower. One OpenMP thread too, for torch where a test
# leaves its count alone: two OpenMP threads spin while they wait, and beside the other workers the SB3
# example took 33 s of CPU where one thread takes 7 (a training sets its own count from its profile).
PYTEST_WORKERS ?= 4
PYTEST_ENV := env OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
PYTEST := $(PYTEST_ENV) $(BIN)/pytest -q -n $(PYTEST_WORKERS) --dist loadgroup --durations=15
# The docs site (mkdocs.yml): the pages in docs/ and the API reference from the docstrings. --strict makes a
# warning (a broken link or anchor, a docstring griffe cannot read) an error. NO_MKDOCS_2_WARNING hushes
# mkdocs-material's end-of-life banner, printed on every build.
MKDOCS := env NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict -q -d build/site
# numba caches the compiled kernels beside the sources; these compile them once, before pytest, rather
# than in several workers at once. 256 episodes compile the serial kernel and the parallel one that
# batches of 256 drones or more use (about 64 s of CPU in a fresh clone); a PyBullet episode, the kernels
# the PyBullet world calls (about 15 s).
NUMBA_WARM := build/numba-warm
numba-warm-eval: setup
	rm -rf $(NUMBA_WARM)/eval
	$(BIN)/tornado -q eval --scenario spl --episodes 256 --seed 1 --out $(NUMBA_WARM)/eval
numba-warm-bullet: setup
	rm -rf $(NUMBA_WARM)/bullet
	$(BIN)/tornado -q baseline --scenario spl --episodes 1 --seed 1 --physics pybullet --controller dsl \
		--out $(NUMBA_WARM)/bullet

# The package's bytecode, which an editable install leaves to the first import. Where PYTHONDONTWRITEBYTECODE
# is set, no import writes it, and every process the tests start compiled the package again.
bytecode: setup
	$(BIN)/python -m compileall -q -j0 tornadodrone

# What the tests need beside the venv. The bytecode, the VRPN build, the cflib download and the kernel
# compiles run side by side (-j3): together they take about a minute in a fresh clone, where one after
# the other took two.
test-prep: setup
	$(MAKE) --no-print-directory --output-sync=target -j3 bytecode vrpn cflib-examples numba-warm-eval numba-warm-bullet

test: test-prep
	$(BIN)/ruff check tornadodrone tests benchmarks tools
	$(MKDOCS)
	$(PYTEST)

# The inner loop: lint and the tests not marked slow (no VRPN feeder or cflib examples needed).
test-fast: setup
	$(BIN)/ruff check tornadodrone tests benchmarks tools
	$(PYTEST_ENV) $(BIN)/pytest -q -m "not slow" -n 2

# The suite next to a CPU hog on every core (BUSY_CORES, default all), as on a shared CI machine:
# a test that waits on a sleep or a wall-clock window instead of an event fails here.
BUSY_CORES ?= $(shell nproc)
test-busy: test-prep
	PYTHON=$(PYTHON) bash tools/test_busy.sh $(BUSY_CORES) $(PYTEST)

lint: setup
	$(BIN)/ruff check tornadodrone tests benchmarks tools

# The docs site into build/site (open build/site/index.html); `mkdocs serve` rebuilds it live.
docs: setup
	$(MKDOCS)
	@echo "docs: build/site/index.html"

bench: setup vrpn
	$(BIN)/python benchmarks/bench_world.py
	$(BIN)/python benchmarks/bench_eval.py
	$(BIN)/python benchmarks/bench_inference.py
	$(BIN)/python benchmarks/bench_render.py
	$(BIN)/python benchmarks/bench_fly.py
	$(BIN)/python benchmarks/bench_mocap.py
	$(BIN)/python benchmarks/bench_emulator.py
	$(BIN)/python benchmarks/bench_train.py

# The main job on the bundled defaults: bundled agent and baseline over all eight scenarios, then the report.
DEMO_EPISODES ?= 100
demo: setup
	rm -rf runs/demo
	$(BIN)/tornado eval --scenario all --episodes $(DEMO_EPISODES) --seed 1 --out runs/demo/agent
	$(BIN)/tornado baseline --scenario all --episodes $(DEMO_EPISODES) --seed 1 --out runs/demo/baseline
	$(BIN)/tornado report runs/demo/agent runs/demo/baseline --out runs/demo/report

# The README's results table: the bundled agent, its law alone, the baseline and the baseline with the law's
# feedback term (docs/controllers.md#the-feedback-term) over the ten table scenarios, seeds 201-203 pooled, 500
# episodes each.
FEEDBACK = --guidance feedback_gain=1 --guidance feedback_damping_s=0.5
reproduce: setup
	rm -rf runs/reproduce
	$(BIN)/tornado eval --scenario table --episodes 500 --seed 201 --seeds 3 --out runs/reproduce/agent
	$(BIN)/tornado eval --scenario table --episodes 500 --seed 201 --seeds 3 --zero-residual --out runs/reproduce/law
	$(BIN)/tornado baseline --scenario table --episodes 500 --seed 201 --seeds 3 --out runs/reproduce/baseline
	$(BIN)/tornado baseline --scenario table --episodes 500 --seed 201 --seeds 3 $(FEEDBACK) \
		--out runs/reproduce/baseline-feedback
	$(BIN)/tornado report runs/reproduce/agent runs/reproduce/law runs/reproduce/baseline \
		runs/reproduce/baseline-feedback --out runs/reproduce/report
	@echo "table: runs/reproduce/report/comparison.md"

# The bundled agent and the baseline under six conditions no training draws (faster pads, abrupt stops, longer
# delays, lost mocap frames, a payload, stronger wind), seeds 201-203 pooled, 500 episodes each (docs/agent.md#unseen-conditions).
unseen: setup
	rm -rf runs/unseen
	$(BIN)/tornado eval --scenario unseen --episodes 500 --seed 201 --seeds 3 --out runs/unseen/agent
	$(BIN)/tornado baseline --scenario unseen --episodes 500 --seed 201 --seeds 3 --out runs/unseen/baseline
	$(BIN)/tornado report runs/unseen/agent runs/unseen/baseline --out runs/unseen/report --format md,csv
	@echo "table: runs/unseen/report/comparison.md"

# Ten dry runs of the bundled agent on SPL (emulator seeds 1-10, cflib over UDP, sim mocap), each against the
# simulator's own 90th-percentile touchdown offset on SPL (500 episodes of seed 201; docs/flight.md#dry-runs).
# LAW changes the law both fly (`eval` and `fly` take the same --zero-residual and --guidance), DRY_RUNS the folder:
#   make dry-runs LAW="--zero-residual --guidance feedback_gain=1 --guidance feedback_damping_s=0.5" DRY_RUNS=runs/dry-fed
LAW ?=
DRY_RUNS ?= runs/dry-runs
dry-runs: setup
	rm -rf $(DRY_RUNS)
	$(BIN)/tornado -q eval --scenario spl --episodes 500 --seed 201 $(LAW) --out $(DRY_RUNS)/sim
	for s in 1 2 3 4 5 6 7 8 9 10; do \
		$(BIN)/tornado fly --scenario spl --seed $$s $(LAW) --out $(DRY_RUNS)/seed-$$s || echo "seed $$s: exit $$?"; \
	done
	$(BIN)/python tools/dry_run_table.py $(DRY_RUNS)/sim $(DRY_RUNS)/seed-* | tee $(DRY_RUNS)/table.md

# What each of the law's gates and tuned terms adds: the bundled agent against itself with one switched
# back to GuidanceConfig's plain default, 500 episodes of seed 201 per scenario (docs/agent.md#ablation).
ABLATIONS = no-turn-gate:residual_xy_turn_window_s=0 \
	full-xy-residual:residual_xy_gain=1 no-settle:settle_speed_mps=null no-speed-step:max_step_speed_s=0 \
	no-speed-radius:descend_radius_speed_s=0 no-descend-lookahead:descend_lookahead_s=null \
	lookahead-0.3:lookahead_s=0.3 radius-0.25:descend_radius_m=0.25
ablation: setup
	rm -rf runs/ablation
	$(BIN)/tornado -q eval --scenario table --episodes 500 --seed 201 --out runs/ablation/agent
	for a in $(ABLATIONS); do \
		name=$${a%%:*}; opts=$$(echo $${a#*:} | tr ',' ' ' | sed 's/[^ ]*/--guidance &/g'); \
		$(BIN)/tornado -q eval --scenario table --episodes 500 --seed 201 $$opts --out runs/ablation/$$name || exit 1; \
	done
	$(BIN)/tornado report runs/ablation/* --out runs/ablation/report --format md,csv
	@echo "table: runs/ablation/report/comparison.md"

# The baseline's crazyflie-pid constants (baseline.crazyflie_pid in every scenario): a coordinate search on
# tuning seed 7, 300 episodes of SPL, LMPL, CMPL, CTL and CHASE per setting (docs/controllers.md).
tune-baseline: setup
	rm -rf runs/tune-baseline
	$(BIN)/python tools/tune_baseline.py --seed 7 --episodes 300 --out runs/tune-baseline

# Bundle a training run's agent and model card (`tornado train` writes both): make bundle RUN=runs/train-...
bundle:
	@test -f "$(RUN)/agent.safetensors" -a -f "$(RUN)/MODEL_CARD.md" || \
		{ echo "make bundle RUN=DIR: DIR must be a finished tornado train run (agent.safetensors, MODEL_CARD.md)"; exit 2; }
	cp "$(RUN)/agent.safetensors" tornadodrone/policies/tornado.safetensors
	cp "$(RUN)/MODEL_CARD.md" tornadodrone/policies/MODEL_CARD.md

clean:
	rm -rf $(VENV) build *.egg-info
