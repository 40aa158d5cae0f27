# One-command entry points for a fresh machine (Python 3.11, no GPU, no display).
#
# Installs come from the lock files in requirements/ (every version and its hashes): demo.txt
# holds what the package needs, test.txt adds every extra the test suite exercises (dev, MJX,
# MuJoCo Warp, Ray and rliable, SB3, TorchRL, BenchMARL) at the same versions. `make lock` regenerates both from the
# pyproject ranges, which stay for people who `pip install cable_mj` into an environment of
# their own; `make test-fresh` runs the fast tests against the newest releases those ranges admit.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: demo test test-slow test-fresh lint install lock models bench mutation clean

# uv (itself locked, requirements/tools.txt) installs the lock: on a fresh machine it is several
# times faster than pip (1 min against 7 for the demo set, both measured under the same load).
# It takes pip's find-links, where this machine keeps its CPU build of torch. The package goes
# in without its dependencies (the lock has them) and without build isolation (the lock's
# setuptools builds it), so nothing unlocked is fetched.
# The test set is also compiled to bytecode as it installs (uv, unlike pip, skips that by
# default). Where PYTHONDONTWRITEBYTECODE is set, as on CI machines and in containers, Python
# never writes .pyc files itself, so every process would compile torch, numba, scipy, ... from
# source in each pytest worker and each command a test starts (`time .venv/bin/python -c 'import
# torch'` alone: 7.5 s, 3.4 s compiled).
# The demo set is not: its one process would save less than the compiling costs.
UV         := $(BIN)/uv
FIND_LINKS := $(shell $(PYTHON) -m pip config get global.find-links 2>/dev/null)
UV_INSTALL  = $(UV) pip install --python $(BIN)/python --quiet $(if $(FIND_LINKS),--find-links $(FIND_LINKS))
define install_lock
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --require-hashes -r requirements/tools.txt
	$(UV_INSTALL) --require-hashes --no-deps $(2) -r $(1)
	$(UV_INSTALL) --no-deps --no-build-isolation -e .
endef

$(VENV)/.installed-demo: requirements/demo.txt requirements/tools.txt pyproject.toml
	$(call install_lock,requirements/demo.txt)
	touch $@

$(VENV)/.installed-test: requirements/test.txt requirements/tools.txt pyproject.toml
	$(call install_lock,requirements/test.txt,--compile-bytecode)
	touch $@ $(VENV)/.installed-demo

install: $(VENV)/.installed-demo

# The study on the shipped controllers; afterwards it lists every number that moved against the
# committed study (git's copy, read before the new one replaces it).
demo: $(VENV)/.installed-demo
	@if git show HEAD:renders/study.json > $(VENV)/study-committed.json 2>/dev/null; then \
	  set -x; $(BIN)/cable-mj study --out renders --compare $(VENV)/study-committed.json; \
	else set -x; $(BIN)/cable-mj study --out renders; fi

# The suite on every core (pytest-xdist: each worker compiles into a numba cache of its own,
# tests/conftest.py; the tests marked long go first), but the end-to-end runs marked slow, each
# a fresh process tree that compiles every kernel again: `make test-slow` runs those (CI: both).
test: $(VENV)/.installed-test
	$(BIN)/python -m pytest -q -n auto -m "not slow"

test-slow: $(VENV)/.installed-test
	$(BIN)/python -m pytest -q -n auto -m slow

# The newest releases the pyproject ranges admit, in a venv of their own: the fast tests (no
# wheel build, no MJX or Warp), so a release that breaks us is seen the day it appears.
FRESH := .venv-fresh
test-fresh:
	rm -rf $(FRESH)
	$(PYTHON) -m venv $(FRESH)
	$(FRESH)/bin/pip install --quiet --require-hashes -r requirements/tools.txt
	$(FRESH)/bin/uv pip install --python $(FRESH)/bin/python --quiet --compile-bytecode $(if $(FIND_LINKS),--find-links $(FIND_LINKS)) \
		-e '.[dev,sweep,sb3,torchrl]'
	$(FRESH)/bin/uv pip freeze --python $(FRESH)/bin/python --exclude-editable > $(FRESH)/resolved.txt
	$(FRESH)/bin/python -m pytest -q -n auto -m "not slow" -p no:cacheprovider

# ruff (lint and format check) and mypy on src/, from their own lock in .venv-lint; mypy reads the
# packages of the test venv (numpy, torch, gymnasium, ... with their own type hints).
LINT := .venv-lint
$(LINT)/.installed: requirements/lint.txt
	$(PYTHON) -m venv $(LINT)
	$(LINT)/bin/pip install --quiet --require-hashes -r requirements/lint.txt
	touch $@

lint: $(LINT)/.installed $(VENV)/.installed-test
	$(LINT)/bin/ruff check src tests benchmarks examples tools
	$(LINT)/bin/ruff format --check src tests benchmarks examples tools
	$(LINT)/bin/mypy --python-executable $(BIN)/python

PIP_COMPILE := $(BIN)/pip-compile --quiet --upgrade --generate-hashes --strip-extras --allow-unsafe --no-emit-index-url \
	--no-emit-find-links
lock:
	$(BIN)/pip install --quiet pip-tools
	$(PIP_COMPILE) -o requirements/tools.txt requirements/tools.in
	$(PIP_COMPILE) -o requirements/lint.txt requirements/lint.in
	$(PIP_COMPILE) -o requirements/demo.txt pyproject.toml
	$(PIP_COMPILE) --extra dev --extra mjx --extra warp --extra sweep --extra sb3 --extra torchrl --extra benchmarl \
		-c requirements/demo.txt \
		-o requirements/test.txt pyproject.toml

models: $(VENV)/.installed-demo
	$(BIN)/cable-mj build-models

bench: $(VENV)/.installed-demo
	$(BIN)/python benchmarks/bench_rollout.py

# Mutation testing of physics, observations, metrics and learners (long: minutes per target).
mutation: $(VENV)/.installed-test
	$(BIN)/python tools/mutation.py

clean:
	rm -rf $(VENV) $(FRESH) $(LINT) .pytest_cache .mypy_cache .ruff_cache
