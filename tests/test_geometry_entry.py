"""One source per fact for geometries: a transmission geometry is one entry in vsa2gen/geometry.py.

The test registers a toy geometry, a hardening spring beta(phi) = a phi + c phi^3 with |phi| < 1.2
rad, in a temporary copy of the package, makes it the device's (geometry.ACTIVE), and runs the
derivation, the generated C, the firmware runtime and the closed-loop simulation on the reference
plant with it, with no other edit. Expectations are the toy's closed forms, typed here (its
stiffness sigma = k (beta'^2 + beta beta'') = k ((a + 3 c phi^2)^2 + 6 c phi (a phi + c phi^3))).
The other half of the rule: the four-bar's spring is typed nowhere but in the model, the one
independent implementation and the bench's peers (a grep of its closed form).

The end-to-end test takes about 15 s: it compiles the toy's library, runtime and plant from scratch
(their builds cannot be shared with the checkout's) and simulates 1.5 s."""
import re
import subprocess
from pathlib import Path

import package_copy
import pytest
import toolcheck

from vsa2gen.paths import repo_root

ROOT = repo_root()

TOY = '''

def _toy_beta(phi: ca.SX, p: Mapping[str, ca.SX]) -> ca.SX:
    return p["lin"] * phi + p["cub"] * phi**3


TOY_CUBIC = Geometry(
    name="toy_cubic",
    params=(ParamSpec("lin", "linear coefficient", "1", lower=0.0, strict=True, default=0.375),
            ParamSpec("cub", "cubic coefficient", "1/rad^2", lower=0.0, strict=False, default=0.5)),
    beta=_toy_beta,
    margin=lambda phi, p: 1.44 - phi * phi,
    phi_bound=1.2,
    phi_max=lambda p: ca.SX(1.2),
)
'''


@pytest.fixture(scope="module")
def copy(tmp_path_factory) -> Path:
    dst = package_copy.make(tmp_path_factory, "geometry")
    geo = dst / "vsa2gen" / "geometry.py"
    text = geo.read_text()
    anchor = "\n# The registered geometries by name"
    text = text.replace(anchor, TOY + anchor, 1)
    text = text.replace("for g in (VSA2_FOUR_BAR,)}", "for g in (VSA2_FOUR_BAR, TOY_CUBIC)}")
    text = text.replace("ACTIVE: Geometry = VSA2_FOUR_BAR", "ACTIVE: Geometry = TOY_CUBIC")
    assert "TOY_CUBIC)}" in text and "= TOY_CUBIC" in text
    geo.write_text(text)
    return dst


@toolcheck.skip_unless("cc")
def test_toy_geometry_runs_derivation_c_runtime_and_simulation(copy) -> None:
    out = package_copy.python(copy, """
        import math
        from pathlib import Path
        import numpy as np
        from vsa2gen import compiled, params, render, runtime
        render.write(render.render(), Path("generated"))
        P = params.PAPER
        assert (P.lin, P.cub) == (0.375, 0.5) and abs(P.phi_max - 1.2) < 1e-15

        def sigma(phi, k):  # the toy's closed form
            a, c = P.lin, P.cub
            return k * ((a + 3 * c * phi**2) ** 2 + 6 * c * phi * (a * phi + c * phi**3))

        # Derivation and generated C: the spring kernel and the domain.
        lib = compiled.load("f64")
        for phi in (-0.9, 0.0, 0.4, 1.1):
            s = lib.spring(P, 1, phi)
            assert abs(s[0] - (P.lin * phi + P.cub * phi**3)) < 1e-15, s
            assert abs(s[2] - sigma(phi, P.k1)) < 1e-11 * sigma(phi, P.k1), (phi, s[2])
        rc, _ = lib.spring(P, 1, 1.25, check=False)
        assert rc == -2
        assert abs(lib.phi_max(P) - 1.2) < 1e-15

        # The reference plant takes the same geometry.
        from vsa2gen.sim.plant import Plant, spring_terms
        assert abs(spring_terms(0.4, P, P.k1)[2] - sigma(0.4, P.k1)) < 1e-10 * sigma(0.4, P.k1)

        # Runtime and simulation: the paper's law in closed loop on the plant, the default motion.
        from vsa2gen.sim.design import DESIGN, reference
        from vsa2gen.sim.loop import matched_state, simulate
        cfg = DESIGN.config(P, DESIGN.rate_hz, law="paper")
        qd0, sd0 = reference(DESIGN.ref, 0.0)
        x0 = matched_state(P, qd0, sd0)
        tr = simulate(Plant(P), cfg, "f64", 1.5, x0, DESIGN.h_max)
        assert tr.stopped is None, tr.stopped
        print("err", float(np.max(np.abs(tr.x[:, 2] - tr.qd))), "faults", int(np.count_nonzero(tr.faults)),
              "sigma", float(np.max(np.abs(tr.sigma - tr.sigma_d) / tr.sigma_d)),
              "modes", int(np.max(tr.mode)))
        """)
    words = out.split()
    err, faults, sig, mode = float(words[1]), int(words[3]), float(words[5]), int(words[7])
    assert faults == 0 and mode == 0, out
    assert err < 1e-3 and sig < 1e-3, out


# The four-bar's spring as code writes it: beta = asin(rho sin(phi/2)) - phi/2 (asin or arcsin of
# anything, minus half the deflection) and beta' = rho cos(phi/2) / (2 sqrt(1 - u^2)) - 1/2 (a cosine
# over a square root, or times w**-0.5).
FOUR_BAR = (re.compile(r"a(?:rc)?sin\((?:[^()]|\([^()]*\))*\)\s*-\s*(?:0\.5\s*\*\s*phi|phi\s*/\s*2|h|t)\b"),
            re.compile(r"cos\((?:[^()]|\([^()]*\))*\)\s*/\s*(?:\(\s*2(?:\.0)?\s*\*\s*)?(?:\w+\.)?sqrt\(|\*\s*w\s*\*\*\s*-0?\.5"))
# Where it is typed: the model, the one independent implementation (the tests' expectation), and the
# bench's peers, which write the same model in SymPy and SymForce (comparing generators is their point).
ALLOWED = {"vsa2gen/geometry.py", "tests/independent_plant.py", "vsa2gen/bench/sympy_peer.py",
           "vsa2gen/bench/symforce_peer.py"}
# The forms the hand-typed plants used (the patterns must see each).
TYPED = ("beta = math.asin(rho * s) - h", "return asin(1.75 * sin(phi / 2)) - phi / 2",
         "beta = np.arcsin(u) - phi / 2", "const double beta = asin(s) - 0.5 * phi;",
         "dbeta = rl * np.cos(phi / 2) / (2 * np.sqrt(1 - u * u)) - 0.5",
         "*b1 = 0.5 * rl * cos(h) / sqrt(w) - 0.5;", "g1 = rho * c * w**-0.5")


def test_four_bar_spring_is_typed_only_in_the_model_and_the_independent_implementation() -> None:
    if ROOT is None:
        pytest.skip("needs the source checkout")
    assert all(any(p.search(line) for p in FOUR_BAR) for line in TYPED)
    files = subprocess.run(["git", "ls-files", "*.py", "*.c", "*.h", "*.jinja"], cwd=ROOT, capture_output=True,
                           text=True, check=True).stdout.split()
    found = {f for f in files if not f.startswith("generated/") and f != "tests/test_geometry_entry.py"  # TYPED
             and (ROOT / f).exists()
             and any(p.search((ROOT / f).read_text()) for p in FOUR_BAR)}
    assert found == ALLOWED, found ^ ALLOWED
