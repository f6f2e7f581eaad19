# The two commands of the README. Each bootstraps .venv first (quick when up to date).
PY := .venv/bin/python

.PHONY: demo test bench setup clean
setup:
	@./scripts/bootstrap.sh

demo: setup
	$(PY) -m hsi_sim.cli.main demo --out out/demo

test: setup
	$(PY) -m pytest

bench: setup
	$(PY) -m hsi_sim.cli.main bench

clean:
	rm -rf out .pytest_cache
