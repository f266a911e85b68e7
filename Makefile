# skillbank: every target sets itself up on a fresh machine (virtual environment in .venv,
# packages pinned by requirements.lock). Nothing relies on packages installed by hand.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-$(shell cat pyproject.toml requirements.lock | sha256sum | cut -c1-16)

# numba's compile cache: writable and kept between runs, so sktime's kernels compile once
export NUMBA_CACHE_DIR ?= $(CURDIR)/.cache/numba
# our MINIROCKET kernel, compiled with cc on first use, is kept here the same way
export SKILLBANK_CACHE_DIR ?= $(CURDIR)/.cache/skillbank
export MUJOCO_GL ?= egl
# bash, for the benchmarks' `set -o pipefail` (a benchmark that fails must fail make)
SHELL := /bin/bash

.PHONY: install run test test-fast lint ui bench lock clean

install: $(STAMP)

# then what the first run would stop to compile (our C kernels, numba's functions): skillbank.warmup
$(STAMP): pyproject.toml requirements.lock
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --upgrade "pip==26.3"
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -c requirements.lock -e ".[dev]"
	$(BIN)/python -m pip check
	$(BIN)/python -m skillbank.warmup
	@rm -f $(VENV)/.installed-*
	@touch $@

run: install  ## simulate the default and the held-out plan, materialise every asset, print where the reports are
	$(BIN)/skillbank simulate
	$(BIN)/skillbank simulate --plan heldout
	$(BIN)/skillbank run

# two workers, a test file each at a time (a file's tests share its fixtures and run in order),
# in the order tests/conftest.py gives them (the longest first), not re-sorted by size: run
# one after another the tests left the CPU idle more than half the time, waiting on dagster
# dev's daemon and the runs it launches
PYTEST := $(BIN)/python -m pytest -n 2 --dist loadfile --no-loadscope-reorder

test: install  ## the whole test suite
	$(PYTEST)

test-fast: install  ## the inner loop: every test not marked slow
	$(PYTEST) -m "not slow"

lint: install  ## formatting, lint, the layering contracts and the types (.ci/run runs it before make test)
	$(BIN)/ruff format --check .
	$(BIN)/ruff check .
	$(BIN)/lint-imports
	$(BIN)/mypy

ui: install  ## the Dagster UI (http://127.0.0.1:3000) and the review page (http://127.0.0.1:8080) on the same data
	$(BIN)/skillbank ui

BENCHMARKS := simulate ingest recognition segment segment_learning load incremental walkthrough learning_curve execute primitives

bench: $(addprefix bench-,$(BENCHMARKS))  ## speed measurements, side by side with their baselines (docs/results/bench_NAME.txt)

# each benchmark's output is kept as docs/results/bench_NAME.txt, which docs/benchmarks.md quotes
# (`skillbank figures --docs`); a failed benchmark keeps the previous file
bench-%: install
	@mkdir -p docs/results
	set -o pipefail; $(BIN)/python -u benchmarks/bench_$*.py | tee docs/results/.bench_$*.txt.tmp
	mv docs/results/.bench_$*.txt.tmp docs/results/bench_$*.txt

lock:  ## re-resolve the pinned set from pyproject.toml into requirements.lock
	rm -rf .venv-lock && $(PYTHON) -m venv .venv-lock
	.venv-lock/bin/pip install --quiet -e ".[dev]"
	(echo "# Every package of the tested set, as resolved by pip for Python 3.11 (make lock rewrites it)."; \
	 .venv-lock/bin/pip freeze --exclude-editable) > requirements.lock
	rm -rf .venv-lock

clean:
	rm -rf $(VENV) .cache .pytest_cache
