"""Generated arm C: golden files, agreement with CasADi in both precisions, error codes,
description validation and the `generate --arm` command."""
from __future__ import annotations

import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from vsa2gen import render as core
from vsa2gen import compiled
from vsa2gen.arm import derive, description, library, render
from vsa2gen.cli import main
from vsa2gen.paths import generated_dir, repo_root

N = 2
# Measured over 500 random states with deflections up to 0.9 phi_max (seed 2): largest
# norm-wise relative error of the float build 1.3e-5 (y), 2.0e-5 (b), 3.0e-6 (A), 1.2e-5 (tau).
F32_RTOL = 1e-4


@pytest.fixture(scope="module")
def arm() -> description.Arm:
    return description.load(render.arm_file("arm2"))


@pytest.fixture(scope="module")
def fns(arm: description.Arm) -> dict:
    return {k.name: k.function for k in derive.kernels(arm)}


@pytest.fixture(scope="module", params=["f64", "f32"])
def lib(request: pytest.FixtureRequest, arm: description.Arm) -> library.ArmLibrary:
    return library.load(arm, request.param)


def random_state(rng: np.random.Generator, arm: description.Arm, lo: float = 0.05, hi: float = 0.9) -> np.ndarray:
    n = arm.n
    pm = np.array([l.vsa.phi_max for l in arm.links])
    q = rng.uniform(-np.pi, np.pi, n)
    ph1, ph2 = rng.uniform(lo, hi, n) * pm, -rng.uniform(lo, hi, n) * pm
    return np.concatenate([q + ph1, q + ph2, q, rng.normal(0, 2, 3 * n)])


def rel(got: np.ndarray, want: np.ndarray) -> float:
    return float(np.linalg.norm(np.ravel(got) - np.ravel(want)) / max(np.linalg.norm(want), 1e-300))


def test_committed_arm2_matches_fresh_render() -> None:
    files = render.render_file(render.arm_file("arm2"), repo_root())
    assert set(files) == {"vsa2_arm2.h", "vsa2_arm2.c", "vsa2_fast_math.h"}  # and the static C it includes
    diffs = core.check(files, generated_dir())
    assert not diffs, "generated/vsa2_arm2.* out of date; run `make generate`:\n" + "\n".join(diffs)[:20000]
    assert files == render.render_file(render.arm_file("arm2"), repo_root())


def test_generate_arm_cli_writes_and_checks(tmp_path: Path) -> None:
    toml = tmp_path / "one.toml"
    toml.write_text('name = "one"\nkind = "planar"\ngravity = [9.81, 0.0]\n'
                    '[vsa]\nr_over_l = 1.75\nk = 500.0\nB = 7.3\nD = 0.0\nDq = 1.0\n'
                    '[[link]]\nlength = 0.1\nmass = 30.0\ncom = [0.05, 0.0]\ninertia = 0.025\n')
    assert main(["generate", "--arm", str(toml), "--out", str(tmp_path)]) == 0
    assert (tmp_path / "vsa2_one.h").is_file() and (tmp_path / "vsa2_one.c").is_file()
    assert main(["generate", "--arm", str(toml), "--out", str(tmp_path), "--check"]) == 0
    (tmp_path / "vsa2_one.c").write_text("stale\n")
    assert main(["generate", "--arm", str(toml), "--out", str(tmp_path), "--check"]) == 1
    toml.write_text(toml.read_text().replace("mass = 30.0", "mass = -1.0"))
    assert main(["generate", "--arm", str(toml), "--out", str(tmp_path)]) == 2


def test_c_matches_casadi(lib: library.ArmLibrary, arm: description.Arm, fns: dict) -> None:
    rng = np.random.default_rng(11)
    tol = 1e-12 if lib.precision == "f64" else F32_RTOL
    as_lib = (lambda v: np.asarray(v, dtype=float)) if lib.precision == "f64" else \
        (lambda v: np.asarray(v, dtype=np.float32).astype(float))  # the float build sees rounded inputs
    pv = as_lib(description.param_values(arm))
    n = arm.n
    kq, ks = np.repeat([1.6e5, 3.2e4, 2400.0, 80.0], n), np.repeat([900.0, 60.0], n)
    kr, kR = np.repeat([2.2e5, 1.5e4, 220.0], n), np.full(n, 2e3)
    worst = 0.0
    for _ in range(150):
        x = random_state(rng, arm)
        y, b, A, det = lib.arm_outputs(arm, x)
        ref = [np.array(v).ravel() for v in fns["outputs"](pv, as_lib(x))]
        for got, want in ((y, ref[0]), (b, ref[1]), (A, ref[2]), ([det], ref[3])):
            worst = max(worst, rel(got, want))
        M, C, g = lib.rigid(arm, x)
        for got, want in zip((M, C, g), fns["rigid"](pv, as_lib(x))):
            worst = max(worst, rel(got, np.array(want).ravel()))
        qd = np.concatenate([x[2 * n:3 * n] + 0.01, rng.normal(0, 1, 4 * n)])
        sd = np.concatenate([np.full(n, 2000.0), rng.normal(0, 10, 2 * n)])
        r = rng.normal(0, 5, n)
        tau = lib.arm_track(arm, kq, ks, x, qd, sd)
        A_, w_, _ = (np.array(v) for v in fns["track"](pv, kq, ks, as_lib(x), as_lib(qd), as_lib(sd)))
        worst = max(worst, rel(tau, np.linalg.solve(A_.reshape(2 * n, 2 * n), w_.ravel())))
        tau = lib.arm_react(arm, kr, kR, ks, x, r, sd)
        A_, w_, _ = (np.array(v) for v in fns["react"](pv, kr, kR, ks, as_lib(x), as_lib(r), as_lib(sd)))
        worst = max(worst, rel(tau, np.linalg.solve(A_.reshape(2 * n, 2 * n), w_.ravel())))
    assert worst <= tol, f"{lib.precision}: worst relative error {worst:.3g} > {tol:g}"


@pytest.fixture(scope="module")
def arm3_rendered(tmp_path_factory: pytest.TempPathFactory) -> tuple[description.Arm, Path, dict]:
    arm3 = description.load(render.arm_file("arm3"))
    out = tmp_path_factory.mktemp("arm3")
    core.write(render.render(arm3, laws=derive.LAWS), out)   # both laws (the default from N = 3: robust only)
    return arm3, out, {k.name: k.function for k in derive.kernels(arm3, laws=derive.LAWS)}


@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_dh_arm3_c_matches_casadi(precision: str, arm3_rendered) -> None:
    """The 3-dof DH example through the same templates (built at -O0: -O2 takes ~20 s here).
    Measured worst (seed 12): 7.9e-15 in double, 5.7e-6 in float."""
    arm3, out, f = arm3_rendered
    lib = library.load(arm3, precision, out, opt="-O0")
    rnd = (lambda v: np.asarray(v, float)) if precision == "f64" else (lambda v: np.asarray(v, np.float32).astype(float))
    pv = rnd(description.param_values(arm3))
    rng = np.random.default_rng(12)
    worst = 0.0
    for _ in range(40):
        x = random_state(rng, arm3)
        y, b, A, det = lib.arm_outputs(lib.default_params(), x)
        ref = [np.array(v).ravel() for v in f["outputs"](pv, rnd(x))]
        worst = max(worst, *(rel(g, w) for g, w in ((y, ref[0]), (b, ref[1]), (A, ref[2]), ([det], ref[3]))))
    assert worst <= (1e-12 if precision == "f64" else F32_RTOL), worst


def test_default_params_are_the_description(arm: description.Arm) -> None:
    lib = library.load(arm, "f64")
    np.testing.assert_array_equal(lib.pack(lib.default_params()), description.param_values(arm))
    assert lib.arm_params_check(lib.default_params()) == 0
    pm = lib.arm_phi_max(arm)
    np.testing.assert_allclose(pm, [2 * math.asin(1 / l.vsa.r_over_l) for l in arm.links], rtol=1e-15)


def test_float_object_calls_only_float_math(tmp_path: Path) -> None:
    src = generated_dir() / "vsa2_arm2.c"
    obj = compiled.compile_object(src, tmp_path / "a.o", (*compiled.STRICT_CFLAGS, "-O1", "-DVSA2_SINGLE_PRECISION"),
                                  (generated_dir(),))
    try:
        out = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True).stdout
    except FileNotFoundError:
        pytest.skip("nm (binutils) not installed")
    undefined = {line.split()[-1] for line in out.splitlines() if line.strip()}
    double_math = {s for s in undefined if not s.endswith("f") and not s.startswith("_")}
    assert undefined and not double_math, f"float build references {sorted(double_math)}"


def test_error_codes_zero_outputs(lib: library.ArmLibrary, arm: description.Arm) -> None:
    rng = np.random.default_rng(5)
    n = arm.n
    x = random_state(rng, arm)
    kq, ks, kr = np.ones(4 * n), np.ones(2 * n), np.ones(3 * n)
    qd, sd = np.zeros(5 * n), np.concatenate([np.full(n, 2000.0), np.zeros(2 * n)])
    E = compiled.ERROR_NAMES

    def code(rc_out: tuple) -> str:
        rc, outs = rc_out
        for o in outs if isinstance(outs, tuple) else (outs,):
            assert np.all(np.asarray(o) == 0), f"outputs not zeroed on {E[rc]}"
        return E[rc]

    bad = x.copy()
    bad[3] = np.nan
    assert code(lib.arm_outputs(arm, bad, check=False)) == "VSA2_E_NONFINITE"
    assert code(lib.arm_track(arm, kq, ks, bad, qd, sd, check=False)) == "VSA2_E_NONFINITE"
    assert code(lib.rigid(arm, bad, check=False)) == "VSA2_E_NONFINITE"
    qd_bad = qd.copy()
    qd_bad[-1] = np.inf
    assert code(lib.arm_track(arm, kq, ks, x, qd_bad, sd, check=False)) == "VSA2_E_NONFINITE"
    far = x.copy()
    far[1] = far[2 * n + 1] + 1.01 * arm.links[1].vsa.phi_max  # joint 2, motor 1 past phi_max
    assert code(lib.arm_outputs(arm, far, check=False)) == "VSA2_E_RANGE"
    assert code(lib.arm_react(arm, kr, np.ones(n), ks, far, np.zeros(n), sd, check=False)) == "VSA2_E_RANGE"
    sing = x.copy()
    sing[n] = sing[0]  # theta1 = theta2 at joint 1: A singular
    assert code(lib.arm_track(arm, kq, ks, sing, qd, sd, check=False)) == "VSA2_E_SINGULAR"
    assert code(lib.arm_react(arm, kr, np.ones(n), ks, sing, np.zeros(n), sd, check=False)) == "VSA2_E_SINGULAR"
    vals = description.param_values(arm)
    for field, value, want in (("k2", -1.0, "VSA2_E_RANGE"), ("Izz", 0.0, "VSA2_E_RANGE"),
                               ("r_over_l", 1.0, "VSA2_E_RANGE"), ("m", np.nan, "VSA2_E_NONFINITE")):
        off = 0
        for f in description.param_fields(arm):
            if f.name == field:
                break
            off += f.size
        pv = list(vals)
        pv[off + 1] = value
        assert E[lib.arm_params_check(pv)] == want, field
        assert code(lib.arm_outputs(pv, x, check=False)) == want, field
    null = lib.ffi.NULL
    assert lib.lib.vsa2_arm2_outputs(null, null, null, null, null, null) == -2
    assert lib.lib.vsa2_arm2_default_params(null) == -2
    obs = lib.ffi.new("vsa2_arm2_observer *")  # zeroed: never initialised
    r = lib.ffi.new(f"{lib.real}[{n}]")
    xs = lib.ffi.new(f"{lib.real}[{6 * n}]")
    taus = lib.ffi.new(f"{lib.real}[{2 * n}]")
    assert lib.lib.vsa2_arm2_observer_step(obs, xs, taus, r) == -2
    with pytest.raises(compiled.Vsa2Error):
        lib.arm_observer(arm, [100.0, -1.0], 1e-3, x)


def _arm_dict() -> dict:
    return {"name": "t", "kind": "planar", "gravity": [9.81, 0.0],
            "vsa": {"r_over_l": 1.75, "k": 500.0, "B": 7.3, "D": 0.0, "Dq": 1.0},
            "link": [{"length": 0.1, "mass": 30.0, "com": [0.05, 0.0], "inertia": 0.025}]}


@pytest.mark.parametrize("change, message", [
    (lambda d: d["link"][0].update(mass=-1.0), "link[0].mass = -1.0 is invalid: must be >= 0"),
    (lambda d: d["link"][0].update(com=[0.05]), "link[0].com = [0.05] is invalid: must be a list of 2 numbers"),
    (lambda d: d["link"][0].update(colour="red"), "link[0].colour = 'red' is invalid: must be absent: the keys of "
                                                  "link[0] are length, mass, com, inertia, vsa"),
    (lambda d: d["link"][0].pop("inertia"), "link[0].inertia = <missing> is invalid: must be given (Izz"),
    (lambda d: d["link"][0].update(vsa={"k2": 0.0}), "link[0].vsa.k2 = 0.0 is invalid: must be > 0"),
    (lambda d: d["link"][0].update(vsa={"k": 0.0}), "link[0].vsa.k = 0.0 is invalid: must be > 0"),
    (lambda d: d["link"][0].update(vsa={"k": 400.0, "k1": 300.0}),
     "link[0].vsa.k = 400.0 is invalid: must be absent when k1 are given (k sets both)"),
    (lambda d: d["link"][0].update(vsa={"kk": 1.0}), "link[0].vsa.kk = 1.0 is invalid: must be absent"),
    (lambda d: d["link"][0].update(length=[0.15]), "link[0].length = [0.15] is invalid: must be a number (not a list)"),
    (lambda d: d["link"][0].update(inertia=[0.025]), "link[0].inertia = [0.025] is invalid: must be a number"),
    (lambda d: d["link"][0].update(mass="30"), "link[0].mass = '30' is invalid: must be a number"),
    (lambda d: d["link"][0].update(mass=True), "link[0].mass = True is invalid: must be a number"),
    (lambda d: d["vsa"].update(r_over_l=0.5), "vsa.r_over_l = 0.5 is invalid: must be > 1"),
    (lambda d: d["vsa"].pop("k"), "vsa.k1 = <missing> is invalid: must be given (spring stiffness of side 1 [torque/rad], > 0)"),
    (lambda d: d.pop("vsa"), "vsa = <missing> is invalid: must be given (a [vsa] table with r_over_l, k1, k2, B, D, Dq, k)"),
    (lambda d: d.pop("kind"), "kind = <missing> is invalid"),
    (lambda d: d.update(vsa=3.0), "vsa = 3.0 is invalid: must be a table"),
    (lambda d: d.update(colour="red"), "colour = 'red' is invalid: must be absent: the keys at the top are name"),
    (lambda d: d.update(name="Arm-2"), "name = 'Arm-2' is invalid"),
    (lambda d: d.update(kind="scara"), "kind = 'scara' is invalid: must be one of 'planar', 'dh'"),
    (lambda d: d.update(gravity=[0.0, 0.0, -9.81]), "gravity = [0.0, 0.0, -9.81] is invalid: must be a list of 2"),
    (lambda d: d.update(gravity=9.81), "gravity = 9.81 is invalid: must be a list of 2 numbers"),
    (lambda d: d.update(link=[]), "link = [] is invalid: must be an array of tables"),
    (lambda d: d.update(link=d["link"] * 7), "link = '7 links' is invalid: must be 1 to 6 links"),
])
def test_description_errors_name_the_field(change, message: str) -> None:
    """One layout for every error: `FILE: path.to.field = value is invalid: must be ...`."""
    d = _arm_dict()
    change(d)
    with pytest.raises(ValueError) as err:
        description.from_dict(d, "x.toml")
    assert str(err.value).startswith("x.toml: ") and " is invalid: must be " in str(err.value)
    assert message in str(err.value)


def test_defaults_are_reported() -> None:
    notes: list[str] = []
    d = _arm_dict()
    d.update(kind="dh", gravity=[0.0, 0.0, -9.81])
    d["link"][0].update(com=[0.05, 0.0, 0.0], inertia=[0.01, 0.01, 0.01, 0.0, 0.0, 0.0], alpha=0.5)
    arm = description.from_dict(d, "x.toml", notes)
    assert notes == ["x.toml: units = 'mass g, length m, time s: torque N mm, inertia kg m mm' (default)",
                     "x.toml: link[0].d = 0.0 (default)", "x.toml: link[0].theta_offset = 0.0 (default)"]
    assert (arm.links[0].d, arm.links[0].alpha, arm.links[0].theta_offset) == (0.0, 0.5, 0.0)
    notes.clear()
    description.from_dict({**_arm_dict(), "units": "SI"}, "y.toml", notes)
    assert notes == []                                 # planar links have no defaults


def test_python_arm_errors_use_the_layout() -> None:
    link = description.Link(a=0.1, m=-1.0, com=(0.05, 0.0), inertia=(0.025,))
    with pytest.raises(ValueError, match=r"^arm: link\[0\].mass = -1.0 is invalid: must be >= 0$"):
        description.Arm("t", "planar", (link,), (9.81, 0.0))


def test_dh_inertia_must_be_positive_definite() -> None:
    d = _arm_dict()
    d.update(kind="dh", gravity=[0.0, 0.0, -9.81])
    d["link"][0].update(com=[0.05, 0.0, 0.0], inertia=[0.01, 0.01, 0.01, 0.02, 0.0, 0.0])
    with pytest.raises(ValueError, match="link\\[0\\].inertia = .* is invalid: must be a positive definite tensor"):
        description.from_dict(d)
    d["link"][0].update(inertia=[0.01, 0.01, 0.01, 0.001, 0.0, 0.0])
    assert description.from_dict(d).n == 1


def test_shipped_arm_files_load() -> None:
    for name in ("arm2", "arm3"):
        a = description.load(render.arm_file(name))
        assert a.name == name and a.prefix == f"vsa2_{name}"
