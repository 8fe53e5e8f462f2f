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

.PHONY: setup setup-dev browser demo test lint fmt docs test-rust test-python bench lock test-latest wheel test-wheel clean

# Installs come from the locks in requirements/ (every version pinned, with hashes; `make lock` refreshes
# them), so a new release upstream cannot change what a fresh machine gets. pyproject.toml keeps ranges.
PIP_VERSION := 26.3.1
UV_VERSION  := 0.13.8
LOCK_DEMO   := requirements/demo.txt
LOCK_DEV    := requirements/dev.txt

setup: $(VENV)/.built
setup-dev: $(VENV)/.built $(VENV)/.deps-dev

$(VENV)/.venv:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q pip==$(PIP_VERSION)
	touch $@

# What `make demo` needs (runtime, adapters, the build backend); --no-deps: the lock is complete.
$(VENV)/.deps: $(VENV)/.venv $(LOCK_DEMO)
	$(BIN)/pip install -q --require-hashes --no-deps -r $(LOCK_DEMO)
	touch $@

# Tests, linters and docs on top (the same versions: the demo lock is constrained by the dev lock).
$(VENV)/.deps-dev: $(VENV)/.deps $(LOCK_DEV)
	$(BIN)/pip install -q --require-hashes --no-deps -r $(LOCK_DEV)
	touch $@

# broadbench itself, editable, with its Rust extension built in release mode in place; rebuilt whenever
# the Rust sources or the project metadata change.
$(VENV)/.built: $(VENV)/.deps $(RUST_SOURCES) pyproject.toml
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/pip install -q --no-deps --no-build-isolation -e .
	VIRTUAL_ENV=$(abspath $(VENV)) $(BIN)/maturin develop --release --skip-install -q
	touch $@

# Resolve the locks afresh from pyproject.toml (needs the package index); commit the result.
lock: $(VENV)/.venv
	$(BIN)/pip install -q uv==$(UV_VERSION)
	$(BIN)/uv pip compile -q --universal --python-version 3.10 --generate-hashes --custom-compile-command "make lock" \
		pyproject.toml --all-extras requirements/build.in -o $(LOCK_DEV)
	$(BIN)/uv pip compile -q --universal --python-version 3.10 --generate-hashes --custom-compile-command "make lock" \
		pyproject.toml --extra adapters requirements/build.in -c $(LOCK_DEV) -o $(LOCK_DEMO)

# The suite against the newest releases of every dependency, in a venv of its own (not part of CI).
test-latest:
	rm -rf .venv-latest
	$(PYTHON) -m venv .venv-latest
	.venv-latest/bin/pip install -q --upgrade pip
	.venv-latest/bin/pip install -q --upgrade -e '.[dev,numba]' || .venv-latest/bin/pip install -q --upgrade -e '.[dev]'
	VIRTUAL_ENV=$(abspath .venv-latest) .venv-latest/bin/maturin develop --release --skip-install -q
	.venv-latest/bin/pip list --format=freeze > .venv-latest/versions.txt
	.venv-latest/bin/python -m pytest -q -n $(JOBS) --dist loadfile

# An abi3 wheel (CPython ≥ 3.10) and an sdist in dist/. The wheel reuses the release build of `make setup`
# (`build --sdist` would compile everything once more, from the unpacked sdist); the smoke test checks instead
# that the sdist holds every tracked source file.
wheel: $(VENV)/.built $(VENV)/.deps-dev
	rm -rf dist
	PATH="$(abspath $(BIN)):$$PATH" VIRTUAL_ENV=$(abspath $(VENV)) $(BIN)/maturin build --release -q -o dist
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/maturin sdist -o dist > /dev/null

# The wheel installed into a fresh venv outside the source tree and used as a user would.
test-wheel: wheel
	bash tests/wheel_smoke.sh dist $(LOCK_DEMO)

JOBS ?= $(shell nproc 2>/dev/null || echo 2)

# The benchmark: every built-in algorithm and installed adapter over its default grid (the paper's where
# it has one) on all present trials, kept in broadbench-results.sqlite so a second run only prints.
demo: setup
	$(BIN)/broadbench data list || $(BIN)/broadbench data fetch
	$(BIN)/broadbench leaderboard --jobs $(JOBS)
	$(BIN)/broadbench report -o report

test: setup-dev lint docs browser test-rust test-python test-wheel

# Form and types, checked before the tests (so CI fails on them); `make fmt` applies both formatters.
lint: setup-dev
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	cargo fmt --all --check
	cargo clippy --workspace --all-targets --quiet -- -D warnings
	$(BIN)/mypy

fmt: setup-dev
	$(BIN)/ruff check --select I --fix .
	$(BIN)/ruff format .
	cargo fmt --all

# The documentation site (site/) from the pages in docs/: the CLI reference is generated from the commands and the
# home page includes the README's quick start (docs/hooks/generate.py); --strict fails on a broken reference.
docs: setup-dev
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict -q

# Headless Chromium for tests/test_browser.py, from Debian (needs root, which CI has).
browser:
	@test -x /usr/bin/chromium || { apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium; }

# The binding has no tests of its own (clippy checks it; the Python suite exercises it), and the core has no
# doc tests: only the core's test harness is compiled.
test-rust:
	cargo test -p broadbench-core --lib --quiet

# One pytest worker per core, each taking whole files (their module fixtures are built once).
test-python: setup-dev
	$(BIN)/python -m pytest -q -n $(JOBS) --dist loadfile

bench: setup-dev
	$(BIN)/python benchmarks/run.py

clean:
	rm -rf $(VENV) .venv-latest target dist python/broadbench/*.so
