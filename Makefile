PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin

.PHONY: demo test lint bench install install-dev clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV) || python3 -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

install: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .

install-dev: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[dev]'

demo: install
	$(BIN)/copath demo --out-dir demo-output

lint: install-dev
	$(BIN)/ruff check planner formulations tests benchmarks
	$(BIN)/ruff format --check planner formulations tests benchmarks

test: install-dev lint
	$(BIN)/python -m pytest -n 2 -q
	$(BIN)/python -m pytest -q --nbmake notebooks

bench: install
	$(BIN)/python benchmarks/curves.py
	$(BIN)/python benchmarks/heuristics.py

clean:
	rm -rf $(VENV) demo-output build *.egg-info
