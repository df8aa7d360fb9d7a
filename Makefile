# mecanav: `make demo` runs the main job, `make test` runs the tests; both set up .venv first.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint format bench bench-quick bench-compare clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/mecanav warmup
	$(BIN)/mecanav reproduce --out runs/reproduce

test: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/python -m pytest -n 2 tests

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks

format: $(STAMP)
	$(BIN)/ruff format src tests benchmarks
	$(BIN)/ruff check --fix src tests benchmarks

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_tracking.py
	$(BIN)/python benchmarks/bench_sonar.py
	$(BIN)/python benchmarks/bench_perception.py
	$(BIN)/python benchmarks/bench_avoidance.py
	$(BIN)/python benchmarks/bench_abc.py
	$(BIN)/python benchmarks/bench_kernels.py
	$(BIN)/python benchmarks/bench_sensing_kernels.py
	$(BIN)/python benchmarks/bench_cli.py
	$(BIN)/mecanav bench --suite standard --out runs/bench

bench-compare: $(STAMP)
	$(BIN)/python -m pip install --quiet -e ".[dev,compare]"
	$(BIN)/python benchmarks/bench_vs_irsim.py

# the scenario-family benchmark's small suite (a few runs per family)
bench-quick: $(STAMP)
	$(BIN)/mecanav bench --suite quick --out runs/bench_quick

clean:
	rm -rf $(VENV) runs .pytest_cache .ruff_cache
