# One-command entry points for a fresh machine (Python 3.11, no GPU, no display).
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
# Optional extras to install as well: `make test EXTRAS=dev,mjx,warp,sweep` (what CI runs) adds MJX,
# MuJoCo Warp and Ray, whose tests otherwise skip.
EXTRAS ?= dev
comma  := ,
STAMP  := $(VENV)/.installed-$(subst $(comma),-,$(EXTRAS))
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: demo test install models bench mutation clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[$(EXTRAS)]'
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/cable-mj study --out renders

test: $(STAMP)
	$(BIN)/python -m pytest -q

models: $(STAMP)
	$(BIN)/cable-mj build-models

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_rollout.py

# Mutation testing of physics, observations, metrics and learners (long: minutes per target).
mutation: $(STAMP)
	$(BIN)/python tools/mutation.py

clean:
	rm -rf $(VENV) .pytest_cache
