# spinid developer targets. `make install` creates .venv and installs spinid with its dev tools.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: install test test-all lint bench clean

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

lint: install
	$(BIN)/ruff check spinid tests benchmarks

bench: install
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
