# Two commands set everything up on a fresh machine:
#   make demo   -- builds .venv, then solves a random blocks problem on the neural VM
#   make test   -- builds .venv, then runs the test suite
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin

$(BIN)/neurovm: pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	# torch first, pinned, so pip takes the CPU build that lies on disk instead of a CUDA download
	$(BIN)/pip install -q "torch==2.13.0"
	$(BIN)/pip install -q -e ".[dev]"
	touch $@

.PHONY: venv demo test bench
venv: $(BIN)/neurovm

demo: venv
	$(BIN)/neurovm demo

test: venv
	$(BIN)/pytest -q

bench: venv
	$(BIN)/neurovm bench --json
