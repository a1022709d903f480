# Runtime and the paper's scenario (issue 4). Included by the main Makefile.
SCENARIO ?= paper_mu1
.PHONY: simulate bench-sim scenarios

# SCENARIO reaches the shell quoted (see the quoting convention in the Makefile).
SCENARIO_ARG = $(call q,$(value SCENARIO))
simulate: $(STAMP)  ## run SCENARIO (default paper_mu1) into out/SCENARIO/ (figures, NPZ, metrics.json)
	@if [ ! -f scenarios/$(SCENARIO_ARG).toml ]; then \
	  echo "unknown scenario "$(SCENARIO_ARG)"; known scenarios:"; \
	  $(PY) -m runtime scenarios | sed 's/^/  /'; exit 2; fi
	$(PY) -m runtime simulate $(SCENARIO_ARG) $(if $(value QUIET),--quiet,)

scenarios: $(STAMP)  ## list the shipped scenarios
	@$(PY) -m runtime scenarios

bench-sim: $(STAMP)  ## wall time: paper scenario (C runtime vs NumPy oracle), 7/70/700 agents, bare C loop
	$(PY) benchmarks/bench_sim.py
