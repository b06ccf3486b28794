# The README's two commands: `make run` and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

export MPLBACKEND := Agg

.PHONY: run test lint bench clean

$(STAMP): pyproject.toml drake_imit/encoding/fast_alignment.pyx
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test,mocap,robots]"
	@# byte-compiled once: where PYTHONDONTWRITEBYTECODE is set (CI) every run would redo it
	$(BIN)/python -m compileall -q drake_imit > /dev/null
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/drake-imit experiment

lint: $(STAMP)
	$(BIN)/ruff check drake_imit tests
	$(BIN)/ruff format --check drake_imit tests

test: $(STAMP) lint
	MPLCONFIGDIR=$$(mktemp -d) $(BIN)/python -m pytest

bench: $(STAMP)
	$(BIN)/drake-imit bench --out results/bench

clean:
	rm -rf $(VENV) results .pytest_cache .ruff_cache
