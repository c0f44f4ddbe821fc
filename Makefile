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

.PHONY: setup demo test test-fast bench compare paper robustness clean-cache browser mutants figures
setup: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/frankctl simulate configs/apex_height.yaml --report

test: $(STAMP)
	$(PY) -m pytest -q

test-fast: $(STAMP)
	$(PY) -m pytest -q -m "not slow"

# Headless Chromium for the report page check (tests/report/test_page.py), a host package, so
# an explicit step: `make test` never installs anything. .ci/run calls this before `make test`;
# without it the page check is skipped locally and fails under CI=true.
browser:
	@command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1 || { \
	  test "$$(id -u)" = 0 || { echo "make browser: needs root (apt-get install chromium)" >&2; exit 1; }; \
	  DEBIAN_FRONTEND=noninteractive apt-get update -q && \
	  DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium; }
	@command -v chromium || command -v chromium-browser

# Curated mutations of the core, each applied to a copy and run against the fast tests; exits
# non-zero if any survives (docs/testing.md)
mutants: $(STAMP)
	$(PY) tools/mutants.py --jobs 2

# PFL against the Fig. 2 baseline on the same experiment, one report for both; the _vertical
# runs (no forward speed) fill Fig. 2's vertical-hopping column, as in the paper's top panel
VERTICAL := --set touchdown.xdot_r=0 --set initial.xdot=0
compare: $(STAMP)
	rm -rf results/compare
	$(VENV)/bin/frankctl simulate configs/apex_height.yaml -q --out results/compare/pfl
	$(VENV)/bin/frankctl simulate configs/apex_height_baseline.yaml -q --out results/compare/baseline
	$(VENV)/bin/frankctl simulate configs/apex_height.yaml -q $(VERTICAL) --out results/compare/pfl_vertical
	$(VENV)/bin/frankctl simulate configs/apex_height_baseline.yaml -q $(VERTICAL) --out results/compare/baseline_vertical
	$(VENV)/bin/frankctl report results/compare/baseline results/compare/pfl \
		results/compare/baseline_vertical results/compare/pfl_vertical --out results/compare/report

# docs/robustness.md: the robustness sweep before and after, the ablations between, one report
RB := results/robustness
FK := $(VENV)/bin/frankctl
robustness: $(STAMP)
	rm -rf $(RB)
	$(FK) sweep configs/sweep_robustness_before.yaml -q --out $(RB)/before
	$(FK) sweep configs/sweep_robustness_before.yaml -q --set estimator.kind=kalman --out $(RB)/kalman
	$(FK) sweep configs/sweep_robustness.yaml -q --set adaptation.kind=none --out $(RB)/kalman_modellaw
	$(FK) sweep configs/sweep_robustness.yaml -q --set touchdown.kind=raibert --out $(RB)/kalman_eq6_rls
	$(FK) sweep configs/sweep_robustness.yaml -q --set adaptation.kind=integral --out $(RB)/kalman_modellaw_integral
	$(FK) sweep configs/sweep_robustness.yaml -q --out $(RB)/after
	$(FK) report $(RB)/before $(RB)/kalman $(RB)/kalman_modellaw $(RB)/kalman_eq6_rls \
		$(RB)/kalman_modellaw_integral $(RB)/after --out $(RB)/report
	$(FK) simulate configs/apex_height.yaml -q --no-trace --out $(RB)/apex_height
	$(FK) simulate configs/apex_height_realistic.yaml -q --report --out $(RB)/apex_height_realistic
	$(FK) simulate configs/step_length_realistic.yaml -q --report --out $(RB)/step_length_realistic

# The paper's method as printed beside frankctl's improved method: runs and one report (docs/paper.md)
paper: $(STAMP)
	rm -rf results/replicate
	$(VENV)/bin/frankctl replicate --out results/replicate

# The README's measured figures, regenerated (tests/test_readme_figures.py checks they match)
figures: $(STAMP)
	$(PY) tools/figures.py --write

bench: $(STAMP)
	$(PY) benchmarks/bench_simulate.py

clean-cache:
	rm -rf $${XDG_CACHE_HOME:-$$HOME/.cache}/frankctl/numba
