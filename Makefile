# Two commands do everything on a fresh machine (each creates .venv if needed):
#   make reproduce   the paper's four cases, kinematic and MuJoCo, headless -> report/
#   make test        the whole test suite (what CI runs)
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
# reproduce needs only the runtime dependencies; test and lint add the dev extra (pytest,
# ruff, hypothesis, ray, nevergrad). Both install the versions pinned in constraints.txt
# (pip -c: a pin applies to what is installed, nothing more). Each stamp is remade when
# pyproject.toml or constraints.txt changes; 'make lock' re-pins on purpose.
STAMP := $(VENV)/.installed
DEV_STAMP := $(VENV)/.installed-dev

export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: reproduce test lint setup clean lock

$(VENV)/bin/python:
	$(PY) -c 'import sys; sys.exit("Python >= 3.11 is needed (found " + sys.version.split()[0] + "): make PY=python3.11 ...") if sys.version_info < (3, 11) else None'
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

LOCK := constraints.txt

$(STAMP): pyproject.toml $(LOCK) | $(VENV)/bin/python
	$(BIN)/python -m pip install --quiet -c $(LOCK) -e .
	$(BIN)/python -m pe_mujoco.engines.mujoco.warm  # compile the control step once
	touch $(STAMP)

$(DEV_STAMP): pyproject.toml $(LOCK) | $(VENV)/bin/python
	$(BIN)/python -m pip install --quiet -c $(LOCK) -e ".[dev]"
	$(BIN)/python -m pe_mujoco.engines.mujoco.warm  # compile the control step once
	touch $(STAMP) $(DEV_STAMP)

# Re-pin: the newest versions pyproject.toml allows, resolved in a scratch venv, frozen into
# constraints.txt (then re-measure the README's numbers on them).
lock:
	rm -rf .lock-venv && $(PY) -m venv .lock-venv
	.lock-venv/bin/python -m pip install --quiet --upgrade pip
	.lock-venv/bin/python -m pip install --quiet -e ".[dev]"
	{ sed -n '/^#/p' $(LOCK); .lock-venv/bin/python -m pip freeze --exclude-editable; } > $(LOCK).new
	mv $(LOCK).new $(LOCK) && rm -rf .lock-venv

setup: $(DEV_STAMP)

reproduce: $(STAMP)
	$(BIN)/pe-mujoco reproduce --out report

# A whole-suite run whose every test passed rewrites the README's marked suite line with
# its counts and time (tests/conftest.py); the 15 slowest tests are listed at the end.
test: $(DEV_STAMP)
	PE_MUJOCO_SUITE_RECORD=README.md $(BIN)/python -m pytest -q --durations=15

lint: $(DEV_STAMP)
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

clean:
	rm -rf $(VENV) report out
