"""`vsa2gen bench`: vsa2gen's generated C against CasADi's code generator and SymPy's C printer.

The same 1-dof control step (tracking law (12)+(13) plus one momentum-observer update) is
built from three generators in both precisions and measured in one harness (bench/ holds the
C side): host time, host instructions (callgrind), Cortex-M4F/M7 instructions (QEMU plugin of
the firmware area), .text bytes, libm calls per step, generator time, agreement with vsa2gen.
See docs/bench.md. Modules:

  problem      the benchmark configuration and its case set (operating-region states)
  sympy_peer   the law derived again with SymPy and printed by its C99 printer
  casadi_peer  CasADi's CodeGenerator on vsa2gen's own kernels
  variants     what is built: implementation sources and the glue of each variant
  toolchain    compilers, flags and the relocatable-object builds per target
  measure      running the harness: timing, callgrind, libm counts, QEMU counts
  report       results/bench.json and results/bench.md
  run          the whole pipeline; cli registers the subcommand
"""
