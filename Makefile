# pgv: the two set-up commands. Both create .venv when it is missing.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.pgv-installed
SAMPLE := sample_data/reef_approach.mp4
DEMO_RUN := pgv-runs/reef_approach

.PHONY: test demo lint bench clean browser

# The editable installation leaves pgv's bytecode to the first import, which never writes it where
# PYTHONDONTWRITEBYTECODE is set (then every command compiled pgv's modules again, ~50 ms of its start-up):
# compileall writes it whatever that says, as `pip install .` does for a regular installation.
$(STAMP): pyproject.toml setup.py $(wildcard perceptibility/csrc/*)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	$(BIN)/python -m compileall -q pgv cli perceptibility reports >/dev/null
	touch $(STAMP)

lint: $(STAMP)
	$(BIN)/ruff check .

# The headless browser of tests/test_browser.py: Debian's chromium (a test tool's own browser download does not work
# everywhere pgv is tested). A no-op where it is installed; where it cannot be installed (not root, no apt, no
# network) a note, and those tests skip.
browser:
	@command -v chromium >/dev/null 2>&1 || { \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 && \
	     (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver) \
	     >/dev/null 2>&1; then echo "make: installed chromium for the browser tests"; \
	  else echo "make: chromium is not installed and could not be: the browser tests will skip"; fi; }

# The tests run on every CPU (pytest-xdist, one worker per CPU, each test file whole on one worker); plain
# `$(BIN)/python -m pytest` runs them in one process.
test: $(STAMP) browser
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -n logical

demo: $(STAMP)
	$(BIN)/pgv analyze $(SAMPLE) --out $(DEMO_RUN) --force --overlay
	$(BIN)/pgv plot $(DEMO_RUN)

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_perceptibility.py

clean:
	rm -rf $(VENV) pgv-runs .pytest_cache build perceptibility/_kernels.*.so
