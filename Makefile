# spinid developer targets. `make install` creates .venv and installs spinid with its dev tools.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: install test test-all test-slow lint bench bench-hour clean datasets dataset-files datasets-check datasets-sums reproduce \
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

# Every benchmark but the hour of flight (about 3 min and 2 GB of memory): `make bench-hour`.
BENCH_HOUR = benchmarks/bench_fit_hour.py

bench: install
	@for b in $(filter-out $(BENCH_HOUR),$(wildcard benchmarks/bench_*.py)); do \
	  echo "== $$b"; $(BIN)/python $$b || exit 1; done

bench-hour: install
	$(BIN)/python $(BENCH_HOUR)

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

# The main job on the bundled data: fit -> held-out validation -> alpha sweep, reports in reports/.
# On your own logs: make reproduce AIRFRAME=my.toml FIT_LOGS="a.mcap b.mcap" HELDOUT_LOGS=c.mcap
AIRFRAME ?= II
REPORTS ?= reports
FIT_LOGS = $(wildcard datasets/fit/II/*.mcap)
HELDOUT_LOGS = $(wildcard datasets/heldout/II/*.mcap)
BENCH_CSVS = $(wildcard datasets/bench/*.csv)
SWEEP_ARGS ?= --alpha-range 0.40:0.90:0.05 --speeds 2,3,4,5 --uncertainty calibrated --jobs 2 \
  --no-progress

# Maintainers: re-calibrate the shipped default profile on every flown prototype of the bundled
# table (I, II, III at once, then leave-one-out), ~15-30 min on 2 cores; `make reproduce` and
# the default `spinid sweep-alpha` read the committed file, they never run this.
CALIBRATED_PROFILE = spinid/data/uncertainty/prototypes_I_II_III.toml
calibrated-profile: install
	@mkdir -p $(REPORTS)
	nice $(BIN)/spinid calibrate-uncertainty --prototype I,II,III --leave-one-out --jobs 2 \
	  --no-progress --note "written by make calibrated-profile" -o $(CALIBRATED_PROFILE) \
	  --history-csv $(REPORTS)/calibration_history.csv \
	  --report $(REPORTS)/calibration.html

reproduce: install
	@mkdir -p $(REPORTS)
	@for csv in $(BENCH_CSVS); do echo "== spinid fit bench $$csv"; \
	  $(BIN)/spinid fit bench $$csv || exit 1; done
	$(BIN)/spinid fit motor $(FIT_LOGS) --airframe $(AIRFRAME)
	$(BIN)/spinid fit logs $(FIT_LOGS) --airframe $(AIRFRAME) -o $(REPORTS)/params.toml \
	  --report $(REPORTS)/fit.html
	$(BIN)/spinid validate held-out $(HELDOUT_LOGS) --airframe $(AIRFRAME) \
	  --params $(REPORTS)/params.toml -o $(REPORTS)/validate.csv --report $(REPORTS)/validate.html
	$(BIN)/spinid sweep-alpha --airframe $(AIRFRAME) $(SWEEP_ARGS) -o $(REPORTS)/sweep.csv \
	  --report $(REPORTS)/sweep.html
	@echo "reproduce: reports in $(REPORTS)/ (fit.html, validate.html, sweep.html)"
