# Two commands do everything on a fresh machine: `make run` (the main job) and `make test`.
# Both create the virtual environment and install the package first.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
export MUJOCO_GL ?= egl

.PHONY: setup run test lint format readme-check mutation bench lock clean

# Exact versions from constraints.txt (the ones the stored results were measured with); `make lock` upgrades them.
CONSTRAINTS := constraints.txt
EXTRAS := train,octomap,video,zoo,distributed,viz,dev

setup: $(STAMP)

$(STAMP): pyproject.toml $(CONSTRAINTS)
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	@echo "Installing torch first, as pinned in $(CONSTRAINTS) (the CPU build on this machine's disk; any other torch release pulls a multi-GB CUDA build)"
	$(PY) -m pip install --quiet -c $(CONSTRAINTS) torch
	$(PY) -m pip install --quiet -c $(CONSTRAINTS) -e ".[$(EXTRAS)]"
	touch $(STAMP)

run: setup
	$(VENV)/bin/awesomedog evaluate --policy expert --track course --episodes 1 --seed 0

test: setup lint
	$(PY) -m pytest -q

# ruff: the linter and the formatter, configured in pyproject.toml ([tool.ruff]).
lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: setup
	$(VENV)/bin/ruff check --fix .
	$(VENV)/bin/ruff format .

# Every command of README.md, run in a scratch copy of the checkout with tiny budgets, each rewrite and skip
# listed with its reason (benchmarks/readme_commands.py; --list shows them without running; about 1.5 min on 2 cores).
readme-check: setup
	$(PY) benchmarks/readme_commands.py

# Deliberate small bugs, one at a time: each must fail a test (benchmarks/mutation_check.py; about 30 s).
mutation: setup
	$(PY) benchmarks/mutation_check.py

bench: setup
	$(PY) benchmarks/env_throughput.py
	$(PY) benchmarks/mapping.py
	$(PY) benchmarks/raycast.py
	$(PY) benchmarks/gait_tracking.py
	$(PY) benchmarks/lap_tracking.py

# Upgrade the pins: install the newest releases pyproject.toml allows in a scratch venv (torch stays
# at its pin) and rewrite each `name==version` line of constraints.txt with what was installed.
# Then: `make setup`, re-measure the headline results (docs/ecosystem.md, "Pinned versions"), `make test`, commit.
LOCK_VENV := .venv-lock
lock:
	rm -rf $(LOCK_VENV)
	python3 -m venv $(LOCK_VENV)
	$(LOCK_VENV)/bin/python -m pip install --quiet --upgrade pip
	$(LOCK_VENV)/bin/python -m pip install --quiet "$$(grep '^torch==' $(CONSTRAINTS))"
	$(LOCK_VENV)/bin/python -m pip install --quiet -e ".[$(EXTRAS)]"
	$(LOCK_VENV)/bin/python -c 'import re, importlib.metadata as md; p = "$(CONSTRAINTS)"; t = open(p).read(); \
	    new = re.sub(r"(?m)^([A-Za-z0-9_.-]+)==(\S+)", lambda m: m[1] + "==" + md.version(m[1]).split("+")[0], t); open(p, "w").write(new)'
	rm -rf $(LOCK_VENV)
	git diff --stat -- $(CONSTRAINTS)

clean:
	rm -rf $(VENV) $(LOCK_VENV) build *.egg-info
