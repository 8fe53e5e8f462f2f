# Two commands do everything on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
# The BROAD data: $BROADBENCH_DATA, else the copy beside this checkout when there is one,
# else the user data dir (filled by `broadbench data fetch`).
ifeq ($(origin BROADBENCH_DATA), undefined)
  ifneq ($(wildcard ../shared/broad/manifest.tsv),)
    export BROADBENCH_DATA := $(abspath ../shared/broad)
  endif
endif
RUST_SOURCES := $(shell find crates -name '*.rs' -o -name Cargo.toml) Cargo.toml

.PHONY: setup browser demo test lint fmt test-rust test-python bench clean

setup: $(VENV)/.built

$(VENV)/.deps: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[dev]'
	touch $@

# Rebuild the extension (release) whenever Rust sources change.
$(VENV)/.built: $(VENV)/.deps $(RUST_SOURCES)
	VIRTUAL_ENV=$(abspath $(VENV)) $(BIN)/maturin develop --release --skip-install -q
	touch $@

JOBS ?= $(shell nproc 2>/dev/null || echo 2)

# The benchmark: every built-in algorithm and installed adapter over its default grid (the paper's where
# it has one) on all present trials, kept in broadbench-results.sqlite so a second run only prints.
demo: setup
	$(BIN)/broadbench data list || $(BIN)/broadbench data fetch
	$(BIN)/broadbench leaderboard --jobs $(JOBS)
	$(BIN)/broadbench report -o report

test: setup lint browser test-rust test-python

# Form and types, checked before the tests (so CI fails on them); `make fmt` applies both formatters.
lint: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	cargo fmt --all --check
	cargo clippy --workspace --all-targets --quiet -- -D warnings
	$(BIN)/mypy

fmt: setup
	$(BIN)/ruff check --select I --fix .
	$(BIN)/ruff format .
	cargo fmt --all

# Headless Chromium for tests/test_browser.py, from Debian (needs root, which CI has).
browser:
	@test -x /usr/bin/chromium || { apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium; }

test-rust:
	cargo test --workspace --quiet

test-python: setup
	$(BIN)/python -m pytest -q

bench: setup
	$(BIN)/python benchmarks/run.py

clean:
	rm -rf $(VENV) target python/broadbench/*.so
