# Two commands on a fresh machine: `make demo` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint typecheck docs bench clean

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q -e ".[test,docs]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/gripforce reproduce --out out

test: $(STAMP) typecheck docs
	$(BIN)/ruff check src tests benchmarks examples docs
	$(BIN)/python -m pytest -q

# mypy with the [tool.mypy] configuration of pyproject.toml
typecheck: $(STAMP)
	$(BIN)/mypy src

# The Sphinx site into build/docs, warnings as errors; api/ (one page per module) is generated afresh each time,
# so that a removed module leaves no stale page behind.
docs: $(STAMP)
	rm -rf docs/api
	$(BIN)/python -m sphinx -b html -W --keep-going -E -q docs build/docs

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks examples docs

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_closed_loop.py

clean:
	rm -rf $(VENV) out build *.egg-info
