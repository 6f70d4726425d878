"""Generated C against CasADi's own evaluation of the same Functions."""
import numpy as np


def test_outputs_match_casadi_quick(lib64, kernels, paper, rng) -> None:
    pv = np.array(paper.as_tuple())
    pm = paper.phi_max
    for _ in range(200):
        q = rng.uniform(-np.pi, np.pi)
        phi = rng.uniform(-0.95 * pm, 0.95 * pm, 2)
        x = np.array([phi[0] + q, phi[1] + q, q, *rng.normal(0, 2, 3)])
        y, b, A = lib64.outputs(paper, x)
        ref = [np.array(v).ravel() for v in kernels["outputs"](pv, x)]
        for got, want in ((y, ref[0]), (b, ref[1]), (A.ravel(), ref[2])):
            assert np.linalg.norm(got - want) <= 1e-12 * np.linalg.norm(want) + 1e-300
