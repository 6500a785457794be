# proxbench: `make demo` renders the default scenario and runs the pipeline on it; `make test` runs the tests.
# Both create .venv, install the package and, when missing, Debian's libllvm19.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
DEMO_SCENARIO ?= full_approach
DEMO_ARGS     ?= --frames 160 --spp 8
# pytest-xdist processes; one test file per process (module fixtures such as the calibration renders
# are built once): the suite took 1145 s in one process and 616 s in two on this 2-core machine
TEST_WORKERS  ?= auto

.PHONY: setup llvm chromium demo test test-fast gate lint format bench bench-demo bench-gate bench-gate-stats bench-sweep bench-interop fuzz kill9 coverage clean

setup: $(STAMP) llvm

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[dev]'
	touch $(STAMP)

# Mitsuba's LLVM variant needs LLVM >= 16; Debian 12's default 15 aborts in code generation.
llvm:
	@bash tools/ensure_llvm.sh

chromium:
	@bash tools/ensure_chromium.sh

demo: setup
	$(BIN)/proxbench run $(DEMO_SCENARIO) $(DEMO_ARGS)

test: setup chromium
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadfile

# the CI regression gate: scenarios/suites/ci.yaml against the committed baseline (exit 1 on regression)
gate: setup
	$(BIN)/proxbench gate --suite ci --baseline results/baselines/ci.json

test-fast: setup
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadfile -m "not render and not slow"

lint: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: setup
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

bench: setup
	$(BIN)/python benchmarks/render.py
	$(BIN)/python benchmarks/render_pipeline.py
	$(BIN)/python benchmarks/storage.py
	$(BIN)/python benchmarks/tracking.py
	$(BIN)/python benchmarks/stereo.py
	$(BIN)/python benchmarks/acquisition.py
	$(BIN)/python benchmarks/targets.py

# line coverage of the fast suite (pipeline, medium range and supervisor logic run on fake components)
coverage: setup
	$(BIN)/python -m pytest -q -m "not render and not slow" --cov=algorithms --cov=harness --cov=metrics --cov=results --cov-report=term

# property-based fuzzing of scenario, variant and suite documents: 2000 per schema (make test runs 150)
fuzz: setup
	PROXBENCH_FUZZ_EXAMPLES=2000 $(BIN)/python -m pytest -q tests/test_fuzz.py

# kill -9 at random moments of render, run and gate (20 trials each): nothing lost, resume identical
kill9: setup
	$(BIN)/python benchmarks/kill9.py --trials 20

# reruns of the unchanged gate (idle, both cores loaded) and a 2x slowdown: the latency ratio's spread
# make demo's command on a cached install, against another checkout (OTHER=path with its own .venv)
bench-demo: setup
	$(BIN)/python benchmarks/demo_time.py $(if $(OTHER),--other $(OTHER)) --stream

bench-gate: setup
	$(BIN)/python benchmarks/gate_latency.py

# the statistical gate on 20 fresh seed sets (two at a time), with both cores busy, and with a 2 cm bias
bench-gate-stats: setup
	$(BIN)/python benchmarks/gate_stats.py

# sweep engine overhead and worker layout (smoke sweep), and summary/query time on 1000 samples
bench-sweep: setup
	$(BIN)/python benchmarks/sweep_overhead.py
	$(BIN)/python benchmarks/sweep_results.py

# the external-estimator protocol's own cost per frame (an echo estimator)
bench-interop: setup
	$(BIN)/python benchmarks/protocol_overhead.py

clean:
	rm -rf $(VENV) cache runs .pytest_cache .ruff_cache
