# Quick start: `make run` (sets up, skis the default course with vision in the loop) and `make test`.
# The venv is installed from requirements.lock (every version the project is tested with); `make lock`
# compiles it again from pyproject.toml's ranges (all the extras make test uses).
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
LOCK := requirements.lock
PIP_VERSION := 26.3.1
UV_VERSION := 0.13.15
RUN_DIR ?= runs/default

.PHONY: run test lint typecheck imports pytest bench lock clean

$(BIN)/python:
	$(PY) -m venv $(VENV)

$(STAMP): $(BIN)/python pyproject.toml $(LOCK)
	$(BIN)/python -m pip install --quiet 'pip==$(PIP_VERSION)'
	$(BIN)/python -m pip install --quiet -r $(LOCK)
	$(BIN)/python -m pip install --quiet --no-deps -e .
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/autoski run --course courses/default.yaml --perception vision --video --out $(RUN_DIR) --force

lint: $(STAMP)
	$(BIN)/ruff check autoski sim perception planning control tests benchmarks examples

typecheck: $(STAMP)
	$(BIN)/mypy

imports: $(STAMP)
	$(BIN)/lint-imports

pytest: $(STAMP)
	$(BIN)/python -m pytest -n 2 -q --durations=15 tests

test: lint typecheck imports pytest

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do $(BIN)/python $$b; done

lock: $(BIN)/python
	$(BIN)/python -m pip install --quiet 'uv==$(UV_VERSION)'
	$(BIN)/uv pip compile pyproject.toml --extra dev --universal --python-version 3.11 --quiet -o $(LOCK)

clean:
	rm -rf $(VENV) runs .pytest_cache .mypy_cache .ruff_cache
