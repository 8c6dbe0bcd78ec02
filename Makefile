# robocosim — the two commands are `make demo` and `make test`; both set everything up first.
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.setup-stamp
FMU_DIR := build/fmus

.DEFAULT_GOAL := help
.PHONY: help setup test demo fmus bench lint format clean

help:  ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | sed 's/:.*## /\t/' | column -t -s "$$(printf '\t')"

$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "error: $(PYTHON) not found (robocosim needs Python 3.11); set PYTHON=..."; exit 2; }
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

setup: $(STAMP)  ## create .venv and install robocosim with its dev extra (re-runs only when pyproject.toml changes)

fmus: setup  ## build the FMUs (Python and native C) into build/fmus/
	$(PY) -m fmus.build --out $(FMU_DIR)
	$(PY) -m fmus.native.build --out $(FMU_DIR)

test: setup fmus  ## run the test suite (builds the FMUs first)
	$(PY) -m pytest -q

demo: setup fmus  ## calibrate, co-simulate and write the report under out/demo/
	$(PY) -m cosim.demo --out out/demo

bench: setup fmus  ## run the benchmarks (they print figures; they are not tests)
	@for b in bench/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

lint: setup  ## ruff
	$(PY) -m ruff check .

format: setup  ## ruff format
	$(PY) -m ruff format .

clean:  ## remove build outputs (keeps .venv)
	rm -rf build out .pytest_cache
