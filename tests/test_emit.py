"""The C printer on its own: every operation of its table (vsa2gen.emit.OPS and REWRITES) printed
from a small CasADi Function, compiled with the strict flags in both precisions and evaluated
against CasADi's own evaluation; the float build calls only f-suffixed libm functions; an
operation outside the table fails with a message naming it."""
from __future__ import annotations

import math
import shutil
import subprocess
from fractions import Fraction

import casadi as ca
import numpy as np
import pytest

from vsa2gen import emit
from vsa2gen.compiled import STRICT_CFLAGS

X = ca.SX.sym("x", 2)
x0, x1 = X[0], X[1]

# CasADi operation -> (expression producing it, inputs (x0, x1) inside its domain).
CASES: dict[str, tuple[ca.SX, list[tuple[float, float]]]] = {
    "add": (x0 + x1, [(1.5, -0.25), (3.0, 7.0)]),
    "sub": (x0 - x1, [(1.5, -0.25), (3.0, 7.0)]),
    "mul": (x0 * x1, [(1.5, -0.25), (3.0, 7.0)]),
    "div": (x0 / x1, [(1.5, -0.25), (3.0, 7.0)]),
    "neg": (-x0, [(-2.5, 0.0), (4.0, 0.0)]),
    "lt": (x0 < x1, [(1.0, 2.0), (2.0, 2.0), (3.0, 2.0)]),
    "le": (x0 <= x1, [(1.0, 2.0), (2.0, 2.0), (3.0, 2.0)]),
    "eq": (x0 == x1, [(1.0, 2.0), (2.0, 2.0)]),
    "ne": (x0 != x1, [(1.0, 2.0), (2.0, 2.0)]),
    "and": (ca.logic_and(x0, x1), [(0.0, 1.0), (1.0, 1.0), (0.0, 0.0), (2.0, -1.0)]),
    "or": (ca.logic_or(x0, x1), [(0.0, 1.0), (1.0, 1.0), (0.0, 0.0)]),
    "not": (ca.logic_not(x0), [(0.0, 0.0), (2.0, 0.0)]),
    "sign": (ca.sign(x0), [(-3.0, 0.0), (0.0, 0.0), (2.0, 0.0)]),
    "if_else_zero": (ca.if_else(x0, x1, 0), [(1.0, 5.0), (0.0, 5.0)]),
    "sin": (ca.sin(x0), [(0.7, 0.0), (-2.0, 0.0)]),
    "cos": (ca.cos(x0), [(0.7, 0.0), (-2.0, 0.0)]),
    "tan": (ca.tan(x0), [(0.7, 0.0), (-1.2, 0.0)]),
    "asin": (ca.asin(x0), [(0.3, 0.0), (-0.9, 0.0)]),
    "acos": (ca.acos(x0), [(0.3, 0.0), (-0.9, 0.0)]),
    "atan": (ca.atan(x0), [(0.3, 0.0), (-4.0, 0.0)]),
    "atan2": (ca.atan2(x0, x1), [(0.3, -0.7), (-1.0, 2.0)]),
    "exp": (ca.exp(x0), [(0.7, 0.0), (-3.0, 0.0)]),
    "log": (ca.log(x0), [(2.5, 0.0), (0.1, 0.0)]),
    "sqrt": (ca.sqrt(x0), [(2.0, 0.0), (0.09, 0.0)]),
    "pow": (x0 ** x1, [(1.7, 2.3), (0.5, -1.5)]),
    "fabs": (ca.fabs(x0), [(-1.25, 0.0), (2.0, 0.0)]),
    "fmin": (ca.fmin(x0, x1), [(1.0, 2.0), (3.0, -2.0)]),
    "fmax": (ca.fmax(x0, x1), [(1.0, 2.0), (3.0, -2.0)]),
    "floor": (ca.floor(x0), [(2.7, 0.0), (-2.7, 0.0)]),
    "ceil": (ca.ceil(x0), [(2.7, 0.0), (-2.7, 0.0)]),
    "sinh": (ca.sinh(x0), [(0.5, 0.0), (-1.5, 0.0)]),
    "cosh": (ca.cosh(x0), [(0.5, 0.0), (-1.5, 0.0)]),
    "tanh": (ca.tanh(x0), [(0.5, 0.0), (-1.5, 0.0)]),
    "copysign": (ca.copysign(x0, x1), [(1.5, -2.0), (-1.5, 2.0)]),
    "fmod": (ca.fmod(x0, x1), [(7.5, 2.0), (-7.5, 2.0)]),
    "expm1": (ca.expm1(x0), [(1e-3, 0.0), (-0.5, 0.0)]),
    "log1p": (ca.log1p(x0), [(1e-3, 0.0), (0.5, 0.0)]),
    "hypot": (ca.hypot(x0, x1), [(3.0, 4.0), (-1.0, 0.5)]),
    # Rewritten operations (printed as another one of the table).
    "sq": (x0 ** 2, [(1.5, 0.0), (-3.0, 0.0)]),
    "twice": (x0 + x0, [(1.5, 0.0), (-3.0, 0.0)]),
    "inv": (1 / x0, [(1.5, 0.0), (-3.0, 0.0)]),
    "constpow": (x0 ** 2.5, [(1.5, 0.0), (3.0, 0.0)]),
}
PREFIX = "emt"


def _ops(f: ca.Function) -> set[str]:
    return {emit._OP[f.instruction_id(k)] for k in range(f.n_instructions())}


def _functions() -> dict[str, ca.Function]:
    return {op: ca.Function(f"k_{op}", [X], [expr], ["x"], ["y"]) for op, (expr, _) in CASES.items()}


def test_cases_cover_the_table() -> None:
    assert set(CASES) == set(emit.OPS) | set(emit.REWRITES)
    for op, f in _functions().items():
        assert op in _ops(f), f"{op}: the expression does not produce it ({sorted(_ops(f))})"
        printed = emit.REWRITES[op][0] if op in emit.REWRITES else op
        assert printed in emit.emit_function(f, emit.CodegenConfig(PREFIX)).op_counts


def _source(config: emit.CodegenConfig) -> tuple[str, str]:
    """(kernels.c, main.c): every case as `void k_OP(const emt_real x[2], emt_real y[1])`; main
    evaluates each at its inputs and prints one result per line."""
    m = config.macro
    head = ["#include <math.h>", f"#ifdef {m}_SINGLE_PRECISION", f"typedef float {config.real};",
            f"#define {m}_R(x) x##f"]
    head += [f"#define {m}_{fn.upper()} {emit.libm_name(fn, 'f32')}" for fn in emit.MATH_FUNCTIONS]
    head += ["#else", f"typedef double {config.real};", f"#define {m}_R(x) x"]
    head += [f"#define {m}_{fn.upper()} {emit.libm_name(fn, 'f64')}" for fn in emit.MATH_FUNCTIONS]
    head += ["#endif"]
    protos = [f"void k_{op}(const {config.real} x[2], {config.real} y[1]);" for op in CASES]
    kernels = head + protos
    for f in _functions().values():
        k = emit.emit_function(f, config)
        kernels += [f"void {f.name()}(const {config.real} x[2], {config.real} y[1])", "{"]
        if "x" in k.unused_inputs:
            kernels.append("    (void)x;")
        kernels += [f"    {line}" for line in k.body] + ["}"]
    main = head + ["#include <stdio.h>"] + protos + ["int main(void)", "{", f"    {config.real} x[2], y[1];"]
    for op, (_, inputs) in CASES.items():
        for a, b in inputs:
            main += [f"    x[0] = {config.literal(a)}; x[1] = {config.literal(b)};", f"    k_{op}(x, y);",
                     '    printf("%.17g\\n", (double)y[0]);']
    main += ["    return 0;", "}"]
    return "\n".join(kernels) + "\n", "\n".join(main) + "\n"


@pytest.fixture(scope="module")
def cc() -> str:
    path = shutil.which("cc") or shutil.which("gcc")
    if path is None:
        pytest.skip("no C compiler")
    return path


@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_every_operation_matches_casadi(precision, cc, tmp_path) -> None:
    kernels, main = _source(emit.CodegenConfig(prefix=PREFIX))
    (tmp_path / "kernels.c").write_text(kernels)
    (tmp_path / "main.c").write_text(main)
    flags = [*STRICT_CFLAGS, "-O2"] + (["-DEMT_SINGLE_PRECISION"] if precision == "f32" else [])
    for src in ("kernels", "main"):
        res = subprocess.run([cc, *flags, "-c", str(tmp_path / f"{src}.c"), "-o", str(tmp_path / f"{src}.o")],
                             capture_output=True, text=True)
        assert res.returncode == 0, res.stderr
    if precision == "f32":  # float-clean: the kernels call only the f-suffixed libm functions
        nm = subprocess.run(["nm", "-u", str(tmp_path / "kernels.o")], capture_output=True, text=True)
        undefined = {line.split()[-1] for line in nm.stdout.splitlines() if line.strip()}
        assert undefined <= {emit.libm_name(fn, "f32") for fn in emit.MATH_FUNCTIONS}, undefined
        assert undefined >= {"sinf", "atan2f", "powf", "hypotf"}
    exe = tmp_path / "emit_test"
    res = subprocess.run([cc, str(tmp_path / "kernels.o"), str(tmp_path / "main.o"), "-lm", "-o", str(exe)],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    got = iter(float(v) for v in subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split())
    dtype = np.float32 if precision == "f32" else np.float64
    for op, f in _functions().items():
        for a, b in CASES[op][1]:
            xin = [float(dtype(a)), float(dtype(b))]  # the inputs as the C program holds them
            want = float(f(xin))
            have = next(got)
            tol = 4 * np.finfo(dtype).eps * max(1.0, abs(want))
            assert math.isclose(have, want, rel_tol=0, abs_tol=tol), f"{op}({a}, {b}) {precision}: {have} != {want}"
    assert next(got, None) is None


def test_temporary_prefixes_come_from_the_config() -> None:
    f = ca.Function("f", [X], [ca.sin(x0) / x1 + ca.cos(x0) / x1], ["x"], ["y"])
    body = "\n".join(emit.emit_function(f, emit.CodegenConfig("lib", temp_prefix="u", recip_prefix="q")).body)
    assert "const lib_real u0 = " in body and "const lib_real q0 = LIB_R(1.0) / x[1];" in body
    assert " t0 " not in body and " r0 " not in body


def test_unsupported_operations_fail_naming_them() -> None:
    f = ca.Function("bad", [X], [ca.erf(x0) + ca.atanh(x1)], ["x"], ["y"])
    with pytest.raises(NotImplementedError, match=r"bad: CasADi operation\(s\) atanh, erf have no C form"):
        emit.emit_function(f, emit.CodegenConfig(PREFIX))
    with pytest.raises(ValueError, match="not a math function"):
        emit.libm_name("add", "f32")


# Multiply-adds: each output is a product (or a scaled input) that only one sum or difference reads,
# in every position the printer fuses; the last product is read twice and must stay a product.
X3 = ca.SX.sym("x", 3)
_P = X3[0] * X3[1]
FUSED = [_P + X3[2], X3[2] + X3[0] * X3[1] * 1.0, X3[2] - X3[0] * X3[1], X3[0] * X3[1] - X3[2],
         -2.0 * X3[0] + X3[1], X3[2] - (-3.0) * X3[0]]
SHARED = (X3[1] * X3[2]) * ((X3[1] * X3[2]) + X3[0])


def _fma_exact(a: float, b: float, c: float, dtype: type) -> float:
    """a * b + c rounded once to dtype: the exact rational value, then the nearest of the dtype's
    neighbours of a first guess (ties to even), so float32 is not rounded twice via double."""
    exact = Fraction(a) * Fraction(b) + Fraction(c)
    guess = dtype(float(exact))
    cands = [guess, np.nextafter(guess, dtype(np.inf)), np.nextafter(guess, dtype(-np.inf))]
    best = min(cands, key=lambda v: (abs(Fraction(float(v)) - exact), int(np.frombuffer(v.tobytes(), np.uint8)[0]) & 1))
    return float(best)


def test_multiply_adds_fuse_and_the_unfused_form_is_bit_exact(cc, tmp_path) -> None:
    f = ca.Function("k_fma", [X3], [ca.vertcat(*FUSED, SHARED)], ["x"], ["y"])
    config = emit.CodegenConfig(PREFIX)
    k = emit.emit_function(f, config)
    body = "\n".join(k.body)
    assert k.op_counts.get("fma", 0) == len(FUSED) + 1, body  # and the shared product's sum
    assert body.count("EMT_FMA(") == len(FUSED) + 1
    assert k.op_counts["mul"] >= 2, body  # x1 * x2 (read twice) and the last product stay products
    plain = emit.emit_function(f, emit.CodegenConfig(PREFIX, fuse_multiply_add=False))
    assert "fma" not in plain.op_counts
    n = len(FUSED) + 1
    src = ["#include <math.h>", "#include <stdio.h>", "#include <stdlib.h>", "#ifdef EMT_SINGLE_PRECISION",
           "typedef float emt_real;", "#define EMT_R(x) x##f", "#define EMT_FMAF fmaf", "#else",
           "typedef double emt_real;", "#define EMT_R(x) x", "#define EMT_FMAF fma", "#endif",
           "#if EMT_USE_FMA", "#define EMT_FMA(a, b, c) EMT_FMAF(a, b, c)", "#else",
           "#define EMT_FMA(a, b, c) ((a) * (b) + (c))", "#endif",
           f"static void k(const emt_real x[3], emt_real y[{n}])", "{",
           *[f"    {line}" for line in k.body], "}",
           "int main(int argc, char **argv)", "{", f"    emt_real x[3], y[{n}];", "    int i;", "    (void)argc;",
           "    for (i = 0; i < 3; ++i) {", "        x[i] = (emt_real)strtod(argv[1 + i], NULL);", "    }",
           "    k(x, y);", f"    for (i = 0; i < {n}; ++i) {{", '        printf("%a\\n", (double)y[i]);', "    }",
           "    return 0;", "}"]
    (tmp_path / "k.c").write_text("\n".join(src) + "\n")
    xin = (1.0 / 3.0, 3.0000001, -1.0000003)
    for precision, dtype in (("f64", np.float64), ("f32", np.float32)):
        x = [float(dtype(v)) for v in xin]
        a, b, c = x
        exact = [_fma_exact(a, b, c, dtype), _fma_exact(a, b, c, dtype), _fma_exact(-a, b, c, dtype),
                 _fma_exact(a, b, -c, dtype), _fma_exact(-2.0, a, b, dtype), _fma_exact(3.0, a, c, dtype)]
        for fused in (0, 1):
            exe = tmp_path / f"k_{precision}_{fused}"
            flags = [*STRICT_CFLAGS, "-O2", f"-DEMT_USE_FMA={fused}"] + (["-DEMT_SINGLE_PRECISION"] if precision == "f32" else [])
            res = subprocess.run([cc, *flags, str(tmp_path / "k.c"), "-lm", "-o", str(exe)], capture_output=True, text=True)
            assert res.returncode == 0, res.stderr
            out = subprocess.run([str(exe), *map(repr, x)], capture_output=True, text=True, check=True).stdout.split()
            got = [float.fromhex(v) for v in out]
            if fused:  # one rounding: the exact a * b + c rounded to the precision
                assert got[:len(FUSED)] == exact, (precision, got, exact)
            else:  # the product and the sum, each rounded: what CasADi's evaluation does in double
                want = [float(dtype(v)) for v in np.asarray(f(x)).ravel()][:len(FUSED)]
                if precision == "f64":
                    assert got[:len(FUSED)] == want, (got, want)
                two = [float(dtype(dtype(a) * dtype(b)) + dtype(c)), float(dtype(c) + dtype(dtype(a) * dtype(b))),
                       float(dtype(c) - dtype(dtype(a) * dtype(b))), float(dtype(dtype(a) * dtype(b)) - dtype(c)),
                       float(dtype(b) + dtype(-2.0) * dtype(a)), float(dtype(c) + dtype(3.0) * dtype(a))]
                assert got[:len(FUSED)] == two, (precision, got, two)
        # The inputs are chosen so that fusing changes the result: the test tells the two forms apart.
        assert exact[0] != float(dtype(dtype(a) * dtype(b)) + dtype(c)), precision
