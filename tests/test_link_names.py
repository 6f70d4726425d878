"""Precision safety at link time, and the build-time refusal of -ffast-math.

- Every global symbol of the library objects (generated/vsa2.c, generated/vsa2_arm2.c,
  c_runtime/vsa2_runtime.c) is the precision's link name of a function its header declares
  (vsa2_f32_track / vsa2_f64_track), and nothing else.
- The hand-written runtime header carries exactly the define block linknames would generate.
- A float caller linked against the double library fails to link, naming vsa2_f32_track.
- One program links the whole library in both precisions: a float and a double TU call
  vsa2_track side by side, and each agrees with the cffi build of its precision.
- -ffast-math and -ffinite-math-only stop the compilation with the header's #error.
"""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from vsa2gen import compiled, linknames, params
from vsa2gen.paths import c_runtime_dir, generated_dir

GEN, RT = generated_dir(), c_runtime_dir()
CC = shutil.which("gcc") or shutil.which("cc")
NM = shutil.which("nm")
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (gcc/cc) on PATH")

LIBRARY = {  # source -> headers whose api blocks declare what it exports
    GEN / "vsa2.c": (GEN / "vsa2.h",),
    GEN / "vsa2_arm2.c": (GEN / "vsa2_arm2.h",),
    RT / "vsa2_runtime.c": (RT / "vsa2_runtime.h", RT / "vsa2_plan.h"),  # vsa2_plan.c, rt_*.c are parts of it
}
DEFINES = {"f32": ("-DVSA2_SINGLE_PRECISION",), "f64": ()}


def _cc(*args: str | Path, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([CC, *map(str, args)], capture_output=True, text=True, cwd=cwd)


def _obj(src: Path, out: Path, precision: str, *extra: str) -> Path:
    res = _cc("-c", *compiled.STRICT_CFLAGS, "-O1", *DEFINES[precision], *extra, f"-I{GEN}", f"-I{RT}", src,
              "-o", out)
    assert res.returncode == 0, res.stderr
    return out


@pytest.mark.parametrize("header, function", [("vsa2_runtime.h", "vsa2_step"), ("vsa2_plan.h", "vsa2_plan_eval")])
def test_runtime_header_defines_every_link_name(header: str, function: str) -> None:
    text = (RT / header).read_text()
    names = linknames.public_functions(text)
    assert function in names
    block = linknames.define_block(names)
    assert block in text, (f"c_runtime/{header}: the link-name block must list every function of its api "
                           f"block; replace it with:\n{block}")


def test_internal_block_has_link_names_and_stays_internal() -> None:
    text = (GEN / "vsa2.h").read_text()
    names = linknames.internal_functions(text)
    assert "vsa2_rt_track" in names and not set(names) & set(linknames.public_functions(text))
    assert linknames.define_block(names) in text
    # Declared only under VSA2_INTERNAL: a caller of the API does not see them.
    assert text.index("#if defined(VSA2_INTERNAL)") < text.index("vsa2gen:internal-begin")


def test_link_name_rejects_bad_input() -> None:
    assert linknames.link_name("vsa2_arm2_track", "f32") == "vsa2_f32_arm2_track"
    with pytest.raises(ValueError, match="precision 'f16' is invalid"):
        linknames.link_name("vsa2_track", "f16")
    with pytest.raises(ValueError, match="must start with 'vsa2_'"):
        linknames.link_name("track", "f64")


@pytest.mark.skipif(NM is None, reason="nm (binutils) not on PATH")
@pytest.mark.parametrize("precision", ["f32", "f64"])
def test_exported_symbols_are_the_link_names(tmp_path: Path, precision: str) -> None:
    for src, headers in LIBRARY.items():
        obj = _obj(src, tmp_path / f"{src.stem}.o", precision)
        out = subprocess.run([NM, "-g", "--defined-only", str(obj)], capture_output=True, text=True, check=True)
        defined = {line.split()[-1] for line in out.stdout.splitlines() if line.strip()}
        # The api blocks, plus vsa2.h's internal block (the runtime's per-step entry points).
        declared = [n for h in headers for n in linknames.public_functions(h.read_text())]
        declared += [n for h in headers for n in linknames.internal_functions(h.read_text())]
        assert defined == {linknames.link_name(n, precision) for n in declared}, src.name


# The inputs of CALLER (README's worked example).
TRACK_ARGS = (params.PAPER, [360000.0, 60000.0, 3700.0, 100.0], [900.0, 60.0], [0.88, -0.88, 0, 0, 0, 0],
              [0.1, 0, 0, 0, 0], [2000.0, 0, 0])
CALLER = r"""
#include <stdio.h>
#include "vsa2.h"

int main(void)
{
    static const vsa2_params P = {VSA2_R(1.75), VSA2_R(500.0), VSA2_R(500.0), VSA2_R(7.3), VSA2_R(0.0),
                                  VSA2_R(0.1), VSA2_R(100.0), VSA2_R(14.715)};
    const vsa2_real kq[4] = {VSA2_R(360000.0), VSA2_R(60000.0), VSA2_R(3700.0), VSA2_R(100.0)};
    const vsa2_real ks[2] = {VSA2_R(900.0), VSA2_R(60.0)};
    const vsa2_real x[6] = {VSA2_R(0.88), VSA2_R(-0.88), VSA2_R(0.0), VSA2_R(0.0), VSA2_R(0.0), VSA2_R(0.0)};
    const vsa2_real qd[5] = {VSA2_R(0.1), VSA2_R(0.0), VSA2_R(0.0), VSA2_R(0.0), VSA2_R(0.0)};
    const vsa2_real sd[3] = {VSA2_R(2000.0), VSA2_R(0.0), VSA2_R(0.0)};
    vsa2_real tau[2];
    int rc = vsa2_track(&P, kq, ks, x, qd, sd, tau);
    printf("%d %.9g %.9g\n", rc, (double)tau[0], (double)tau[1]);
    return 0;
}
"""


def test_float_caller_against_double_library_fails_to_link(tmp_path: Path) -> None:
    (tmp_path / "caller.c").write_text(CALLER)
    caller = _obj(tmp_path / "caller.c", tmp_path / "caller.o", "f32")
    lib64 = _obj(GEN / "vsa2.c", tmp_path / "vsa2_f64.o", "f64")
    res = _cc(caller, lib64, "-lm", "-o", tmp_path / "mixed")
    assert res.returncode != 0, "a float caller linked against the double library"
    assert re.search(r"undefined reference to [`']vsa2_f32_track'", res.stderr), res.stderr
    # The matching precision links and computes what the cffi build of the same C computes.
    lib32 = _obj(GEN / "vsa2.c", tmp_path / "vsa2_f32.o", "f32")
    res = _cc(caller, lib32, "-lm", "-o", tmp_path / "ok")
    assert res.returncode == 0, res.stderr
    rc, t1, t2 = subprocess.run([tmp_path / "ok"], capture_output=True, text=True, check=True).stdout.split()
    assert int(rc) == 0
    want = compiled.load("f32").track(*TRACK_ARGS)
    np.testing.assert_allclose([float(t1), float(t2)], want, rtol=1e-6)


# The tracking law of CALLER as a function of one precision, for a program holding both.
BOTH_TU = CALLER.replace("#include <stdio.h>\n", "").replace(
    "int main(void)", "int track_{p}(double out[2]);\nint track_{p}(double out[2])").replace(
    '    printf("%d %.9g %.9g\\n", rc, (double)tau[0], (double)tau[1]);\n    return 0;',
    "    out[0] = (double)tau[0];\n    out[1] = (double)tau[1];\n    return rc;")
BOTH_MAIN = r"""
#include <stdio.h>
int track_f32(double out[2]);
int track_f64(double out[2]);
int main(void)
{
    double a[2], b[2];
    int ra = track_f32(a), rb = track_f64(b);
    printf("%d %.17g %.17g %d %.17g %.17g\n", ra, a[0], a[1], rb, b[0], b[1]);
    return 0;
}
"""


def test_one_program_holds_both_precisions(tmp_path: Path) -> None:
    assert "int track_{p}(double out[2])" in BOTH_TU and "printf" not in BOTH_TU
    objs = []
    for p in ("f32", "f64"):
        (tmp_path / f"tu_{p}.c").write_text(BOTH_TU.replace("{p}", p))
        # The whole library of each precision: no symbol of one clashes with the other's.
        objs += [_obj(tmp_path / f"tu_{p}.c", tmp_path / f"tu_{p}.o", p),
                 *(_obj(src, tmp_path / f"{src.stem}_{p}.o", p) for src in LIBRARY)]
    (tmp_path / "main.c").write_text(BOTH_MAIN)
    objs.append(_obj(tmp_path / "main.c", tmp_path / "main.o", "f64"))
    res = _cc(*objs, "-lm", "-o", tmp_path / "both")
    assert res.returncode == 0, res.stderr
    out = subprocess.run([tmp_path / "both"], capture_output=True, text=True, check=True).stdout.split()
    for (rc, t1, t2), p in ((out[:3], "f32"), (out[3:], "f64")):
        assert int(rc) == 0
        # Each half computes exactly what the cffi build of its precision computes.
        np.testing.assert_array_equal(np.array([float(t1), float(t2)]).astype(compiled.PRECISIONS[p][2]),
                                      compiled.load(p).track(*TRACK_ARGS))
    assert float(out[1]) != float(out[4])  # two different builds really ran


@pytest.mark.parametrize("cc", [c for c in ("gcc", "clang") if shutil.which(c)] or ["gcc"])
@pytest.mark.parametrize("flag", ["-ffast-math", "-ffinite-math-only"])
def test_fast_math_fails_to_compile(tmp_path: Path, cc: str, flag: str) -> None:
    if not shutil.which(cc):
        pytest.skip(f"{cc} not on PATH")
    for src in (GEN / "vsa2.c", RT / "vsa2_runtime.c", GEN / "vsa2_arm2.c"):
        res = subprocess.run([cc, "-c", "-std=c99", flag, f"-I{GEN}", f"-I{RT}", str(src), "-o",
                              str(tmp_path / "x.o")], capture_output=True, text=True)
        assert res.returncode != 0, f"{src.name} compiled with {flag}"
        assert "do not compile with -ffast-math" in res.stderr, res.stderr
    # Without the flag the same command compiles: the #error is the flag's doing.
    res = subprocess.run([cc, "-c", "-std=c99", f"-I{GEN}", str(GEN / "vsa2.c"), "-o", str(tmp_path / "x.o")],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
