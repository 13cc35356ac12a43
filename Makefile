# Two commands on a fresh machine: `make demo` and `make test`. `make .venv` does the set-up alone.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
SCENARIO ?= wbc_stand

.PHONY: .venv demo test test-all diagrams bench clean

.venv: $(STAMP)

$(STAMP): pyproject.toml requirements.txt scripts/install-system-deps.sh
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q -r requirements.txt
	$(BIN)/pip install -q --no-deps -e .
	./scripts/install-system-deps.sh
	@touch $(STAMP)

demo: $(STAMP)
	$(BIN)/alma run $(SCENARIO) --out out/$(SCENARIO)

test: $(STAMP)
	$(BIN)/python -m pytest -q

# Includes the long (full-form) experiment runs.
test-all: $(STAMP)
	$(BIN)/python -m pytest -q --run-slow

diagrams: $(STAMP)
	$(BIN)/alma diagram --all --out diagrams

bench: $(STAMP)
	$(BIN)/alma bench sim

clean:
	rm -rf out .pytest_cache
