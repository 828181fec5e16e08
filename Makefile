# Quickstart: `make demo` (set up + run the main job), `make test` (set up + run the tests).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
# The CPU build of torch; pyproject keeps a loose range for users elsewhere.
TORCH := torch==2.13.0

.PHONY: setup test lint bench demo clean

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q $(TORCH)
	$(BIN)/pip install -q -e '.[test]'
	touch $@

setup: $(BIN)/.installed

test: setup
	$(BIN)/ruff check tornadodrone tests benchmarks
	$(BIN)/pytest -q

lint: setup
	$(BIN)/ruff check tornadodrone tests benchmarks

bench: setup
	$(BIN)/python benchmarks/bench_world.py

demo: setup
	$(BIN)/tornado bench

clean:
	rm -rf $(VENV) build *.egg-info
