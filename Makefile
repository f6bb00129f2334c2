# Two commands do everything on a fresh machine: `make run` (the main job) and `make test`.
# Both create the virtual environment and install the package first.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
export MUJOCO_GL ?= egl

.PHONY: setup run test mutation bench clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	@echo "Installing torch 2.13.0 (the CPU build on this machine's disk; any other torch release pulls a multi-GB CUDA build)"
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e ".[train,octomap,video,dev]"
	touch $(STAMP)

run: setup
	$(VENV)/bin/awesomedog evaluate --policy expert --track course --episodes 1 --seed 0

test: setup
	$(PY) -m pytest -q

# Deliberate small bugs, one at a time: each must fail a test (benchmarks/mutation_check.py; about 30 s).
mutation: setup
	$(PY) benchmarks/mutation_check.py

bench: setup
	$(PY) benchmarks/env_throughput.py
	$(PY) benchmarks/mapping.py
	$(PY) benchmarks/gait_tracking.py
	$(PY) benchmarks/lap_tracking.py

clean:
	rm -rf $(VENV) build *.egg-info
