# The project's two commands: `make demo` and `make test`. Both create the virtual environment first.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= egl

.PHONY: demo test lint bench install clean

$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	# The pinned versions verified here (constraints.txt): torch first, as the CPU build on this disk.
	$(BIN)/pip install --quiet -c constraints.txt torch
	# franky-sim: the Franka driver's tests run against a libfranka-protocol server (tests/robot/franky_sim.py).
	$(BIN)/pip install --quiet -c constraints.txt -e ".[test,lint,franky-sim]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/cfpred pipeline --out demo --profile quick

# Two workers, one per core, then the tests that need both cores, alone (`pytest` alone runs all serially).
test: $(STAMP)
	$(BIN)/python -m pytest -n 2 -m "not two_cores"
	$(BIN)/python -m pytest -m two_cores

# The style and type gates CI runs before the tests (also in .pre-commit-config.yaml).
lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks
	$(BIN)/mypy src

bench: $(STAMP)
	$(BIN)/python benchmarks/env_speed.py
	$(BIN)/python benchmarks/gvf_speed.py
	$(BIN)/python benchmarks/online_speed.py
	$(BIN)/python benchmarks/pixel_speed.py
	$(BIN)/python benchmarks/core_sharing.py
	$(BIN)/python benchmarks/learner_placement.py
	$(BIN)/python benchmarks/collect_speed.py

clean:
	rm -rf $(VENV) demo .pytest_cache
