# make demo      — set up (first time) and run the example jobs end to end.
# make test      — set up (first time), lint, run the whole test suite (what CI runs).
# make test-fast — the unit lane only (no SAPIEN, no network), for the edit-run loop.
# make lint      — ruff, the import-layer contracts (import-linter), mypy on the core and the sim robots.
# make model     — reproduce the shipped AnyUser network (dataset, φ_V, φ_S, full; ~30 min on 2 idle cores).
# make benchmark — the paper's experiments on a fresh test set (scripts/benchmark.sh; docs/benchmark.md).
# make mutants   — hand-written faults in the core (scripts/mutants.py): the suite must fail on each.
# make chaos     — kill -9, e-stop across restarts, duplicates, fuzzing, floods, load (bench/chaos.py).
# make dist      — wheels and sdists of the core and every plugin into dist/, metadata checked.
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.anyuser-setup
SETUP_INPUTS := pyproject.toml scripts/setup.sh $(wildcard plugins/*/*/pyproject.toml)

.PHONY: setup demo test test-fast lint dist bench clean model benchmark mutants chaos

$(STAMP): $(SETUP_INPUTS)
	VENV=$(VENV) bash scripts/setup.sh
	@touch $@

setup: $(STAMP)

demo: $(STAMP)
	$(BIN)/anyuser demo --out anyuser-demo

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/lint-imports
	$(BIN)/mypy

test: lint
	$(BIN)/python -m pytest -n 2 --dist loadfile  # two processes, each test file in one

test-fast: $(STAMP)
	$(BIN)/python -m pytest tests/unit -q

mutants: $(STAMP)
	$(BIN)/python scripts/mutants.py

chaos: $(STAMP)
	$(BIN)/python bench/chaos.py

model: $(STAMP)
	VENV=$(VENV) bash scripts/make_model.sh

benchmark: $(STAMP)
	VENV=$(VENV) bash scripts/benchmark.sh
	$(BIN)/python bench/benchmark_doc.py

dist: $(STAMP)
	rm -rf dist
	$(BIN)/python -m build --no-isolation --outdir dist .
	for p in $$(find plugins -mindepth 3 -maxdepth 3 -name pyproject.toml -printf '%h\n' | sort); do \
		$(BIN)/python -m build --no-isolation --outdir dist $$p || exit 1; done
	$(BIN)/twine check --strict dist/*

bench: $(STAMP)
	$(BIN)/python bench/segment.py
	$(BIN)/python bench/segment_robustness.py
	$(BIN)/python bench/arrow_forms.py
	$(BIN)/python bench/grounding.py
	$(BIN)/python bench/registration.py
	$(BIN)/python bench/plan.py
	$(BIN)/python bench/routes.py
	$(BIN)/python bench/sim.py
	$(BIN)/python bench/transport.py
	$(BIN)/python bench/dataset.py

clean:
	rm -rf anyuser-demo dist build .pytest_cache .ruff_cache .mypy_cache
