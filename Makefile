# One-command set-up: `make setup` builds .venv from nothing; every other target depends on it.
# The venv's Python: the system's, which the service runs on (README, "Running it as a service"),
# when it is 3.11 or newer and can make a venv; else the python3 on PATH. A distribution builds its
# Python with PGO and LTO: lockstep flies 9-16 % faster on it than on a plain source build
# (docs/speed.md, the fourteenth round), so the suite's figures are the service's.
SYSTEM_PYTHON = /usr/bin/python3
PYTHON ?= $(shell $(SYSTEM_PYTHON) -c 'import sys, ensurepip; sys.exit(sys.version_info < (3, 11))' \
	2>/dev/null && echo $(SYSTEM_PYTHON) || echo python3)
VENV   ?= .venv
BIN     = $(VENV)/bin

.PHONY: setup sim test lint bench wheel clean

setup: $(VENV)/.installed

# An editable install leaves our own modules uncompiled (pip compiles a wheel's); where
# PYTHONDONTWRITEBYTECODE is set (as on these machines) every process then compiled them again,
# 0.25 s of each start (a suite's workers, a test's daemon and simulator): compileall does once.
$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev,clients,reference]'
	$(BIN)/python -m pip install --quiet --no-deps 'mavproxy>=1.8.75'  # why: pyproject, `clients`
	$(BIN)/python -m compileall -q companion sim
	touch $@

sim: setup
	$(BIN)/companion sim

lint: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

# Two at a time (pytest-xdist), in two passes: first the tests on their own clock, then those on
# the wall clock, so a real-time flight never shares the two cores with a lockstep run's full
# load, only with another real-time flight (each takes its own ports and instance). A module's
# group (its expensive fixture) stays on one worker. Either pass finding no tests fails (exit 5).
XDIST = -n 2 --dist loadgroup
test: lint
	$(BIN)/pytest -m own_clock $(XDIST)
	$(BIN)/pytest -m "not own_clock" $(XDIST)

# The package as users install it (README, "Running it as a service"): dist/companion-*.whl.
DIST ?= dist
wheel: setup
	$(BIN)/python -m pip wheel --quiet --no-deps --no-build-isolation -w $(DIST) .

bench: setup
	$(BIN)/python benchmarks/field_speed.py

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache .hypothesis sim-out suite-out dist build
