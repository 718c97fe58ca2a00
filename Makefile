# make demo — set up (first time) and run the example job end to end.
# make test — set up (first time), lint, run the whole test suite.
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.anyuser-setup
SETUP_INPUTS := pyproject.toml scripts/setup.sh $(wildcard plugins/*/*/pyproject.toml)

.PHONY: setup demo test lint bench clean

$(STAMP): $(SETUP_INPUTS)
	VENV=$(VENV) bash scripts/setup.sh
	@touch $@

setup: $(STAMP)

demo: $(STAMP)
	$(BIN)/anyuser demo --out anyuser-demo

lint: $(STAMP)
	$(BIN)/ruff check .

test: lint
	$(BIN)/python -m pytest

bench: $(STAMP)
	$(BIN)/python bench/segment.py
	$(BIN)/python bench/sim.py
	$(BIN)/python bench/transport.py
	$(BIN)/python bench/dataset.py

clean:
	rm -rf anyuser-demo .pytest_cache .ruff_cache
