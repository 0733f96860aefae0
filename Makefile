# make demo: set up .venv and run the main job.  make test: set up and run every check.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
RESULTS ?= results

.PHONY: demo test fuzz mutants lint clean ffmpeg links-study

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

$(VENV)/.base: pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e .
	touch $@

$(VENV)/.dev: pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $(VENV)/.base $@

# The thesis suite as an offline HTML report (about a minute on two cores).
demo: $(VENV)/.base ffmpeg
	$(BIN)/formflight scenarios
	$(BIN)/formflight report --out report
	@echo "report: $(CURDIR)/report/index.html"

# Where each thesis scenario breaks as its links degrade (docs/communication.md): the full
# delay x loss x range grid and the heartbeat study into LINKS_OUT (links.json and the
# figures); 752 runs, about 11 minutes on two cores. `formflight links-sweep --quick`
# is the few-minute version.
LINKS_OUT ?= $(RESULTS)/links
links-study: $(VENV)/.base
	$(BIN)/formflight links-sweep --out $(LINKS_OUT)

# ffmpeg makes MP4 animations; without it they are GIFs, so a failed install is no error.
ffmpeg:
	@command -v ffmpeg >/dev/null || (command -v apt-get >/dev/null && \
		for sudo in "" "sudo -n"; do \
			$$sudo apt-get install -y -qq ffmpeg >/dev/null 2>&1 || \
			($$sudo apt-get update -qq >/dev/null 2>&1 && \
			 $$sudo apt-get install -y -qq ffmpeg >/dev/null 2>&1) && break; \
		done; command -v ffmpeg >/dev/null) || \
		echo "ffmpeg not installed: animations will be GIF"

lint: $(VENV)/.dev
	$(BIN)/ruff check src tests
	$(BIN)/ruff format --check src tests
	$(BIN)/mypy src/formflight

test: lint
	$(BIN)/python -m pytest

# The fuzzing harness with many more generated inputs than make test tries (about
# an hour on two cores); FUZZ_EXAMPLES sets the examples per built-in and problem.
FUZZ_EXAMPLES ?= 1500
fuzz: $(VENV)/.dev
	FORMFLIGHT_FUZZ_EXAMPLES=$(FUZZ_EXAMPLES) $(BIN)/python -m pytest tests/fuzz

# Mutation testing of dynamics, control, metrics, failure handling and assignment
# (scripts/mutants.py, docs/testing.md): each mutant runs its package's tests with a
# fresh numba cache, a minute or more each on two cores, so by default 20 mutants are
# drawn per package. MUTANTS_ARGS passes other options (--budget, --jobs, --package).
MUTANTS_ARGS ?= --max-per-module 20 --seed 0 --jobs 1
mutants: $(VENV)/.dev
	$(BIN)/python scripts/mutants.py $(MUTANTS_ARGS)

clean:
	rm -rf $(VENV) $(RESULTS) report .pytest_cache .mypy_cache .ruff_cache
	find . -name __pycache__ -prune -exec rm -rf {} +
