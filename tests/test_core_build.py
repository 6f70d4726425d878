"""The generated C as a firmware engineer gets it, and the package as `pip install .` ships it.

- generated/vsa2.c compiles warning-free with compiled.STRICT_CFLAGS, in both precisions,
  with gcc and clang (each if present), at -O0 and -O2;
- the float object references no double-precision libm symbol (only sinf, asinf, ...), with
  the inline sin/cos/asin/exp (default) and with VSA2_USE_LIBM, and on a Cortex-M4F
  (arm-none-eabi-gcc, if present) no soft-double helper (__aeabi_d*);
- every exported symbol is the link name of a public function of its precision (vsa2_f32_track,
  vsa2_f64_track: vsa2gen.linknames); the .c includes only "vsa2.h" and <math.h>, the .h nothing;
- a wheel built from the checkout contains the templates and generated sources, and the
  installed copy renders generated/vsa2.{c,h} identically from another directory.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
import toolcheck

import vsa2gen
from vsa2gen import compiled, linknames
from vsa2gen.emit import MATH_FUNCTIONS
from vsa2gen.paths import generated_dir, repo_root

GEN = generated_dir()
# Double libm names the code could call (the emitter's set plus what compilers fuse them into).
DOUBLE_MATH = frozenset(MATH_FUNCTIONS) | {"sincos", "isinf", "isnan", "finite", "__finite", "__isinf",
                                           "__isnan", "__fpclassify"}
FLOAT_MATH = frozenset(f"{f}f" for f in MATH_FUNCTIONS) | {"sincosf"}
# Freestanding C compilers may emit calls to these for aggregate initialisation or copies.
COMPILER_SUPPORT = frozenset(("memset", "memcpy", "memmove"))


def _compilers() -> list[str]:
    return [cc for cc in ("gcc", "clang") if shutil.which(cc)]


def _compile(cc: str, src: Path, obj: Path, *flags: str) -> subprocess.CompletedProcess:
    cmd = [cc, "-c", *compiled.STRICT_CFLAGS, *flags, f"-I{GEN}", str(src), "-o", str(obj)]
    return subprocess.run(cmd, capture_output=True, text=True)


def _symbols(obj: Path, nm: str = "nm") -> tuple[set[str], set[str]]:
    """(undefined, defined global) symbol names of an object file."""
    def names(*args: str) -> set[str]:
        out = subprocess.run([nm, *args, str(obj)], capture_output=True, text=True, check=True).stdout
        return {line.split()[-1] for line in out.splitlines() if line.strip()}
    return names("-u"), names("-g", "--defined-only")


@pytest.fixture(scope="module")
def objects(tmp_path_factory) -> dict[tuple[str, str, str], Path]:
    if not _compilers():
        pytest.skip("neither gcc nor clang on PATH")
    out = tmp_path_factory.mktemp("obj")
    jobs = {(cc, prec, opt): (out / f"vsa2_{cc}_{prec}{opt}.o", (opt, *defines))
            for cc in _compilers()
            for prec, defines in (("f64", ()), ("f32", ("-DVSA2_SINGLE_PRECISION",)),
                                  ("f32-libm", ("-DVSA2_SINGLE_PRECISION", "-DVSA2_USE_LIBM")))
            for opt in ("-O0", "-O2")}
    with ThreadPoolExecutor(max_workers=2) as pool:  # the CI machine has 2 cores
        results = dict(zip(jobs, pool.map(lambda kv: _compile(kv[0][0], GEN / "vsa2.c", kv[1][0], *kv[1][1]),
                                          jobs.items())))
    for key, res in results.items():
        assert res.returncode == 0 and not res.stderr.strip(), (key, res.stderr)
    return {key: obj for key, (obj, _) in jobs.items()}


def test_both_compilers_available() -> None:
    missing = [cc for cc in ("gcc", "clang") if not shutil.which(cc)]
    if missing:
        pytest.skip(f"not on PATH: {', '.join(missing)} (strict builds ran with the others)")


def test_strict_builds_and_symbols(objects) -> None:
    """Warning-free builds (the fixture asserts it); exports and libm references per precision."""
    public = {"vsa2_outputs", "vsa2_track", "vsa2_react", "vsa2_observer_init", "vsa2_observer_step",
              "vsa2_spring", "vsa2_reference", "vsa2_phi_max", "vsa2_params_check"}
    header = (GEN / "vsa2.h").read_text()
    declared = linknames.public_functions(header)
    assert public <= set(declared)
    declared += linknames.internal_functions(header)  # the runtime's per-step entry points
    for (cc, prec, opt), obj in objects.items():
        undefined, defined = _symbols(obj)
        assert defined == {linknames.link_name(n, prec[:3]) for n in declared}, (cc, prec, opt, defined)
        libm = undefined - COMPILER_SUPPORT
        if prec.startswith("f32"):
            assert not (libm & DOUBLE_MATH), (cc, opt, libm & DOUBLE_MATH)
            assert libm <= FLOAT_MATH, (cc, opt, libm - FLOAT_MATH)
        else:
            assert libm <= DOUBLE_MATH, (cc, opt, libm - DOUBLE_MATH)


@toolcheck.skip_unless(*toolcheck.ARM)
def test_float_build_has_no_soft_double_on_cortex_m4f(tmp_path) -> None:
    cc = shutil.which("arm-none-eabi-gcc")
    for extra in ((), ("-DVSA2_USE_LIBM",)):
        obj = tmp_path / f"vsa2_m4f{len(extra)}.o"
        res = _compile(cc, GEN / "vsa2.c", obj, "-O2", "-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard",
                       "-mfpu=fpv4-sp-d16", "-DVSA2_SINGLE_PRECISION", *extra)
        assert res.returncode == 0 and not res.stderr.strip(), res.stderr
        undefined, defined = _symbols(obj, shutil.which("arm-none-eabi-nm") or "nm")
        soft_double = {s for s in undefined if s.startswith("__aeabi_d") or s in ("__aeabi_f2d", "__aeabi_d2f")}
        assert not soft_double, (extra, soft_double)
        assert not (undefined - COMPILER_SUPPORT) & DOUBLE_MATH, extra
        assert all(s.startswith("vsa2_f32_") for s in defined), defined


def _includes(path: Path) -> list[str]:
    return sorted(re.findall(r"^\s*#\s*include\s*(\S+)", path.read_text(), re.M))


def test_includes_only_math_h() -> None:
    """generated/ needs nothing but <math.h>: vsa2.c includes its header and the float math copied
    next to it, and so does every arm source."""
    assert _includes(GEN / "vsa2.c") == ['"vsa2.h"', '"vsa2_fast_math.h"', "<math.h>"]
    assert _includes(GEN / "vsa2_arm2.c") == ['"vsa2_arm2.h"', '"vsa2_fast_math.h"', "<math.h>"]
    assert _includes(GEN / "vsa2_fast_math.h") == ["<math.h>"]
    assert _includes(GEN / "vsa2.h") == []


def test_static_c_is_copied_once() -> None:
    """The float math is one file: templates/vsa2_fast_math.h, copied verbatim into generated/ (and next
    to an arm rendered elsewhere); no library source defines its functions itself."""
    from vsa2gen import render
    from vsa2gen.paths import template_dir

    static = (template_dir() / "vsa2_fast_math.h").read_text()
    assert render.STATIC_FILES == ("vsa2_fast_math.h",)
    assert (GEN / "vsa2_fast_math.h").read_text() == static
    assert render.render()["vsa2_fast_math.h"] == static  # the arm's render too (tests/test_arm_codegen.py)
    assert static.count("static float vsa2_expf(float x)") == 1
    for src in (GEN / "vsa2.c", GEN / "vsa2_arm2.c"):
        text = src.read_text()
        assert "vsa2_expf(float" not in text and "vsa2_sincos_wide" not in text, src.name


# ---- packaging

def _tracked_subpackages(root: Path) -> set[str]:
    """vsa2gen.* subpackages (folders with __init__.py) known to git, else on disk."""
    try:
        out = subprocess.run(["git", "ls-files", "vsa2gen"], cwd=root, capture_output=True, text=True,
                             check=True).stdout.split()
    except (OSError, subprocess.CalledProcessError):
        out = [str(p.relative_to(root)) for p in (root / "vsa2gen").rglob("__init__.py")]
    return {str(Path(f).parent).replace("/", ".") for f in out if f.endswith("__init__.py")}


@pytest.mark.slow
def test_wheel_ships_templates_and_renders_identically(tmp_path) -> None:
    root = repo_root()
    if root is None:
        pytest.skip("not running from a source checkout")
    # Build from a copy, so that setuptools' build/ and egg-info never touch the shared tree.
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy2(root / name, src / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for folder in ("vsa2gen", "templates", "generated", "c_runtime", "arms"):
        if (root / folder).is_dir():
            shutil.copytree(root / folder, src / folder, ignore=ignore)
    dist = tmp_path / "dist"
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    res = subprocess.run([*pip, "wheel", "--no-deps", "--no-build-isolation", "-w", str(dist), str(src)],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    (wheel,) = dist.glob("vsa2gen-*.whl")
    assert wheel.name.startswith(f"vsa2gen-{vsa2gen.__version__}-"), wheel.name  # version from vsa2gen/__init__.py
    names = set(zipfile.ZipFile(wheel).namelist())
    assert f"vsa2gen-{vsa2gen.__version__}.dist-info/LICENSE" in names
    for t in (*(root / "templates").glob("*.jinja"), *(root / "templates").glob("*.h")):
        assert f"vsa2gen/templates/{t.name}" in names
    assert {"vsa2gen/generated/vsa2.c", "vsa2gen/generated/vsa2.h", "vsa2gen/arms/arm2.toml"} <= names
    for pkg in _tracked_subpackages(root):
        assert f"{pkg.replace('.', '/')}/__init__.py" in names, f"{pkg} is not shipped (pyproject.toml packages)"

    site = tmp_path / "site"
    res = subprocess.run([*pip, "install", "--no-deps", "--target", str(site), str(wheel)],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    out = tmp_path / "rendered"
    script = (
        "import sys, pathlib\n"
        "import vsa2gen, vsa2gen.paths as paths, vsa2gen.render as render\n"
        f"assert pathlib.Path(vsa2gen.__file__).is_relative_to({str(site)!r}), vsa2gen.__file__\n"
        "assert paths.repo_root() is None\n"
        f"out = pathlib.Path({str(out)!r})\n"
        "render.write(render.render(), out)\n"
        "assert not render.check(render.render(), paths.generated_dir())\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VSA2GEN_BUILD_DIR")}
    env["PYTHONPATH"] = str(site)
    res = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    for name in ("vsa2.c", "vsa2.h"):
        assert (out / name).read_text() == (GEN / name).read_text(), name
    # The command line imports every subcommand's module: all of them must be installed.
    res = subprocess.run([sys.executable, "-m", "vsa2gen", "--help"], cwd=tmp_path, env=env,
                         capture_output=True, text=True)
    assert res.returncode == 0 and "generate" in res.stdout, res.stderr
    # `vsa2gen generate` of the installed package (1-dof and the default arm) equals generated/.
    cli_out = tmp_path / "cli"
    res = subprocess.run([sys.executable, "-m", "vsa2gen", "generate", "--out", str(cli_out)], cwd=tmp_path,
                         env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    for f in GEN.glob("*.[ch]"):
        assert (cli_out / f.name).read_text() == f.read_text(), f.name
    # Without --out, outside a source checkout: ./generated, never into the installed package.
    shipped = site / "vsa2gen" / "generated"
    before = {f.name: f.stat().st_mtime_ns for f in shipped.iterdir()}
    res = subprocess.run([sys.executable, "-m", "vsa2gen", "generate"], cwd=tmp_path, env=env,
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert str(Path("generated")) in res.stdout, res.stdout
    for f in GEN.glob("*.[ch]"):
        assert (tmp_path / "generated" / f.name).read_text() == f.read_text(), f.name
    assert {f.name: f.stat().st_mtime_ns for f in shipped.iterdir()} == before
