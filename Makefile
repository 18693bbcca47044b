# Two entry points: `make run` (the main job on the embedded defaults) and `make test`.
# Both set themselves up (virtualenv, packages, WordNet) and skip that when nothing changed.
PY := .venv/bin/python

.PHONY: run test check bench setup clean
setup:
	@bash scripts/bootstrap

# In a terminal: the chat with NarRob. Without one (a pipe, CI): the robot demo video.
run: setup
	@if [ -t 0 ] && [ -t 1 ]; then $(PY) -m narrob_agent chat; else $(PY) -m narrob_agent demo; fi

# Two test processes (pytest-xdist), a file at a time so a file's module fixtures are built
# once, the longest files first (tests/conftest.py). TEST_WORKERS=0: all in this process.
TEST_WORKERS ?= 2
test: setup
	@$(PY) -m pytest -q -p no:cacheprovider -n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder $(PYTEST_ARGS)

# Lint and types (configured in pyproject.toml); CI runs it before the tests.
check: setup
	@$(PY) -m ruff check --quiet narrob_agent tests benchmarks scripts setup.py
	@$(PY) -m mypy

bench: setup
	@$(PY) benchmarks/run_all.py

clean:
	rm -rf .venv .data
