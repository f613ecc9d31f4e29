# A user types nothing but these targets; .venv is created on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= egl

.PHONY: install test lint format demo bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml requirements/lock.txt requirements/torch.txt requirements/no-deps.txt
	$(BIN)/pip install --quiet -r requirements/torch.txt
	$(BIN)/pip install --quiet -c requirements/lock.txt -e ".[tests]"
	$(BIN)/pip install --quiet --no-deps -r requirements/no-deps.txt
	touch $(STAMP)

install: $(STAMP)

lint: install
	$(BIN)/ruff check sb3_actsafe tests benchmarks
	$(BIN)/black --check sb3_actsafe tests benchmarks

format: install
	$(BIN)/ruff check --fix sb3_actsafe tests benchmarks
	$(BIN)/black sb3_actsafe tests benchmarks

test: install lint
	$(BIN)/python -m pytest -q -x --durations=10

demo: install
	$(BIN)/python -m sb3_actsafe.demo

bench: install
	$(BIN)/python -m benchmarks run safe_pendulum --jobs 2
	$(BIN)/python -m benchmarks report safe_pendulum

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
