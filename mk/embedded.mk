# Embedded gates (issue 5): Cortex-M4F cross build, processor in the loop on QEMU mps2-an386,
# analysis gates. Figures and gates go to out/target/report.json and report.md.
# Tools: gcc-arm-none-eabi, libnewlib-arm-none-eabi, qemu-system-arm, cppcheck, valgrind
# (.ci/apt/embedded.txt); without them the gates skip locally and fail when CI=true.
# SYSTEM reaches the shell quoted (see the quoting convention in the Makefile) and must be a
# system name: these gates read generated/SYSTEM.
EMBEDDED := $(PY) embedded/tools/embedded_gates.py
EMBEDDED_SYSTEM = @case $(SYSTEM_ARG) in ''|*[!A-Za-z0-9_]*|[!A-Za-z]*) \
	echo "SYSTEM must be a system name [A-Za-z][A-Za-z0-9_]* (generated/SYSTEM)" >&2; exit 2;; esac

.PHONY: target pil pil-golden pil-bad-inputs sil embedded-analysis embedded
target: $(STAMP)  ## cross-compile SYSTEM for Cortex-M4F (double, float): sizes, stack, no-double, budgets
	$(EMBEDDED_SYSTEM)
	$(EMBEDDED) target --system $(SYSTEM_ARG)

pil-golden: $(STAMP)  ## run the golden vectors on QEMU mps2-an386 and on the host: hashes must be equal
	$(EMBEDDED_SYSTEM)
	$(EMBEDDED) pil --system $(SYSTEM_ARG)

# The closed loop (issue 22): SCENARIO (default paper_mu1) at its [flight] rate (RATE=Hz
# overrides), on BOARD (embedded/boards/, default mps2_an386) in PRECISION (float|double, default
# the board's first hardware precision); T_FINAL=s shortens the run, UNGUARDED=1 updates without
# the step's dt_max refusal, PROBE=1 counts guest instructions per step, EXECUTIVE=1 runs every
# agent through the generated bare-metal executive paced by the board's timer (overruns).
FLIGHT_ARGS = $(call qv,SCENARIO) $(if $(value BOARD),--board $(call qv,BOARD),) \
  $(if $(value PRECISION),--precision $(call qv,PRECISION),) \
  $(if $(value RATE),--rate $(call qv,RATE),) $(if $(value T_FINAL),--t-final $(call qv,T_FINAL),) \
  $(if $(value UNGUARDED),--unguarded,) $(if $(value PROBE),--probe,) \
  $(if $(value EXECUTIVE),--executive,)
pil: $(STAMP)  ## closed loop of SCENARIO with the controllers on BOARD (QEMU), lockstep: digest must equal SIL's
	$(PY) embedded/tools/pil_loop.py pil $(FLIGHT_ARGS)

sil: $(STAMP)  ## the same discrete-time flight loop with the controllers on the host (SIL)
	$(PY) embedded/tools/pil_loop.py sil $(FLIGHT_ARGS)

# The bad-input matrix (tests/c/harness_bad_inputs.c) on BOARD in PRECISION under the cost probe:
# guest instructions per call, per entry point and bad-input class, worst against typical,
# gated by bad_inputs in embedded/flight_budgets.json (issue 22).
pil-bad-inputs: $(STAMP)  ## bad-input matrix of SYSTEM on BOARD (QEMU, probe): worst vs typical instructions, budgets
	$(EMBEDDED_SYSTEM)
	$(PY) embedded/tools/bad_input_probe.py --system $(SYSTEM_ARG) \
	  $(if $(value BOARD),--board $(call qv,BOARD),) \
	  $(if $(value PRECISION),--precision $(call qv,PRECISION),)

embedded-analysis: $(STAMP)  ## ASan/UBSan, valgrind, cppcheck, MISRA baseline, grep, flag hygiene, C89/C99 bad inputs
	$(EMBEDDED_SYSTEM)
	$(EMBEDDED) analysis --system $(SYSTEM_ARG)

embedded: target pil-golden pil embedded-analysis  ## every embedded gate

.PHONY: fuzz-c
fuzz-c: $(STAMP)  ## C fuzz of generated/SYSTEM under ASan/UBSan, FUZZ_CALLS per entry point (default 200000)
	$(PY) embedded/tools/fuzz_c.py --system $(SYSTEM_ARG) \
	  --calls $(if $(value FUZZ_CALLS),$(call qv,FUZZ_CALLS),200000)

.PHONY: fsw
fsw: $(STAMP)  ## flight-software glue of SYSTEM for TARGET (baremetal | cfs-eci | fprime) into OUT (default out/fsw)
	$(PY) -m elsync fsw $(SYSTEM_ARG) --target $(call qv,TARGET) $(if $(value OUT),--out $(call qv,OUT),)
