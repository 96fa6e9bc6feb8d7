# The project's two commands: `make demo` and `make test`. Both create the virtual environment first.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= egl

.PHONY: demo test lint bench install clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	# The CPU build of PyTorch that lies on this machine's disk; a looser pin pulls a multi-GB CUDA build.
	$(BIN)/pip install --quiet torch==2.13.0
	# The JAX build and the Ray verified here (CPU); pyproject keeps ranges for users elsewhere.
	$(BIN)/pip install --quiet jax==0.10.2 jaxlib==0.10.2 sbx-rl==0.28.0 ray==2.61.0
	# franky-sim: the Franka driver's tests run against a libfranka-protocol server (tests/robot/franky_sim.py).
	$(BIN)/pip install --quiet -e ".[test,lint,franky-sim]"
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

clean:
	rm -rf $(VENV) demo .pytest_cache
