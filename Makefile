# Two commands do everything on a fresh machine (each creates .venv if needed):
#   make reproduce   the paper's four cases, kinematic and MuJoCo, headless -> report/
#   make test        the whole test suite (what CI runs)
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
# reproduce needs only the runtime dependencies; test and lint add the dev extra (pytest,
# ruff, hypothesis, ray, nevergrad). Each stamp is remade when pyproject.toml changes.
STAMP := $(VENV)/.installed
DEV_STAMP := $(VENV)/.installed-dev

export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: reproduce test lint setup clean

$(VENV)/bin/python:
	$(PY) -c 'import sys; sys.exit("Python >= 3.11 is needed (found " + sys.version.split()[0] + "): make PY=python3.11 ...") if sys.version_info < (3, 11) else None'
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(VENV)/bin/python
	$(BIN)/python -m pip install --quiet -e .
	touch $(STAMP)

$(DEV_STAMP): pyproject.toml | $(VENV)/bin/python
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $(STAMP) $(DEV_STAMP)

setup: $(DEV_STAMP)

reproduce: $(STAMP)
	$(BIN)/pe-mujoco reproduce --out report

test: $(DEV_STAMP)
	$(BIN)/python -m pytest -q

lint: $(DEV_STAMP)
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

clean:
	rm -rf $(VENV) report out
