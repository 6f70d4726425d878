# Simulation of the paper's figures: every scenario into results/ plus results/report.md.
# FIGURES_FLAGS passes options through, e.g. `make figures FIGURES_FLAGS="--precision f32"`.
FIGURES_DIR   ?= results
FIGURES_FLAGS ?=

.PHONY: figures
figures: $(STAMP) ## every simulation scenario into results/ plus results/report.md
	$(PY) -m vsa2gen simulate all --out $(FIGURES_DIR) $(FIGURES_FLAGS)
