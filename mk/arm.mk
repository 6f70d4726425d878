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

# MuJoCo in the loop (docs/arm.md, "MuJoCo"): the arm-collision scenario of arm2 and of the UR5, one run
# each, and their campaigns over ARM_COLLISION_DRAWS random obstacle placements on Dask, into results/arm/.
ARM_COLLISION_DRAWS ?= 200
ARM_COLLISION_FLAGS ?=
UR5_ARGS := --urdf arms/ur5.urdf --vsa arms/ur5_vsa.toml
.PHONY: arm-collision arm-collision-campaign
arm-collision: $(STAMP) ## arm-collision in MuJoCo (robust law): arm2 and the UR5, into results/arm/{arm2,ur5}/
	$(PY) -m vsa2gen simulate arm-collision --arm arms/arm2.toml --engine mujoco --law robust --out results/arm/arm2 --quiet
	$(PY) -m vsa2gen simulate arm-collision $(UR5_ARGS) --engine mujoco --law robust --out results/arm/ur5 --quiet

arm-collision-campaign: $(STAMP) ## arm-collision campaigns, ARM_COLLISION_DRAWS (200) placements, arm2 and UR5
	$(PY) -m vsa2gen campaign --scenario arm-collision --law robust --arm arms/arm2.toml --draws $(ARM_COLLISION_DRAWS) --out results/arm $(ARM_COLLISION_FLAGS)
	$(PY) -m vsa2gen campaign --scenario arm-collision --law robust $(UR5_ARGS) --draws $(ARM_COLLISION_DRAWS) --out results/arm $(ARM_COLLISION_FLAGS)

.PHONY: arm-collision-bench
arm-collision-bench: $(STAMP) ## realtime factor of arm-collision in MuJoCo at 1 kHz (median of 5 runs), arm2 and UR5
	$(PY) -m vsa2gen.arm.collision --arm arms/arm2.toml
	$(PY) -m vsa2gen.arm.collision $(UR5_ARGS)
