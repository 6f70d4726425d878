# N-dof arm targets (docs/arm.md). Included by the Makefile (-include mk/*.mk).
.PHONY: arm-figures arm-perf

# The arm2-collision closed loop in both precisions: results/arm/{f64,f32}/arm2-collision.{json,png}
arm-figures: $(STAMP) ## arm2-collision closed loop in both precisions into results/arm/
	$(PY) -c "from pathlib import Path; from vsa2gen.arm import scenario; \
	[print(p, scenario.run(Path('results/arm') / p, None, p)['metrics']) for p in ('f64', 'f32')]"

# Operation counts and generation times against N (planar N = 1..4 and the DH arm3)
arm-perf: $(STAMP) ## operation counts and generation times of the N-dof arm against N
	$(PY) -m vsa2gen.arm.perf 4
