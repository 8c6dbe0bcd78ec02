# robocosim — the two commands are `make demo` and `make test`; both set everything up first.
# The interpreter for .venv: the newest supported one on PATH (robocosim supports Python 3.11-3.13),
# or the one given as `make setup PYTHON=/path/to/python3.X`. A candidate counts only if it runs.
# An existing .venv is kept (delete it to change interpreter), so the search runs only without one.
VENV := .venv
SUPPORTED := python3.13 python3.12 python3.11 python3
ifndef PYTHON
ifeq ($(wildcard $(VENV)/bin/python),)
PYTHON := $(firstword $(foreach p,$(SUPPORTED),$(shell $(p) -c 'import sys; \
	sys.exit(not (3, 11) <= sys.version_info[:2] <= (3, 13))' >/dev/null 2>&1 && echo $(p))))
endif
endif
PY := $(VENV)/bin/python
STAMP := $(VENV)/.setup-stamp
FMU_DIR := build/fmus

.DEFAULT_GOAL := help
.PHONY: help setup test demo fmus docs bench lint format clean configs

help:  ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | sed 's/:.*## /\t/' | column -t -s "$$(printf '\t')"

$(STAMP): pyproject.toml
	@test -x $(PY) || test -n "$(PYTHON)" || { echo "error: no Python 3.11, 3.12 or 3.13 found on PATH (tried $(SUPPORTED)); install one or set PYTHON=/path/to/python3.X"; exit 2; }
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[all,dev]'
	touch $(STAMP)

setup: $(STAMP)  ## create .venv (newest Python 3.11-3.13 found) and install robocosim with all extras (re-runs only when pyproject.toml changes)

fmus: setup  ## build the FMUs (Python and native C) into build/fmus/, the UR5 ones into build/fmus/ur5/, the native ones also as FMI 3.0 into build/fmus/fmi3/
	$(VENV)/bin/robocosim build-fmus --out $(FMU_DIR)
	$(VENV)/bin/robocosim build-fmus --robot plant/robots/ur5.urdf --tip tool0 --out $(FMU_DIR)/ur5
	$(PY) -m fmus.native.fmi3 --src $(FMU_DIR) --out $(FMU_DIR)/fmi3

test: setup fmus  ## run the test suite (builds the FMUs first)
	@# one BLAS thread: the suite's small QR/SVD calls run far slower with threads on a busy machine
	OPENBLAS_NUM_THREADS=1 $(PY) -m pytest -q

demo: setup fmus  ## calibrate, co-simulate and write the report under out/demo/
	$(PY) -m cosim.demo --out out/demo

configs: setup  ## rewrite the connections of configs/hri_kr5*.toml from controllers.monolithic.CONNECTIONS
	$(PY) -m cosim.hri_configs

docs: setup  ## build the HTML API reference and docs into build/docs/html (warnings are errors)
	$(PY) -m sphinx -W --keep-going -q -b html docs build/docs/html

bench: setup fmus  ## run the benchmarks (they print figures; they are not tests)
	@for b in bench/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

lint: setup  ## ruff
	$(PY) -m ruff check .

format: setup  ## ruff format
	$(PY) -m ruff format .

clean:  ## remove build outputs (keeps .venv)
	rm -rf build out .pytest_cache
