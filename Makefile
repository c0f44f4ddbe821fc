# Quick start: `make demo` (set up, run the default apex-height simulation with its report)
# and `make test` (set up, run the test suite). Both create .venv on first use.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

.PHONY: setup demo test test-fast bench compare paper clean-cache
setup: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/frankctl simulate configs/apex_height.yaml --report

test: $(STAMP)
	$(PY) -m pytest -q

test-fast: $(STAMP)
	$(PY) -m pytest -q -m "not slow"

# PFL against the Fig. 2 baseline on the same experiment, one report for both
compare: $(STAMP)
	rm -rf results/compare
	$(VENV)/bin/frankctl simulate configs/apex_height.yaml -q --out results/compare/pfl
	$(VENV)/bin/frankctl simulate configs/apex_height_baseline.yaml -q --out results/compare/baseline
	$(VENV)/bin/frankctl report results/compare/baseline results/compare/pfl --out results/compare/report

# The paper's method as printed beside frankctl's improved method: runs and one report (docs/paper.md)
paper: $(STAMP)
	rm -rf results/replicate
	$(VENV)/bin/frankctl replicate --out results/replicate

bench: $(STAMP)
	$(PY) benchmarks/bench_simulate.py

clean-cache:
	rm -rf $${XDG_CACHE_HOME:-$$HOME/.cache}/frankctl/numba
