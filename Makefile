# elsync front door. The first target used creates .venv and installs the project into it.
SYSTEM ?= spacecraft
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp

.PHONY: help derive test lint clean bench-derive systems

help:  ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | sed 's/:.*## /\t/'

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

derive: $(STAMP)  ## derive, prove and generate SYSTEM (default spacecraft) into generated/SYSTEM
	$(PY) -m derive derive $(SYSTEM)

systems: $(STAMP)  ## list the known systems
	$(PY) -m derive systems

test: $(STAMP)  ## run the test suite
	$(PY) -m pytest -q

lint: $(STAMP)  ## ruff
	$(VENV)/bin/ruff check derive runtime tests benchmarks embedded/tools

bench-derive: $(STAMP)  ## time derivation + proofs per system and M, C, G of n-link arms
	$(PY) benchmarks/bench_derive.py

clean:  ## remove the virtual environment, caches and build outputs
	rm -rf $(VENV) out build .pytest_cache .ruff_cache *.egg-info
	find . -name __pycache__ -type d -prune -exec rm -rf {} +

.PHONY: check-generated update-generated bench-c
check-generated: $(STAMP)  ## regenerate generated/spacecraft into a temp folder and diff with the committed tree
	@tmp=$$(mktemp -d); \
	$(PY) -m derive derive spacecraft --out $$tmp --force -q >/dev/null && \
	diff -r generated/spacecraft $$tmp/spacecraft && echo "generated/spacecraft is up to date"; \
	status=$$?; rm -rf $$tmp; exit $$status

update-generated: $(STAMP)  ## rewrite the committed generated/spacecraft
	$(PY) -m derive derive spacecraft --force

bench-c: $(STAMP)  ## ns per call of the generated C entry points next to their instruction counts
	$(PY) benchmarks/bench_c.py

# Feature fragments (runtime, embedded gates) add their own targets here.
-include $(sort $(wildcard mk/*.mk))
