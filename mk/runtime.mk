# Runtime and the paper's scenario (issue 4). Included by the main Makefile.
# Every variable reaches the shell single-quoted, unexpanded (the Makefile's qv), so
# SCENARIO='x; echo hi' is a name.
SCENARIO ?= paper_mu1
FUZZ_EXAMPLES ?= 20000
.PHONY: simulate bench-sim bench-peer bench-instr bench-scale scenarios fuzz

simulate: $(STAMP)  ## run SCENARIO (default paper_mu1; OUT=dir, GENERATED=dir optional) into out/SCENARIO/
	$(PY) -m elsync simulate $(call qv,SCENARIO) $(if $(value QUIET),--quiet,) \
	  $(if $(value OUT),--out $(call qv,OUT),) \
	  $(if $(value GENERATED),--generated $(call qv,GENERATED),)

scenarios: $(STAMP)  ## list the shipped scenarios
	@$(PY) -m elsync scenarios

bench-sim: $(STAMP)  ## wall time: paper scenario full vs masked (C runtime vs NumPy oracle), 7/70/700 agents, bare C loop; then bench-peer
	$(PY) benchmarks/bench_sim.py
	$(PY) benchmarks/bench_peer.py

bench-peer: $(STAMP)  ## elsync vs a numba peer and the SciPy implementation of the paper loop: ratios, interleaved rounds
	$(PY) benchmarks/bench_peer.py

bench-instr: $(STAMP)  ## x86-64 instructions of a paper run against its generated kernels (callgrind), rejected steps
	$(PY) benchmarks/bench_instr.py

bench-scale: $(STAMP)  ## ns per agent-evaluation at 7, 70, 700, 7000, 10^4 agents as ratios to 7 (bare C loop, interleaved)
	@mkdir -p out/bench
	$(PY) benchmarks/bench_scale.py --plot out/bench/scale.png

fuzz: $(STAMP)  ## property-based fuzz of the scenario loader, FUZZ_EXAMPLES inputs (default 20000)
	ELSYNC_FUZZ_EXAMPLES=$(call qv,FUZZ_EXAMPLES) $(PY) -m pytest -q --hypothesis-show-statistics tests/test_runtime_fuzz.py

.PHONY: ensemble
ensemble: $(STAMP)  ## mu = 100 claim over 9 integrator settings per estimate structure (markdown table)
	$(PY) benchmarks/ensemble.py
