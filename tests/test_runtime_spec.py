"""One source for the runtime configuration (vsa2gen/runtime_spec.py).

- A field added to the spec table in a temporary copy of the checkout reaches the C struct and its
  id, the C range check and finiteness check, the runtime's copy and clear, the C defaults, Python's
  RuntimeConfig, CONFIG_FIELDS and marshalling, and the firmware replay's file order, with no other edit.
- The ids are today's (ABI); the C defaults equal RuntimeConfig(dt=...) field by field in both
  precisions; the rule order lets a rule run only after the fields it reads.
"""
from __future__ import annotations

import math
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import package_copy
import pytest

from vsa2gen import compiled, runtime, runtime_spec
from vsa2gen.params import ALL_PARAMS, PAPER, PRESETS, REFERENCE_FIELDS
from vsa2gen.paths import repo_root
from vsa2gen.spec import ParamSpec

ROOT = repo_root()
CC = shutil.which("cc") or shutil.which("gcc")
OK, E_NONFINITE, E_RANGE = 0, -1, -2
# Two new fields: a real of the robust law, and an enum of every law.
# The two test fields take the next free ids after the real table's (new fields keep arriving).
ID1 = max([f.id for f in runtime_spec.RUNTIME_CONFIG] + [o.id for o in runtime_spec.OTHER_IDS]) + 1
ID2 = ID1 + 1
LAST = max(runtime_spec.RUNTIME_CONFIG, key=lambda f: f.id)
NEW_FIELDS = (f'    ConfigField("x_test", "real", {ID1}, "spec propagation test", Interval(0.1, 0.9, lo_open=False), 0.25, "s",\n'
              '                law="robust"),\n'
              f'    ConfigField("mode_test", "enum", {ID2}, "enum propagation test", OneOf(("off", "on")), "on",\n'
              '                values=("off", "on")),\n')


# -- the table itself --------------------------------------------------------------------------

# The ids of 0.2.0 (ABI): they never change; fields added since take ids after them.
ABI_IDS = {"params": 1, "ref": 2, "dt": 3, "kq": 4, "ks": 5, "kr": 6, "kR": 7, "kI": 8, "r_coll": 9,
           "r_filter_hz": 10, "sigma_react": 11, "t_drop": 12, "tau_max": 13, "phi_guard": 14,
           "guard_omega": 15, "reaction_enabled": 16, "x0": 17, "law": 18, "km": 19, "phi_lim": 20,
           "retract": 21, "t_retract": 22, "t_start": 23, "safe_damping": 24, "safe_rate": 25}


COMMAND_IDS = {"reference": 26, "v_max": 27, "a_max": 28, "j_max": 29, "s_max": 30, "sigma_rate_max": 31,
               "sigma_acc_max": 32, "q_range": 33, "t_watchdog": 34}


def test_ids_are_the_abi() -> None:
    ids = {n: i for i, (n, _) in runtime.CONFIG_FIELDS.items()}
    assert {n: ids.get(n) for n in ABI_IDS} == ABI_IDS
    assert all(i > max(ABI_IDS.values()) for n, i in ids.items() if n not in ABI_IDS)
    # The commanded-motion fields , next after 0.2.0's.
    assert {n: ids[n] for n in COMMAND_IDS} == COMMAND_IDS
    # The robust law's second version.
    assert {n: ids.get(n) for n in ("tau_contact_max", "ki_link", "t_spring", "spring_range")} == \
        {"tau_contact_max": 35, "ki_link": 36, "t_spring": 37, "spring_range": 38}
    text = (ROOT / "generated" / "vsa2_runtime_config.h").read_text() if ROOT else ""
    assert "VSA2_CFG_KR_GAIN = 7," in text and "VSA2_CFG_X0 = 17," in text and "VSA2_LAW_ROBUST = 1" in text


def test_rules_run_after_the_fields_they_read() -> None:
    order = [f.name for f in runtime_spec.check_order()]
    for f in runtime_spec.RUNTIME_CONFIG:
        for dep in f.rule.reads:
            assert order.index(dep) < order.index(f.name), (f.name, dep)
    # Otherwise declaration order: the stiffness-range rules wait for phi_guard and phi_lim.
    assert order[:3] == ["params", "dt", "kq"] and order.index("ref") == order.index("phi_lim") + 1


def test_bad_tables_are_refused() -> None:
    dup = runtime_spec.RUNTIME_CONFIG + (runtime_spec.ConfigField("y", "real", 3, "dup id", runtime_spec.gt(0), 1.0),)
    with pytest.raises(ValueError, match="ids must be unique"):
        runtime_spec.validate(dup)
    reads = runtime_spec.RUNTIME_CONFIG + (runtime_spec.ConfigField(
        "y", "real", 40, "reads nothing declared", runtime_spec.ZeroOrAtLeast("nope"), 1.0),)
    with pytest.raises(ValueError, match="reads unknown fields"):
        runtime_spec.validate(reads)
    with pytest.raises(ValueError, match="kind 'vec' is invalid"):
        runtime_spec.ConfigField("y", "vec", 41, "bad kind", runtime_spec.gt(0), 1.0)


def test_simple_rules_render_c_and_text() -> None:
    iv = runtime_spec.Interval(0.0, 2.0, hi_open=False)
    assert iv.text() == "in (0, 2]"
    assert iv.c_code("v") == "((c->v > VSA2_R(0.0) && c->v <= VSA2_R(2.0)) ? VSA2_OK : VSA2_E_RANGE)"
    assert runtime_spec.ge(-1.5).text() == ">= -1.5" and "(-VSA2_R(1.5))" in runtime_spec.ge(-1.5).c_code("v")
    assert runtime_spec.ZeroOrAtLeast("dt").text() == "0 or >= dt"
    assert runtime_spec.OneOf((0, 1)).text() == "0 or 1"


# -- C defaults ---------------------------------------------------------------------------------

@pytest.fixture(scope="module", params=["f64", "f32"])
def rl(request):
    return runtime.load_runtime(request.param)


def fwtools_elements() -> list[str]:
    return [m for m, _, _ in runtime_spec.elements(runtime_spec.RUNTIME_CONFIG, [p.name for p in ALL_PARAMS],
                                                   REFERENCE_FIELDS)]


def test_element_list_covers_the_struct(rl) -> None:
    """The elements (and so the copy, clear, finiteness check and replay) account for every byte of
    vsa2_runtime_config: laid out in order, each at the next offset its size aligns (reals,
    ints), and the struct rounded up to its largest member: nothing else is in it."""
    elems = runtime_spec.elements(runtime_spec.RUNTIME_CONFIG, [p.name for p in ALL_PARAMS], REFERENCE_FIELDS)
    sizes = {"real": rl.ffi.sizeof(rl.real), "int": rl.ffi.sizeof("int")}
    off = 0
    for _, kind, _ in elems:
        n = sizes[kind]
        off = -(-off // n) * n + n
    align = max(sizes.values())
    assert -(-off // align) * align == rl.ffi.sizeof("vsa2_runtime_config")


def _c_values(c) -> list[float]:
    sys.path.insert(0, str(ROOT / "firmware"))
    import fwtools  # the replay's element order: every scalar of the struct
    return fwtools.config_values(c)


@pytest.mark.skipif(ROOT is None, reason="needs the source checkout")
@pytest.mark.parametrize("dt", [1e-4, 1e-3, 2.5e-3, 3.3e-5])
def test_c_defaults_equal_python_defaults_field_by_field(rl, dt) -> None:
    c = rl.ffi.new("vsa2_runtime_config *")
    assert rl.lib.vsa2_runtime_config_default(c, dt) == OK
    want = rl.config(runtime.RuntimeConfig(dt=dt))
    got_v, want_v = _c_values(c), _c_values(want)
    assert len(got_v) == len(fwtools_elements()) and got_v == want_v  # both the same rounding of the same double
    assert c.dt == want.dt and c.law == 0 and c.reaction_enabled == 1
    # Independent spot checks against the paper's numbers (Sect. V) and the derived gains.
    assert (c.params.r_over_l, c.params.k1, c.params.k2, c.params.M, list(c.kq)) == (1.75, 500.0, 500.0, rl.dtype(0.1),
                                                                      [360000.0, 60000.0, 3700.0, 100.0])
    assert rl.lib.vsa2_runtime_config_check(c, rl.ffi.NULL) == OK


@pytest.mark.parametrize("dt, rc, field", [
    (0.0, E_RANGE, "dt"), (-1e-4, E_RANGE, "dt"), (math.nan, E_NONFINITE, "dt"), (math.inf, E_NONFINITE, "dt"),
    (2.6e-3, E_RANGE, "guard_omega"),  # guard_omega dt = 0.52 > 0.5
])
def test_c_defaults_refuse_a_period_they_cannot_take(rl, dt, rc, field) -> None:
    c = rl.ffi.new("vsa2_runtime_config *")
    c.dt, c.kq[0], c.law = 1.0, 2.0, 1
    assert rl.lib.vsa2_runtime_config_default(c, dt) == rc
    assert set(_c_values(c)) == {0.0}  # zeroed
    # Python names the same field for the same period (a non-finite one already in RuntimeConfig).
    with pytest.raises(ValueError, match=f"field {field}="):
        rl.check(runtime.RuntimeConfig(dt=dt))
    assert rl.lib.vsa2_runtime_config_default(rl.ffi.NULL, 1e-4) == E_RANGE


def test_paper_preset_macro_is_the_python_preset() -> None:
    text = (ROOT / "generated" / "vsa2.h").read_text()
    for name, p in PRESETS.items():
        line = next(ln for ln in text.splitlines() if ln.startswith(f"#define VSA2_PARAMS_{name.upper().replace('-', '_')} "))
        values = [float(v) for v in line.replace("VSA2_R(", "").replace(")", "").split("{")[1].rstrip("}").split(",")]
        assert values == list(p.as_tuple())
    assert PAPER.as_tuple() == (1.75, 500.0, 500.0, 7.3, 0.0, 0.1, 100.0, 14.715)


# -- a new field, in a temporary copy -------------------------------------------------------------

@pytest.fixture(scope="module")
def copy(tmp_path_factory) -> Path:
    dst = package_copy.make(tmp_path_factory, "rtspec")
    spec = dst / "vsa2gen" / "runtime_spec.py"
    text = spec.read_text()
    anchor = text.index("\n)\n", text.index("RUNTIME_CONFIG: tuple[ConfigField, ...] = ("))
    spec.write_text(text[:anchor + 1] + NEW_FIELDS + text[anchor + 1:])
    package_copy.python(dst, """
        from pathlib import Path
        from vsa2gen import render
        render.write(render.render(), Path("generated"))
        """)
    return dst


def test_new_field_reaches_the_c_header(copy) -> None:
    h = (copy / "generated" / "vsa2_runtime_config.h").read_text()
    assert "    /* robust law: spec propagation test [s]; in [0.1, 0.9) */\n    vsa2_real x_test;\n" in h
    assert f"{LAST.id_name} = {LAST.id},\n    VSA2_CFG_X_TEST = {ID1},\n    VSA2_CFG_MODE_TEST = {ID2}\n}};" in h
    assert "REAL(x_test, X_TEST, ROBUST)" in h and "DEFAULT(x_test, VSA2_R(0.25))" in h
    assert "RULE(X_TEST, ROBUST, ((c->x_test >= VSA2_R(0.1) && c->x_test < VSA2_R(0.9)) ? VSA2_OK : VSA2_E_RANGE))" in h
    assert "    int mode_test;\n} vsa2_runtime_config;" in h
    assert "enum {\n    VSA2_MODE_TEST_OFF = 0,\n    VSA2_MODE_TEST_ON = 1\n};" in h
    assert "INT(mode_test, MODE_TEST, ANY)" in h and "DEFAULT(mode_test, VSA2_MODE_TEST_ON)" in h
    assert ("RULE(MODE_TEST, ANY, ((c->mode_test == VSA2_MODE_TEST_OFF || c->mode_test == VSA2_MODE_TEST_ON) ? "
            "VSA2_OK : VSA2_E_RANGE))") in h


def test_new_field_reaches_python(copy) -> None:
    base_n = len(runtime_spec.elements(runtime_spec.RUNTIME_CONFIG, [f.name for f in ALL_PARAMS], REFERENCE_FIELDS))
    out = package_copy.python(copy, f"""
        import math
        from dataclasses import fields
        from vsa2gen import runtime
        import fwtools
        assert [f.name for f in fields(runtime.RuntimeConfig)][-2:] == ["x_test", "mode_test"]
        assert runtime.RuntimeConfig().x_test == 0.25 and runtime.RuntimeConfig().mode_test == "on"
        assert "x_test: (robust law) spec propagation test [s]; in [0.1, 0.9)." in runtime.RuntimeConfig.__doc__
        assert runtime.CONFIG_FIELDS[{ID1}] == ("x_test", "in [0.1, 0.9)")
        assert runtime.CONFIG_FIELDS[{ID2}] == ("mode_test", "'off' or 'on'")
        assert fwtools.CFG_N == {base_n + 2} and fwtools.CONFIG_ELEMENTS[-2:] == ["x_test", "mode_test"]
        for prec in ("f64", "f32"):
            rl = runtime.load_runtime(prec)
            c = rl.config(runtime.RuntimeConfig(x_test=0.5, mode_test="off"))
            assert c.x_test == 0.5 and c.mode_test == 0 and fwtools.config_values(c)[-2:] == [0.5, 0.0]
            d = rl.ffi.new("vsa2_runtime_config *")
            assert rl.lib.vsa2_runtime_config_default(d, 1e-4) == 0 and d.x_test == rl.dtype(0.25)
            assert d.mode_test == rl.lib.VSA2_MODE_TEST_ON == 1
            d.mode_test = 2
            fid = rl.ffi.new("int *")
            assert rl.lib.vsa2_runtime_config_check(d, fid) == -2 and fid[0] == {ID2}
            rl.check(runtime.RuntimeConfig(x_test=0.95))  # paper law: not read, not checked
            for bad in (0.95, 0.05):
                try:
                    rl.check(runtime.RuntimeConfig(law="robust", x_test=bad))
                except ValueError as e:
                    print(e)
            try:
                runtime.RuntimeConfig(x_test=math.nan)
            except ValueError as e:
                print(e)
        try:
            runtime.RuntimeConfig(mode_test="auto")
        except ValueError as e:
            print(e)
        """)
    assert out.count("runtime config field x_test=0.95 is invalid (VSA2_E_RANGE): must be in [0.1, 0.9)") == 2
    assert out.count("runtime config field x_test=0.05 is invalid (VSA2_E_RANGE)") == 2
    assert out.count("runtime config field x_test=nan is invalid: must be finite") == 2
    assert "runtime config field mode_test='auto' is invalid: must be one of 'off', 'on'" in out


@pytest.mark.skipif(CC is None, reason="no C compiler (cc/gcc) on PATH")
@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_new_field_reaches_the_c_check_copy_and_clear(copy, tmp_path, precision) -> None:
    prog = tmp_path / "t.c"
    prog.write_text(textwrap.dedent("""
        #include "vsa2_runtime.c"
        #include <stdio.h>
        int main(void)
        {
            vsa2_runtime_config s, d;
            int field = 0;
            if (vsa2_runtime_config_default(&s, VSA2_R(1e-4)) != VSA2_OK || s.x_test != VSA2_R(0.25)) return 1;
            s.x_test = VSA2_R(0.95); /* the paper law does not read it */
            if (vsa2_runtime_config_check(&s, &field) != VSA2_OK) return 2;
            s.law = VSA2_LAW_ROBUST;
            if (vsa2_runtime_config_check(&s, &field) != VSA2_E_RANGE || field != VSA2_CFG_X_TEST) return 3;
            s.x_test = VSA2_R(0.0) / VSA2_R(0.0);
            if (vsa2_runtime_config_check(&s, &field) != VSA2_E_NONFINITE || field != VSA2_CFG_X_TEST) return 4;
            s.x_test = VSA2_R(0.5);
            if (vsa2_runtime_config_check(&s, &field) != VSA2_OK || field != VSA2_CFG_OK) return 5;
            rt_zero_config(&d);
            rt_copy_config(&d, &s);
            if (d.x_test != VSA2_R(0.5)) return 6;
            rt_zero_config(&d);
            if (d.x_test != VSA2_R(0.0)) return 7;
            puts("ok");
            return 0;
        }
        """))
    exe = tmp_path / "t"
    flags = ["-DVSA2_SINGLE_PRECISION"] if precision == "f32" else []
    res = subprocess.run([CC, *compiled.STRICT_CFLAGS, "-Wno-unused-function", *flags, "-I", str(copy / "generated"),
                          "-I", str(copy / "c_runtime"), str(prog), str(copy / "generated" / "vsa2.c"), "-lm",
                          "-o", str(exe)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True)
    assert run.returncode == 0 and run.stdout == "ok\n", run.returncode


@pytest.mark.skipif(CC is None, reason="no C compiler (cc/gcc) on PATH")
def test_new_field_reaches_the_replay(copy, tmp_path) -> None:
    """The host replay of the copy reads the new field from where fwtools writes it: a robust
    configuration inits with a valid value and is refused (init_rc VSA2_E_RANGE) with an invalid one."""
    exe = tmp_path / "replay"
    res = subprocess.run([CC, *compiled.STRICT_CFLAGS, "-O1", *(f"-I{copy / d}" for d in ("generated", "c_runtime", "firmware")),
                          str(copy / "generated" / "vsa2.c"), str(copy / "c_runtime" / "vsa2_runtime.c"),
                          str(copy / "firmware" / "replay.c"), str(copy / "firmware" / "main_host.c"), "-lm",
                          "-o", str(exe)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    out = package_copy.python(copy, f"""
        import subprocess
        from pathlib import Path
        import numpy as np
        from vsa2gen import runtime
        import fwtools
        rl = runtime.load_runtime("f64")
        x0 = [0.9, -0.9, 0.0, 0.0, 0.0, 0.0]
        for x_test in (0.5, 0.95):
            cfg = fwtools.config_values(rl.config(runtime.RuntimeConfig(law="robust", x_test=x_test)))
            inp, outp = Path("{tmp_path}") / f"in{{x_test}}.bin", Path("{tmp_path}") / f"out{{x_test}}.bin"
            fwtools.write_input(inp, cfg, np.array(x0), np.tile(x0, (3, 1)), np.zeros((3, 2)), "f64")
            subprocess.run(["{exe}", str(inp), str(outp)], check=True)
            print(x_test, fwtools.read_output(outp)["init_rc"])
        """)
    assert out.split("\n")[:2] == ["0.5 0", "0.95 -2"], out


def test_every_field_is_in_the_docs_table() -> None:
    """docs/runtime.md's validation table names every field of the spec (and nothing else)."""
    text = (ROOT / "docs" / "runtime.md").read_text()
    table = text[text.index("| field | unit | valid |"):]
    table = table[:table.index("\n\n")]
    named = {n for row in table.splitlines()[2:] for n in re.findall(r"`(\w+)`", row.split("|")[1])}
    assert named == {f.name for f in runtime_spec.RUNTIME_CONFIG} | {o.name for o in runtime_spec.OTHER_IDS}


def test_defaults_of_another_geometrys_parameters() -> None:
    """A parameter the default Params lacks (a geometry of its own) takes its ParamSpec default;
    the four-bar's come from params.PAPER."""
    specs = [ParamSpec("r_over_l", "R/L", "", 1.0, default=9.0), ParamSpec("zz", "toy", "", default=3.0)]
    got = dict(runtime_spec.default_elements(runtime_spec.RUNTIME_CONFIG, specs, ["q_init"]))
    assert got["params.r_over_l"] == "VSA2_R(1.75)" and got["params.zz"] == "VSA2_R(3.0)"
    assert got["ref.q_init"] == "VSA2_R(0.0)" and "dt" not in got and got["law"] == "VSA2_LAW_PAPER"
