# Embedded gates (issue 5): Cortex-M4F cross build, processor in the loop on QEMU mps2-an386,
# analysis gates. Figures and gates go to out/target/report.json and report.md.
# Tools: gcc-arm-none-eabi, libnewlib-arm-none-eabi, qemu-system-arm, cppcheck, valgrind
# (.ci/apt/embedded.txt); without them the gates skip locally and fail when CI=true.
EMBEDDED := $(PY) embedded/tools/embedded_gates.py

.PHONY: target pil embedded-analysis embedded
target: $(STAMP)  ## cross-compile SYSTEM for Cortex-M4F (double, float): sizes, stack, no-double, budgets
	$(EMBEDDED) target --system $(SYSTEM)

pil: $(STAMP)  ## run the golden vectors on QEMU mps2-an386 and on the host: hashes must be equal
	$(EMBEDDED) pil --system $(SYSTEM)

embedded-analysis: $(STAMP)  ## ASan/UBSan, valgrind, cppcheck, MISRA baseline, grep, flag hygiene, C89/C99 bad inputs
	$(EMBEDDED) analysis --system $(SYSTEM)

embedded: target pil embedded-analysis  ## every embedded gate
