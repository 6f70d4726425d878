# Soak and fault-injection campaign of the firmware runtime in the closed loop: SOAK_STEPS control
# steps per law and precision (default 1e7, about 10 min for the four runs) with injected sensor faults, torque clipping
# and parameter noise; writes results/soak.json and fails if an invariant breaks (vsa2gen/sim/soak.py).
SOAK_STEPS ?= 10000000

.PHONY: soak
soak: $(STAMP) ## soak and fault injection: 1e7 closed-loop steps per law and precision, results/soak.json
	nice $(PY) -m vsa2gen.sim.soak --steps $(SOAK_STEPS) --out results/soak.json
