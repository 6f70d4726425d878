"""Identification of a device's parameters from logged runs (`vsa2gen identify`, `vsa2gen excite`).

logs.py reads and checks the logs; filters.py holds the Gaussian smoothing kernels that filter
the model's equations; fit.py the estimator (nonlinear least squares on the filtered equations
with a block-robust covariance); excite.py the excitation plan and its simulated recording on
the project's independent plant (vsa2gen/sim); result.py the parameter file; report.py the
markdown report; cli.py the two commands. docs/identify.md describes the method.
"""
