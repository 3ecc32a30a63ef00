# The two entry points of the README. Each creates .venv when it is missing.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: demo test fuzz lint clean conventions

$(BIN)/harness: pyproject.toml
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $(BIN)/harness

demo: $(BIN)/harness
	$(BIN)/harness demo --out out/demo

# Property-based tests are derandomized (the Hypothesis profile "ci"): every clone runs the same examples.
# The 25 slowest tests are listed at the end: where the suite's time goes, in every CI log.
test: $(BIN)/harness
	$(BIN)/ruff check harness plugins tests
	HYPOTHESIS_PROFILE=ci $(BIN)/python -m pytest -q --durations=25

# Random exploration, not in CI: fresh seeds, 50x the examples, the example database on. Pin what it finds
# with @example in the test, so that `make test` replays it.
fuzz: $(BIN)/harness
	HYPOTHESIS_PROFILE=fuzz $(BIN)/python -m pytest -q -m property

# What validate names for each real-pipeline convention of the OpenGL example: the README's table.
conventions: $(BIN)/harness
	$(BIN)/python examples/conventions.py --out out/conventions

lint: $(BIN)/harness
	$(BIN)/ruff check harness plugins tests

clean:
	rm -rf out .pytest_cache
