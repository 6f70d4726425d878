# Benchmarks: vsa2gen's generated C vs CasADi's CodeGenerator vs SymPy's C99 printer on
# the 1-dof control step, host (time, callgrind) and Cortex-M4F/M7 (QEMU, the firmware area's
# instruction-counting plugin). Writes results/bench.json and results/bench.md; see docs/bench.md.
#
#   make bench                     the full run (a few minutes)
#   make bench BENCH_ARGS="--rounds 5 --generate-repeats 1"   a quicker one

BENCH_ARGS ?=

.PHONY: bench
bench: $(STAMP) ## vsa2gen vs CasADi (plain, float-clean), SymForce, SymPy: host, callgrind, Cortex-M instructions and cycles
	$(PY) -m vsa2gen bench $(BENCH_ARGS)

# Every float of the domains of the generated float sin/cos/asin/exp against libm (a few CPU
# minutes; the default test suite takes every 127th float). See docs/bench.md.
.PHONY: check-math
check-math: $(STAMP) ## every float of the domains of the fast float sin/cos/asin/exp against libm (minutes)
	VSA2_FAST_MATH_STRIDE=1 $(PY) -m pytest -q -s tests/test_fast_math.py
