# make demo: set up .venv and run the main job.  make test: set up and run every check.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
RESULTS ?= results

.PHONY: demo test lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

$(VENV)/.base: pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e .
	@# ffmpeg makes MP4 animations; without it they are GIFs, so a failed install is no error.
	@command -v ffmpeg >/dev/null || (command -v apt-get >/dev/null && \
		(apt-get install -y -qq ffmpeg >/dev/null 2>&1 || \
		sudo -n apt-get install -y -qq ffmpeg >/dev/null 2>&1)) || \
		echo "ffmpeg not installed: animations will be GIF"
	touch $@

$(VENV)/.dev: pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $(VENV)/.base $@

demo: $(VENV)/.base
	$(BIN)/formflight scenarios
	for name in $$($(BIN)/formflight scenarios | cut -d' ' -f1); do \
		$(BIN)/formflight run $$name --out $(RESULTS)/$$name || exit 1; \
	done
	@echo "results in $(RESULTS)/"

lint: $(VENV)/.dev
	$(BIN)/ruff check src tests
	$(BIN)/ruff format --check src tests
	$(BIN)/mypy src/formflight

test: lint
	$(BIN)/python -m pytest

clean:
	rm -rf $(VENV) $(RESULTS) .pytest_cache .mypy_cache .ruff_cache
	find . -name __pycache__ -prune -exec rm -rf {} +
