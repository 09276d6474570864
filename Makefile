# Set-up is two commands on a fresh machine: `make demo` and `make test`; both install first.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: install demo test lint bench bench-all clean

install: $(STAMP)

# The stamp depends on pyproject.toml and setup.py (which ships skillweave-gymnasium.pth, also in the editable
# install) so a changed dependency list or packaging step reinstalls; torch is pinned to the
# CPU wheel on disk first, so no later resolution can pull a CUDA build.
$(STAMP): pyproject.toml setup.py Makefile
	@if ! ldconfig -p | grep -q libEGL.so.1 || ! ldconfig -p | grep -q libOSMesa; then \
	  echo ">> installing headless GL libraries (EGL/OSMesa) for MuJoCo rendering"; \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libegl1 libgl1 libosmesa6 >/dev/null) \
	    || echo "!! could not apt-get GL libraries; rendering tests may fail"; \
	fi
	@if ! command -v chromium >/dev/null; then \
	  echo ">> installing chromium for the app's browser tests (tests/app)"; \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) \
	    || echo "!! could not apt-get chromium; the app's browser tests will be skipped"; \
	fi
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q torch==2.13.0
	# Every extra: the tests exercise Ray sweeps, the GPyTorch backend, the data formats and the app.
	$(BIN)/pip install -q -e '.[dev,ray,gpytorch,data,app]'
	# cyminiball (a benchmark reference only) must compile against the installed numpy, not a numpy 2 build env.
	$(BIN)/pip install -q --no-build-isolation cyminiball || echo "!! cyminiball did not build; benchmarks skip it"
	# Where PYTHONDONTWRITEBYTECODE is set (it is on the 2-core machines), pip writes no .pyc and Python caches
	# none, so every process compiled torch, scipy and the rest from source: ~14 s more CPU per process that
	# imports the stack (docs/performance.md). Compiled once here; Python still reads them with the variable set.
	# torch's py312_intrinsics.py is Python 3.12 syntax that this interpreter never imports.
	$(BIN)/python -m compileall -q -j 0 -x 'py312_intrinsics' $(VENV)/lib src >/dev/null
	touch $(STAMP)

demo: install
	$(BIN)/skillweave demo --out outputs/demo

test: install
	$(BIN)/python -m pytest

lint: install
	$(BIN)/ruff check src tests benchmarks examples

bench: install
	$(BIN)/python benchmarks/bench_composer.py --json outputs/bench/composer.json
	$(BIN)/python benchmarks/bench_lfii.py --json outputs/bench/lfii.json
	$(BIN)/python benchmarks/bench_app_latency.py --json outputs/bench/app_latency.json || echo "!! app latency benchmark needs chromium"

# Issue 22's targets against the commit this branch started from, measured in one run (see docs/performance.md).
bench-all: install
	$(BIN)/python benchmarks/bench_all.py --json outputs/bench/all.json $(BENCH_ALL_ARGS)

clean:
	rm -rf $(VENV) outputs .pytest_cache
