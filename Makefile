# Quick start: `make demo` (set up and compile, run the default apex-height simulation with its report)
# and `make test` (set up, run the test suite). Both create .venv on first use.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,dev,mujoco]'
	touch $(STAMP)

.PHONY: setup demo test test-fast lint format-check bench compare paper robustness clean-cache browser mutants figures docs-tables \
	firmware firmware-posix firmware-cortexm firmware-deps fuzz
# numba's cache, built as a step of its own with progress (stage n of m, the function compiling,
# elapsed): minutes on a fresh install, seconds once cached (frankctl/experiments/compile.py)
setup: $(STAMP)
	$(VENV)/bin/frankctl compile

# the demo's own stage only: the rest (step length, ...) is compiled by `make setup` when needed
demo: $(STAMP)
	$(VENV)/bin/frankctl compile --only apex_height
	$(VENV)/bin/frankctl simulate configs/apex_height.yaml --report

# two workers (pytest-xdist): the suite is CPU-bound in single-threaded processes, so on the
# 2-core machine it is the one setting that halves its wall time; each test file runs whole on
# one worker (--dist loadfile), so a file's fixtures are built once
test: setup
	$(PY) -m pytest -q -n 2 --dist loadfile

test-fast: setup
	$(PY) -m pytest -q -n 2 --dist loadfile -m "not slow"

# ruff (pyflakes + pycodestyle's error classes), mypy over every module outside its baseline
# list and the import-layer contract, all configured in pyproject.toml (docs/testing.md, "Lint
# and type check"); .ci/run calls it before the tests
lint: $(STAMP)
	$(VENV)/bin/ruff check frankctl tests tools benchmarks examples firmware
	$(VENV)/bin/mypy
	$(VENV)/bin/lint-imports

# The formatter's verdict, not yet in CI: the tree gets one `ruff format` after the parallel
# branches have merged, then this joins `make lint`
format-check: $(STAMP)
	$(VENV)/bin/ruff format --check frankctl tests tools benchmarks examples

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
	$(FK) sweep configs/sweep_seeds_realistic.yaml -q --out $(RB)/seeds_realistic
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

# docs/paper.md's and docs/robustness.md's tables and figures, regenerated from replicate's runs,
# make robustness's six sweeps (their points kept in docs/data/robustness_points.csv) and the
# single-config runs (tests/test_docs_tables.py checks they match); DOCS_TABLES=--from-points
# re-renders robustness.md from the committed points without re-running the sweeps
DOCS_TABLES ?=
docs-tables: $(STAMP)
	$(PY) tools/docs_tables.py --write $(DOCS_TABLES)

bench: $(STAMP)
	$(PY) benchmarks/bench_simulate.py

clean-cache:
	rm -rf $${XDG_CACHE_HOME:-$$HOME/.cache}/frankctl/numba

# The reference firmware (firmware/, docs/firmware.md): the POSIX port `emulate --device c`
# loads (compiled into the user cache, as on first use) and the bare-metal Cortex-M4F image,
# whose sizes it prints. Host tools: `make firmware-deps` (root; .ci/run calls it).
FW := firmware
FWB := $(FW)/build
FW_WARN := -std=c99 -Wall -Wextra -Werror -pedantic
ARM_CC ?= arm-none-eabi-gcc
ARM_FLAGS := -Os -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -ffreestanding \
	-ffunction-sections -fdata-sections
firmware: firmware-posix firmware-cortexm

firmware-posix: $(STAMP)
	@echo "compiling firmware: POSIX port for the emulator (system gcc)"
	@$(PY) -c "from frankctl.hardware.cdevice import build_library; print('  ', build_library())"

firmware-cortexm:
	@command -v $(ARM_CC) >/dev/null 2>&1 || { echo "make firmware: $(ARM_CC) not found (make firmware-deps installs it)" >&2; exit 1; }
	@mkdir -p $(FWB)/cortexm
	@echo "compiling firmware: Cortex-M4F bare metal ($(ARM_CC), freestanding, -nostdlib)"
	@$(ARM_CC) $(FW_WARN) $(ARM_FLAGS) -c $(FW)/core/frank.c -o $(FWB)/cortexm/frank.o
	@$(ARM_CC) $(FW_WARN) $(ARM_FLAGS) -nostdlib -Wl,--gc-sections -T $(FW)/cortexm/stm32f4.ld \
		$(FW)/core/frank.c $(FW)/cortexm/board.c $(FW)/cortexm/startup.c -o $(FWB)/cortexm/frank.elf
	@echo "sizes [bytes] (core: the portable protocol code; image: core + skeleton board + startup; frank_dev is the image's state):"
	@arm-none-eabi-size $(FWB)/cortexm/frank.o $(FWB)/cortexm/frank.elf
	@sz=$$(arm-none-eabi-nm -S $(FWB)/cortexm/frank.elf | awk '$$4 == "dev" {print $$2}'); \
	  echo "frank_dev (the whole protocol state): $$((0x$$sz)) bytes of RAM"
	@echo "core's external symbols: $$(arm-none-eabi-nm -u $(FWB)/cortexm/frank.o | awk '{print $$2}' | tr '\n' ' ')"

# Debian packages the firmware build and its tests need (C compilers, the cross toolchain,
# clang with libFuzzer). A no-op when they are installed; otherwise apt-get, as root.
FW_PKGS := gcc gcc-arm-none-eabi libnewlib-arm-none-eabi clang
firmware-deps:
	@missing=""; \
	command -v gcc >/dev/null 2>&1 || missing="$$missing gcc"; \
	command -v arm-none-eabi-gcc >/dev/null 2>&1 || missing="$$missing gcc-arm-none-eabi libnewlib-arm-none-eabi"; \
	command -v clang >/dev/null 2>&1 || missing="$$missing clang"; \
	if [ -n "$$missing" ]; then \
	  test "$$(id -u)" = 0 || { echo "make firmware-deps: needs root (apt-get install$$missing)" >&2; exit 1; }; \
	  DEBIAN_FRONTEND=noninteractive apt-get update -q && \
	  DEBIAN_FRONTEND=noninteractive apt-get install -y -q $(FW_PKGS); \
	fi
	@command -v gcc arm-none-eabi-gcc clang

# libFuzzer on the firmware's receive path (firmware/fuzz/fuzz_decoder.c) with ASan and UBSan,
# seeded with frankctl.hardware.fuzz's streams; FUZZ_SECONDS of fuzzing (docs/firmware.md).
FUZZ_SECONDS ?= 60
fuzz: $(STAMP)
	@mkdir -p $(FWB)/fuzz
	@echo "compiling firmware: libFuzzer target (clang -fsanitize=fuzzer,address,undefined)"
	@clang -std=c99 -g -O1 -Wall -Wextra -Werror -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined \
		$(FW)/core/frank.c $(FW)/fuzz/fuzz_decoder.c -o $(FWB)/fuzz/fuzz_decoder
	@$(PY) $(FW)/fuzz/make_corpus.py $(FWB)/fuzz/seeds
	@rm -rf $(FWB)/fuzz/corpus && mkdir -p $(FWB)/fuzz/corpus
	@echo "fuzzing for $(FUZZ_SECONDS) s"
	@$(FWB)/fuzz/fuzz_decoder -max_total_time=$(FUZZ_SECONDS) -print_final_stats=1 $(FWB)/fuzz/corpus $(FWB)/fuzz/seeds 2>&1 \
		| grep -E "^(fuzz_decoder:|stat::number_of_executed|stat::average_exec|==.*ERROR|SUMMARY)"
