# elsync front door. The first target used creates .venv and installs the project into it.
# `make help` lists the targets. Variables: SYSTEM (a registered name or a system module file,
# default spacecraft), OUT (output root, default generated), ALLOW_FAILED_CHECKS=1 (generate C
# even when required checks fail; recorded), REGROUP=1 (regroup non-identifiable parameters into
# base parameters; recorded), PRECISION (derive: both|double|float, the builds of
# the C library, default both; pil/sil: float|double), SCENARIO (runtime targets).
SYSTEM ?= spacecraft
OUT ?=
ALLOW_FAILED_CHECKS ?=
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp

# Quoting convention for every make variable a user can set: it reaches the shell only through
# $(call q,$(value VAR)) -- the unexpanded text (no $(shell ...) smuggled through a recursive
# variable), in single quotes with embedded quotes escaped -- so `make derive SYSTEM='x; echo
# INJECTED'` passes one argument and runs nothing. The programs then validate the value.
q = '$(subst ','\'',$(1))'
# qv: the single-quoted raw text of the variable NAMED $(1) (every recipe uses it).
qv = $(call q,$(value $(1)))
# Variables a user sets (command line or environment) become simple variables holding their raw
# text: make otherwise expands them (a `$(shell ...)` inside runs) when it exports them to recipes.
USER_VARS := SYSTEM OUT ALLOW_FAILED_CHECKS REGROUP SCENARIO GENERATED QUIET CAMPAIGN RUNS SCHEDULER \
  FUZZ_EXAMPLES FUZZ_CALLS PYTHON BOARD PRECISION RATE T_FINAL UNGUARDED PROBE EXECUTIVE TARGET
$(foreach v,$(USER_VARS),$(if $(filter command line environment,$(origin $(v))),\
  $(eval override $(v) := $$(value $(v)))))
SYSTEM_ARG := $(call qv,SYSTEM)
ifneq ($(filter-out 0 1,$(value ALLOW_FAILED_CHECKS)),)
$(error ALLOW_FAILED_CHECKS must be 0 or 1)
endif
ifneq ($(filter-out 0 1,$(value REGROUP)),)
$(error REGROUP must be 0 or 1)
endif
DERIVE_FLAGS := $(if $(filter 1,$(value ALLOW_FAILED_CHECKS)),--allow-failed-checks,) \
	$(if $(value OUT),--out $(call qv,OUT),) \
	$(if $(value PRECISION),--precision $(call qv,PRECISION),) \
	$(if $(filter 1,$(value REGROUP)),--regroup,)

.PHONY: help derive test lint clean bench-derive systems

help:  ## list the targets, one line each
	@awk -F ':.*## ' '/^[a-zA-Z0-9_.-]+:.*## / {printf "  %-20s %s\n", $$1, $$2}' \
	  $(MAKEFILE_LIST)

$(STAMP): pyproject.toml setup.py
	$(call qv,PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

derive: $(STAMP)  ## derive, prove and generate SYSTEM (name or my_arm.py; default spacecraft) into generated/SYSTEM
	$(PY) -m elsync derive $(DERIVE_FLAGS) -- $(SYSTEM_ARG)

systems: $(STAMP)  ## list the known systems (broken modules marked)
	$(PY) -m elsync systems

test: $(STAMP)  ## run the test suite (every core: pytest-xdist; the slowest 25 tests are listed)
	$(PY) -m pytest -q -n auto --dist loadgroup --durations=25

lint: $(STAMP)  ## ruff and mypy (pyproject.toml [tool.mypy]: 0 errors; strict on the public API)
	$(VENV)/bin/ruff check elsync derive runtime tests benchmarks embedded/tools setup.py
	$(VENV)/bin/mypy

bench-derive: $(STAMP)  ## time derivation + proofs per system and M, C, G of n-link arms
	$(PY) benchmarks/bench_derive.py

clean:  ## remove the virtual environment, caches and build outputs
	rm -rf $(VENV) out build .pytest_cache .ruff_cache *.egg-info
	find . -name __pycache__ -type d -prune -exec rm -rf {} +

.PHONY: check-generated update-generated bench-c bench-step
# The committed trees are the folders of generated/ that carry an elsync manifest (C libraries:
# spacecraft, spacecraft_full, the leaders-only planar_arm2 under its recorded override, whose
# kernels call sin and cos; planar_arm3's derivation reports alone). Each manifest says how it
# was made, so `check-tree --update` regenerates it the same way.
GENERATED_TREES = $(patsubst %/manifest.json,%,$(sort $(wildcard generated/*/manifest.json)))

check-generated: $(STAMP)  ## regenerate the committed generated/ trees in a temp folder; per differing file: stale or machine-dependent
	$(PY) -m elsync check-tree $(GENERATED_TREES)

update-generated: $(STAMP)  ## rewrite the committed generated/ trees the way their manifests say they were made
	$(PY) -m elsync check-tree --update $(GENERATED_TREES)

bench-c: $(STAMP)  ## ns per call of the generated C entry points, CasADi instructions, x86 Ir per call (valgrind)
	$(PY) benchmarks/bench_c.py $(if $(shell command -v valgrind),--ir,)

bench-step: $(STAMP)  ## leader_step against the code issue 8 measured at 127 ns (git history), interleaved, ratio
	$(PY) benchmarks/bench_step.py $(if $(shell command -v valgrind),--ir,)

# Feature fragments (runtime, embedded gates) add their own targets here.
-include $(sort $(wildcard mk/*.mk))
