# pgv: the two set-up commands. Both create .venv when it is missing.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.pgv-installed
SAMPLE := sample_data/reef_approach.mp4
DEMO_RUN := pgv-runs/reef_approach

.PHONY: test demo lint bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

lint: $(STAMP)
	$(BIN)/ruff check .

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest

demo: $(STAMP)
	$(BIN)/pgv analyze $(SAMPLE) --out $(DEMO_RUN) --force --overlay
	$(BIN)/pgv plot $(DEMO_RUN)

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_perceptibility.py

clean:
	rm -rf $(VENV) pgv-runs .pytest_cache
