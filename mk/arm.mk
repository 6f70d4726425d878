# N-dof arm targets (docs/arm.md). Included by the Makefile (-include mk/*.mk).
.PHONY: arm-figures arm-perf arm-scale arm-m4f

# The arm2-collision closed loop in both precisions: results/arm/{f64,f32}/arm2-collision.{json,png}
arm-figures: $(STAMP) ## arm2-collision closed loop in both precisions into results/arm/
	$(PY) -c "from pathlib import Path; from vsa2gen.arm import scenario; \
	[print(p, scenario.run(Path('results/arm') / p, None, p)['metrics']) for p in ('f64', 'f32')]"

# Operation counts and generation times against N (planar N = 1..4 and the DH arm3)
arm-perf: $(STAMP) ## operation counts and generation times of the N-dof arm against N
	$(PY) -m vsa2gen.arm.perf 4

# Robust law against N = 1..6 (planar, DH = UR5 joints 1..N, the UR5 URDF): generation time, operation
# counts, Cortex-M4F float cross-compile time and .text (docs/arm.md).
arm-scale: $(STAMP) ## robust-law code size and generation/cross-compile time for N = 1..6 (M4F float)
	$(PY) -m vsa2gen.arm.perf --scale

# Instructions per runtime step (vsa2_<arm>_step) and per call of the UR5's robust law and residual
# on the Cortex-M4F (float) and M7 (double) under QEMU (docs/arm.md); ARM=FILE for another arm.
arm-m4f: $(STAMP) ## instructions per runtime step and law call of an arm on Cortex-M4F/M7 (QEMU)
	$(PY) -m vsa2gen.arm.m4f $(ARM)
