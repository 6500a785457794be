# proxbench: `make demo` renders the default scenario; `make test` runs the test suite.
# Both create .venv, install the package and, when missing, Debian's libllvm19.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
DEMO_SCENARIO ?= full_approach
DEMO_ARGS     ?= --frames 40 --resolution 640x480 --spp 8

.PHONY: setup llvm demo test test-fast lint format bench clean

setup: $(STAMP) llvm

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[dev]'
	touch $(STAMP)

# Mitsuba's LLVM variant needs LLVM >= 16; Debian 12's default 15 aborts in code generation.
llvm:
	@bash tools/ensure_llvm.sh

demo: setup
	$(BIN)/proxbench render $(DEMO_SCENARIO) $(DEMO_ARGS)

test: setup
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q

test-fast: setup
	$(BIN)/python -m pytest -q -m "not render and not slow"

lint: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: setup
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

bench: setup
	$(BIN)/python benchmarks/render.py

clean:
	rm -rf $(VENV) cache runs .pytest_cache .ruff_cache
