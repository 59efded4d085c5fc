# Set-up is two commands on a fresh clone: `make repro` and `make test`.
# Each creates the virtual environment in .venv/ when it is missing and installs the locked
# set it needs: `make repro` the default set (requirements/default.txt: no torch, no Ray),
# `make test` and `make check` every extra (requirements/all.txt: SAM's torch, Ray, pytest).
# dvc.yaml's commands run through stages/py, which finds .venv/bin/python whether or not it
# is activated. `make lock` refreshes both lock files from pyproject.toml's ranges.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
UNIT := not stage and not pipeline and not nightly
PIP_COMPILE := $(BIN)/pip-compile --quiet --allow-unsafe --strip-extras --no-emit-index-url --no-emit-find-links --upgrade
ALL_EXTRAS := --extra sam --extra ray --extra test --extra lock --extra serve

.PHONY: repro check test nightly lock bench

# $(1): the lock file to install. pip and setuptools first, at all.txt's pins (the venv brings
# its own; pip-tools, in all.txt, needs them); the lock but sam2; sam2 (all.txt only) after it:
# a source archive whose build imports torch, so it is built against the torch just installed
# (build isolation would download torch a second time) and without its optional CUDA extension
# (SAM2_BUILD_CUDA=0); what no lock pins (left by an older lock) uninstalled; the project without dependencies (the lock holds them all); then
# `pip check` proves the lock complete.
define install
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet $$(grep -E '^(pip|setuptools)==' requirements/all.txt)
	grep -v '^sam2==' $(1) | $(BIN)/pip install --quiet -r /dev/stdin
	! grep -q '^sam2==' $(1) || SAM2_BUILD_CUDA=0 $(BIN)/pip install --quiet --no-build-isolation --no-deps $$(grep '^sam2==' $(1))
	unlisted=$$($(BIN)/python requirements/unlisted.py); test -z "$$unlisted" || $(BIN)/pip uninstall --quiet -y $$unlisted
	$(BIN)/pip install --quiet --no-deps -e .
	$(BIN)/pip check || { echo "the lock misses what pyproject.toml asks for: run make lock" >&2; exit 1; }
endef

$(VENV)/.installed-default: requirements/default.txt pyproject.toml
	$(call install,requirements/default.txt)
	touch $@

$(VENV)/.installed-all: requirements/all.txt pyproject.toml
	$(call install,requirements/all.txt)
	touch $@ $(VENV)/.installed-default

repro: $(VENV)/.installed-default
	$(BIN)/dvc repro

# The unit tier: no process spawned, no pipeline run (under two minutes), on every core.
check: $(VENV)/.installed-all
	$(BIN)/python -m pytest -n auto -m "$(UNIT)"

# The unit, stage and pipeline tiers, fastest first, stopping at the first failure.
test: $(VENV)/.installed-all
	$(BIN)/python -m pytest -x -n auto -m "$(UNIT)"
	$(BIN)/python -m pytest -x -m "stage and not pipeline and not nightly"
	$(BIN)/python -m pytest -x -m "pipeline"

# A fresh clone's `dvc repro` on the whole default data: the committed dvc.lock byte for byte,
# git clean, the regression guard against the committed baseline. Run it before committing a new
# dvc.lock or baseline; CI runs `make test` only.
nightly: $(VENV)/.installed-all
	$(BIN)/python -m pytest -x -m "nightly"

lock: $(VENV)/.installed-all
	SAM2_BUILD_CUDA=0 $(PIP_COMPILE) --no-build-isolation $(ALL_EXTRAS) -o requirements/all.txt pyproject.toml
	$(PIP_COMPILE) --constraint requirements/all.txt -o requirements/default.txt pyproject.toml

# The README's benchmark figures (after `make repro`, which writes the data they read).
bench: $(VENV)/.installed-all
	$(BIN)/python benchmarks/synth_speed.py
	$(BIN)/python benchmarks/proposals_geometric.py
	$(BIN)/python benchmarks/masks_executors.py
	$(BIN)/python benchmarks/features_speed.py
	$(BIN)/python benchmarks/scorer_speed.py
	$(BIN)/python benchmarks/pipeline_speed.py
	$(BIN)/python benchmarks/pick_latency.py
	$(BIN)/python benchmarks/trial_speed.py
	$(BIN)/python benchmarks/pick_heldout.py
	$(BIN)/python benchmarks/serve_load.py
