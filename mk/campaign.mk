# Robustness campaigns (docs/campaign.md): the perturbed scenario over CAMPAIGN_DRAWS random plants
# per control law, on a Dask LocalCluster sized to the machine (or CAMPAIGN_FLAGS="--scheduler
# tcp://HOST:PORT"). Writes results/campaign-{paper,robust}.{json,png} and refreshes the campaign
# section of results/report.md when that report exists.
CAMPAIGN_DIR   ?= results
CAMPAIGN_DRAWS ?= 1000
CAMPAIGN_SEED  ?= 0
CAMPAIGN_FLAGS ?=

.PHONY: campaign
campaign: $(STAMP) ## both laws, CAMPAIGN_DRAWS (1000) random plants each, on Dask, into results/
	$(PY) -m vsa2gen campaign --law paper --draws $(CAMPAIGN_DRAWS) --seed $(CAMPAIGN_SEED) --out $(CAMPAIGN_DIR) $(CAMPAIGN_FLAGS)
	$(PY) -m vsa2gen campaign --law robust --draws $(CAMPAIGN_DRAWS) --seed $(CAMPAIGN_SEED) --out $(CAMPAIGN_DIR) $(CAMPAIGN_FLAGS)
