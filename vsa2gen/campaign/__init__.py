"""Robustness campaigns: the perturbed scenario over thousands of random plants, on Dask.

Each draw is a random plant around the `paper` preset (draws.py) run through the `perturbed`
scenario's closed loop with the controller keeping the nominal model (evaluate.py); the draws
run as batches on a dask.distributed cluster, a LocalCluster by default (execute.py); the
result is results/campaign-LAW.json and a PNG (summary.py, plot.py), and `vsa2gen campaign`
(cli.py) ties them together. See docs/campaign.md.
"""
