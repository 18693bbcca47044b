# Two entry points: `make run` (the main job on the embedded defaults) and `make test`.
# Both set themselves up (virtualenv, packages, WordNet) and skip that when nothing changed.
PY := .venv/bin/python

.PHONY: run test bench setup clean
setup:
	@bash scripts/bootstrap

run: setup
	@$(PY) -m narrob_agent demo

test: setup
	@$(PY) -m pytest -q -p no:cacheprovider $(PYTEST_ARGS)

bench: setup
	@$(PY) benchmarks/run_all.py

clean:
	rm -rf .venv .data
