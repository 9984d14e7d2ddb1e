# spinid developer targets. `make install` creates .venv and installs spinid with its dev tools.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: install test test-all test-slow lint bench bench-hour bench-calibration clean datasets dataset-files datasets-check datasets-sums reproduce \
  calibrated-profile

install: $(BIN)/spinid

$(BIN)/spinid: pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $@

test: install
	$(BIN)/pytest -q -m "not slow" -n 2

test-all: install
	$(BIN)/pytest -q -n 2

# The long end-to-end tests `make test` deselects (CI runs them after `make test`).
test-slow: install
	$(BIN)/pytest -q -m slow -n 2

lint: install
	$(BIN)/ruff check spinid tests benchmarks

# Every benchmark but the hour of flight (about 3 min and 2 GB of memory): `make bench-hour`,
# and the calibration's (a cold design of experiments, 10-15 min): `make bench-calibration`.
BENCH_HOUR = benchmarks/bench_fit_hour.py
BENCH_CAL = benchmarks/bench_calibration.py

bench: install
	@for b in $(filter-out $(BENCH_HOUR) $(BENCH_CAL),$(wildcard benchmarks/bench_*.py)); do \
	  echo "== $$b"; $(BIN)/python $$b || exit 1; done

bench-hour: install
	$(BIN)/python $(BENCH_HOUR)

bench-calibration: install
	$(BIN)/python $(BENCH_CAL)

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache

# ---------------------------------------------------------------- bundled data and the main job
include datasets/datasets.mk

# Rebuild every bundled dataset file from its seed (datasets/datasets.mk), then check the bytes.
# Byte-for-byte holds on the platform that made them (datasets/README.md); elsewhere the last
# bits differ and tests/test_datasets_regen.py checks the decoded content with tolerances.
datasets: install
	rm -f $(DATASET_FILES)
	$(MAKE) --no-print-directory dataset-files
	cd $(DATASETS) && sha256sum --check --quiet $(CURDIR)/datasets/SHA256SUMS
	@echo "datasets: every file rebuilt byte-for-byte (datasets/SHA256SUMS)"

dataset-files: $(DATASET_FILES)

# The same rebuild into a temporary directory; the committed files are left untouched.
datasets-check: install
	@tmp=$$(mktemp -d) && $(MAKE) --no-print-directory dataset-files DATASETS=$$tmp \
	  && cd $$tmp && sha256sum --check --quiet $(CURDIR)/datasets/SHA256SUMS \
	  && echo "datasets-check: every file rebuilt in $$tmp is identical to datasets/SHA256SUMS" \
	  && rm -rf $$tmp

# Maintainers: rewrite the checksum manifest after an intended change of the datasets.
datasets-sums:
	cd datasets && sha256sum $(patsubst datasets/%,%,$(DATASET_FILES)) > SHA256SUMS

# The main job: fit -> held-out validation -> alpha sweep, reports in $(REPORTS)/.
# `make reproduce` = the bundled prototype-II data: its fit and held-out logs AND its bench CSVs.
# Your own logs (any format `spinid inspect` reads; bench CSVs only when you give them):
#   make reproduce AIRFRAME=my.toml FIT_LOGS="hover.mcap lem.bag" HELDOUT_LOGS=c.ulg \
#     [BENCH_CSVS=stand.csv] [SWEEP_AIRFRAME=tricopter.toml] REPORTS=out
# Each step runs when its inputs exist, else it is skipped with one line naming what is missing
# (`--if-ready`: the verdicts of `spinid inspect`); the sweep flies the fitted params.toml.
AIRFRAME ?= II
REPORTS ?= reports
BUNDLED_FIT_LOGS = $(wildcard datasets/fit/II/*.mcap)
BUNDLED_HELDOUT_LOGS = $(wildcard datasets/heldout/II/*.mcap)
BUNDLED_BENCH_CSVS = $(wildcard datasets/bench/*.csv)
FIT_LOGS = $(BUNDLED_FIT_LOGS)
HELDOUT_LOGS = $(BUNDLED_HELDOUT_LOGS)
# the bundled run fits the bundled bench CSVs; a run on your own FIT_LOGS fits none unless given
ifeq ($(origin FIT_LOGS),file)
BENCH_CSVS = $(BUNDLED_BENCH_CSVS)
else
BENCH_CSVS =
endif
SWEEP_AIRFRAME ?= $(AIRFRAME)
SWEEP_ARGS ?= --alpha-range 0.40:0.90:0.05 --speeds 2,3,4,5 --uncertainty calibrated --next --jobs 2 \
  --no-progress
SPINID = $(BIN)/spinid
PARAMS = $(REPORTS)/params.toml
#: what one run writes into $(REPORTS) (removed first, so a skipped step leaves no stale file)
REPRODUCE_OUTPUTS = params.toml fit.html validate.csv validate.html sweep.csv sweep.html

# Maintainers: re-calibrate the shipped default profile on every flown prototype of the bundled
# table (I, II, III at once, then leave-one-out): the emulator's design of experiments (600
# closed-loop runs, cached by recipe under ~/.cache/spinid/emulator) ~24 min on 2 shared cores,
# then under a minute for the posterior and its leave-one-out; `make reproduce` and the default
# `spinid sweep-alpha` read the committed file (posterior and emulator inside), never this.
CALIBRATED_PROFILE = spinid/data/uncertainty/prototypes_I_II_III.toml
calibrated-profile: install
	@mkdir -p $(REPORTS)
	nice $(BIN)/spinid calibrate-uncertainty --prototype I,II,III --leave-one-out --jobs 2 \
	  --no-progress --note "written by make calibrated-profile" -o $(CALIBRATED_PROFILE) \
	  --history-csv $(REPORTS)/calibration_posterior.csv \
	  --report $(REPORTS)/calibration.html

reproduce: install
	@mkdir -p $(REPORTS) && cd $(REPORTS) && rm -f $(REPRODUCE_OUTPUTS)
	@echo "reproduce: $(if $(filter file,$(origin FIT_LOGS)),the bundled prototype-II data,your logs) -> $(REPORTS)/"
	@$(if $(strip $(BENCH_CSVS)),true,echo "== skipped spinid fit bench: no BENCH_CSVS given (k_t and kappa_tau stay the airframe's)")
	@for csv in $(BENCH_CSVS); do echo "== spinid fit bench $$csv"; \
	  $(SPINID) fit bench $$csv || exit 1; done
	@if [ -z "$(strip $(FIT_LOGS))" ]; then \
	  echo "== skipped spinid fit motor and fit logs: no FIT_LOGS given"; else \
	  echo "== spinid fit motor $(FIT_LOGS) --airframe $(AIRFRAME)"; \
	  $(SPINID) fit motor --if-ready $(FIT_LOGS) --airframe $(AIRFRAME) || exit 1; \
	  echo "== spinid fit logs $(FIT_LOGS) --airframe $(AIRFRAME) -o $(PARAMS) --report $(REPORTS)/fit.html"; \
	  $(SPINID) fit logs --if-ready $(FIT_LOGS) --airframe $(AIRFRAME) -o $(PARAMS) \
	    --report $(REPORTS)/fit.html || exit 1; fi
	@if [ -z "$(strip $(HELDOUT_LOGS))" ]; then \
	  echo "== skipped spinid validate held-out: no HELDOUT_LOGS given"; \
	elif [ ! -f $(PARAMS) ]; then \
	  echo "== skipped spinid validate held-out: no $(PARAMS) (spinid fit logs did not run)"; else \
	  echo "== spinid validate held-out $(HELDOUT_LOGS) --airframe $(AIRFRAME) --params $(PARAMS)"; \
	  $(SPINID) validate held-out --if-ready $(HELDOUT_LOGS) --airframe $(AIRFRAME) \
	    --params $(PARAMS) -o $(REPORTS)/validate.csv --report $(REPORTS)/validate.html \
	    || exit 1; fi
	@if [ -f $(PARAMS) ]; then params="--params $(PARAMS)"; else params=""; \
	  echo "note: no $(PARAMS): the sweep flies the coefficients of $(SWEEP_AIRFRAME)"; fi; \
	  echo "== spinid sweep-alpha --airframe $(SWEEP_AIRFRAME) $$params $(SWEEP_ARGS)"; \
	  $(SPINID) sweep-alpha --if-ready --airframe $(SWEEP_AIRFRAME) $$params $(SWEEP_ARGS) \
	    -o $(REPORTS)/sweep.csv --report $(REPORTS)/sweep.html || exit 1
	@cd $(REPORTS) && set -- && for r in fit validate sweep; do \
	  if [ -f $$r.html ]; then set -- "$$@" $$r.html; fi; done; \
	  if [ $$# -gt 1 ]; then $(abspath $(SPINID)) link-reports "$$@"; fi
	@echo "reproduce: reports in $(REPORTS)/:" $$(cd $(REPORTS) && ls $(REPRODUCE_OUTPUTS) 2>/dev/null)
