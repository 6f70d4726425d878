"""The C library as a firmware project takes it: the CMake package, the plain-Make fragment and the
example firmware, each from a clean build directory.

- `cmake --install` of the top-level CMakeLists.txt (strict warnings on, as errors), then the host
  project examples/host finds it with find_package(vsa2 0.3) and builds a float and a double
  program; each computes what the cffi build of the same precision computes.
- vsa2.mk builds the same program with plain make in both precisions.
- examples/mps2-an386 (add_subdirectory of the package, arm-none-eabi toolchain file) builds and
  runs under QEMU: every vsa2_step returns VSA2_OK, the printed references are the closed forms
  of the reference (18) (docs/errata.md), and the closed loop tracks them.
- The strict flag lists of CMakeLists.txt and vsa2.mk are compiled.STRICT_CFLAGS.
"""
from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import toolcheck

from vsa2gen import __version__, compiled, params
from vsa2gen.paths import repo_root

ROOT = repo_root()
CMAKE = shutil.which("cmake")
pytestmark = [
    pytest.mark.skipif(ROOT is None, reason="needs the source checkout (CMakeLists.txt, examples/)"),
    toolcheck.skip_unless("cmake"),
]
GENERATOR = ["-G", "Ninja"] if shutil.which("ninja") else []
TRACK_ARGS = (params.PAPER, [360000.0, 60000.0, 3700.0, 100.0], [900.0, 60.0], [0.88, -0.88, 0, 0, 0, 0],
              [0.1, 0, 0, 0, 0], [2000.0, 0, 0])
HOST_LINE = re.compile(r"vsa2 (\S+) (float|double): vsa2_track rc (-?\d+) tau (\S+) (\S+); "
                       r"empty config rc (-?\d+) field (\d+); default config rc (-?\d+)")


def _run(cmd: list[str | Path], **kw) -> subprocess.CompletedProcess:
    res = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    assert res.returncode == 0, f"{' '.join(map(str, cmd))}\n{res.stdout}\n{res.stderr}"
    return res


def _c_compiler_id(build: Path) -> str:
    """CMAKE_C_COMPILER_ID of a configured build directory ("GNU", "Clang", ...)."""
    text = "".join(p.read_text() for p in build.glob("CMakeFiles/*/CMakeCCompiler.cmake"))
    m = re.search(r'set\(CMAKE_C_COMPILER_ID "(\w+)"\)', text)
    return m.group(1) if m else ""


def _check_host_output(out: str, precision: str) -> None:
    m = HOST_LINE.search(out)
    assert m, out
    version, kind, rc, t1, t2, rc_cfg, field, rc_def = m.groups()
    assert version == __version__ and kind == {"f32": "float", "f64": "double"}[precision]
    assert int(rc) == 0 and int(rc_def) == 0 and compiled.ERROR_NAMES[int(rc_cfg)] == "VSA2_E_RANGE"
    assert int(field) == 1  # VSA2_CFG_PARAMS: the first field checked
    want = compiled.load(precision).track(*TRACK_ARGS)
    np.testing.assert_allclose([float(t1), float(t2)], want, rtol=1e-6 if precision == "f32" else 1e-12)


def test_strict_flag_lists_are_compiled_strict_cflags() -> None:
    cm = (ROOT / "CMakeLists.txt").read_text()
    m = re.search(r"set\(VSA2_STRICT_FLAGS (.*?)\)", cm, re.S)
    assert m and m.group(1).split() == [f for f in compiled.STRICT_CFLAGS if f != "-std=c99"]
    mk = (ROOT / "vsa2.mk").read_text()
    m = re.search(r"VSA2_STRICT_CFLAGS := (.*?)\n(?!\s)", mk, re.S)
    assert m and m.group(1).replace("\\", " ").split() == list(compiled.STRICT_CFLAGS)


def test_install_then_find_package(tmp_path: Path) -> None:
    build, prefix, host = tmp_path / "build", tmp_path / "prefix", tmp_path / "host"
    _run([CMAKE, "-S", ROOT, "-B", build, *GENERATOR, "-DVSA2_STRICT_WARNINGS=ON", "-DCMAKE_EXPORT_COMPILE_COMMANDS=ON"])
    _run([CMAKE, "--build", build, "-j2"])
    _run([CMAKE, "--install", build, "--prefix", prefix])
    lib = next(d for d in ("lib", "lib64") if (prefix / d).is_dir())
    for f in ("include/vsa2/vsa2.h", "include/vsa2/vsa2_runtime.h", "include/vsa2/vsa2_arm2.h",
              f"{lib}/cmake/vsa2/vsa2Config.cmake", f"{lib}/cmake/vsa2/vsa2ConfigVersion.cmake",
              f"{lib}/libvsa2_f32.a", f"{lib}/libvsa2_f64.a", f"{lib}/libvsa2_runtime_f32.a",
              f"{lib}/libvsa2_runtime_f64.a", "share/doc/vsa2/LICENSE"):
        assert (prefix / f).is_file(), f
    # The float math is a part of the library's sources, no public header.
    assert not (prefix / "include/vsa2/vsa2_fast_math.h").exists()
    # The strict set reached every compile line of the library.
    commands = json.loads((build / "compile_commands.json").read_text())
    assert len(commands) >= 4 and all("-Wdouble-promotion -Wfloat-conversion" in c["command"] for c in commands)
    # No CMAKE_BUILD_TYPE given: Release, and the flags docs/integration.md shows (gcc).
    assert re.search(r"^CMAKE_BUILD_TYPE:STRING=Release$", (build / "CMakeCache.txt").read_text(), re.M)
    if _c_compiler_id(build) == "GNU":
        documented = dict(re.findall(r"^(libvsa2_f\d\d\.a libvsa2_runtime_f\d\d\.a): (.*)$",
                                     (ROOT / "docs" / "integration.md").read_text(), re.M))
        assert len(documented) == 2
        for c in commands:
            words = c["command"].split()[1:]
            flags = [w for i, w in enumerate(words) if not w.startswith(("-I", "-W")) and w not in ("-o", "-c")
                     and words[i - 1] not in ("-o", "-c")]
            prec = "f32" if "-DVSA2_SINGLE_PRECISION" in flags else "f64"
            assert " ".join(flags) == documented[f"libvsa2_{prec}.a libvsa2_runtime_{prec}.a"], c["command"]
    targets = (prefix / lib / "cmake" / "vsa2" / "vsa2Targets.cmake").read_text()
    for name in ("vsa2_f32", "vsa2_f64", "runtime_f32", "runtime_f64"):
        block = re.search(rf"set_target_properties\(vsa2::{name} PROPERTIES(.*?)\)", targets, re.S).group(1)
        assert ('INTERFACE_COMPILE_DEFINITIONS "VSA2_SINGLE_PRECISION"' in block) == name.endswith("f32"), block
    _run([CMAKE, "-S", ROOT / "examples" / "host", "-B", host, *GENERATOR, f"-DCMAKE_PREFIX_PATH={prefix}"])
    _run([CMAKE, "--build", host, "-j2"])
    for p in ("f32", "f64"):
        _check_host_output(_run([host / f"vsa2_host_{p}"]).stdout, p)
    # A version the package does not provide is refused by its version file.
    (tmp_path / "v" / "CMakeLists.txt").parent.mkdir()
    (tmp_path / "v" / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.16)\nproject(v C)\nfind_package(vsa2 9.0 REQUIRED CONFIG)\n")
    res = subprocess.run([CMAKE, "-S", str(tmp_path / "v"), "-B", str(tmp_path / "vb"), f"-DCMAKE_PREFIX_PATH={prefix}"],
                         capture_output=True, text=True)
    assert res.returncode != 0 and __version__ in res.stderr, res.stderr


@pytest.mark.skipif(shutil.which("make") is None or shutil.which("cc") is None, reason="make or cc not on PATH")
def test_make_fragment(tmp_path: Path) -> None:
    (tmp_path / "Makefile").write_text(
        f"VSA2_DIR := {ROOT}\n"
        f"include $(VSA2_DIR)/vsa2.mk\n"
        f"demo: {ROOT}/examples/host/main.c $(VSA2_SRC)\n"
        "\t$(CC) $(VSA2_STRICT_CFLAGS) $(VSA2_CPPFLAGS) $^ $(VSA2_LDLIBS) -o $@\n")
    for p in ("f32", "f64"):
        _run(["make", "-s", "-B", f"VSA2_PRECISION={p}", "demo"], cwd=tmp_path)
        _check_host_output(_run([tmp_path / "demo"]).stdout, p)
    res = subprocess.run(["make", "VSA2_PRECISION=f16", "demo"], cwd=tmp_path, capture_output=True, text=True)
    assert res.returncode != 0 and "VSA2_PRECISION = f16 is invalid: must be f32 or f64" in res.stderr
    # One law: the example's calls (the API, the runtime's config check) give the same output.
    _run(["make", "-s", "-B", "VSA2_PRECISION=f64", "VSA2_LAWS=paper", "demo"], cwd=tmp_path)
    _check_host_output(_run([tmp_path / "demo"]).stdout, "f64")
    res = subprocess.run(["make", "VSA2_LAWS=pid", "demo"], cwd=tmp_path, capture_output=True, text=True)
    assert res.returncode != 0 and "VSA2_LAWS = pid is invalid: must be paper, robust or both" in res.stderr


def test_cmake_runtime_laws_option(tmp_path: Path) -> None:
    """VSA2_RUNTIME_LAWS=paper compiles the runtime without the robust law; a bad value stops cmake."""
    build = tmp_path / "b"
    _run([CMAKE, "-S", ROOT, "-B", build, *GENERATOR, "-DVSA2_RUNTIME_LAWS=paper", "-DCMAKE_EXPORT_COMPILE_COMMANDS=ON"])
    cmds = json.loads((build / "compile_commands.json").read_text())
    rt = [c["command"] for c in cmds if c["file"].endswith("vsa2_runtime.c")]
    gen = [c["command"] for c in cmds if c["file"].endswith("vsa2.c")]
    assert len(rt) == 2 and all("-DVSA2_RUNTIME_NO_ROBUST_LAW" in c and "NO_PAPER" not in c for c in rt)
    assert gen and not any("VSA2_RUNTIME_NO" in c for c in gen)
    res = subprocess.run([CMAKE, "-S", str(ROOT), "-B", str(tmp_path / "bad"), "-DVSA2_RUNTIME_LAWS=pid"],
                         capture_output=True, text=True)
    assert res.returncode != 0 and "VSA2_RUNTIME_LAWS = pid is invalid: must be paper, robust or both" in res.stderr


FW_LINE = re.compile(r"t (\S+) s: q (\S+) rad \(q_d (\S+)\), sigma (\S+) N mm/rad \(sigma_d (\S+)\), "
                     r"tau (\S+) (\S+) N mm, mode (\d+)")
FW_SUMMARY = re.compile(r"max \|q - q_d\| (\S+) rad, max \|sigma - sigma_d\| (\S+) N mm/rad, "
                        r"steps not OK (\d+), faults (\d+)")


@toolcheck.skip_unless(*toolcheck.ARM, *toolcheck.QEMU)
def test_example_firmware_runs_under_qemu(tmp_path: Path) -> None:
    build = tmp_path / "example"
    # The documented command, from the repository's root with the toolchain file's relative path.
    _run([CMAKE, "-S", "examples/mps2-an386", "-B", build, *GENERATOR,
          "-DCMAKE_TOOLCHAIN_FILE=cmake/arm-none-eabi-cortex-m4f.cmake"], cwd=ROOT)
    cache = (build / "CMakeCache.txt").read_text()
    assert re.search(r"CMAKE_C_COMPILER_AR:FILEPATH=.*arm-none-eabi-gcc-ar", cache)  # really cross-compiled
    _run([CMAKE, "--build", build, "-j2"])
    elf = build / "vsa2_example.elf"
    res = subprocess.run(["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "none",
                          "-semihosting-config", "enable=on,target=native", "-kernel", str(elf)],
                         capture_output=True, text=True, timeout=300, env={**os.environ, "LC_ALL": "C"})
    out = res.stdout + res.stderr
    assert res.returncode == 0, out
    assert f"vsa2 example firmware {__version__}, float: vsa2_step at 10000 Hz, 50000 steps" in out
    rows = [tuple(map(float, m.groups())) for m in FW_LINE.finditer(out)]
    # Step k runs at t = k dt; the rows are those of steps 4999, 9999, ...
    assert [r[0] for r in rows] == [round(0.5 * k - 1e-4, 4) for k in range(1, 11)], out
    for t, q, qd, sigma, sd, tau1, tau2, mode in rows:
        # The runtime's clock and reference on the target against the closed form of (18):
        # q_d = (pi/2) s, sigma_d = 3000 - 1000 * 4 s (1 - s), s = 1/(1 + exp(4 (2.5 - t))).
        s = 1.0 / (1.0 + math.exp(4.0 * (2.5 - t)))
        assert abs(qd - math.pi / 2 * s) < 2e-5, (t, qd)
        assert abs(sd - (3000.0 - 4000.0 * s * (1 - s))) < 0.1, (t, sd)
        assert abs(q - qd) < 1e-3 and abs(sigma - sd) < 1.0 and mode == 0
        assert 0 < tau1 < 1000 and -1000 < tau2 < 0  # antagonistic preload: opposite motor torques
    m = FW_SUMMARY.search(out)
    assert m, out
    e_q, e_s, bad, faults = float(m.group(1)), float(m.group(2)), int(m.group(3)), int(m.group(4))
    # Float controller at 10 kHz with poles -20/-30: the tracking error stays well below 1e-3 rad
    # (measured 3.90e-4 rad, 0.183 N mm/rad; docs/findings.md gives 8.2e-5 rad in double).
    assert bad == 0 and faults == 0 and 0 < e_q < 1e-3 and 0 < e_s < 1.0
    # The output the README shows is this run's, to the last printed digit (a kernel change that
    # moves the float rounding must update it).
    readme = (ROOT / "examples" / "mps2-an386" / "README.md").read_text()
    shown = [tuple(map(float, m.groups())) for m in FW_LINE.finditer(readme)]
    assert shown and set(shown) <= set(rows), (shown, rows)
    m_doc = FW_SUMMARY.search(readme)
    assert m_doc and m_doc.groups() == m.groups(), (m_doc and m_doc.group(0), m.group(0))
