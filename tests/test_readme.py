"""README.md's code blocks work as printed.

- Every ```python block runs in a fresh interpreter (the worked example also prints the device
  stiffness it promises: about 2000 N mm/rad).
- Every ```c block that includes a header compiles with README's strict flags
  (compiled.STRICT_CFLAGS), with gcc and clang where present, with and without -DVSA2_SINGLE_PRECISION.
- The C API listing (the ```c block without an #include) agrees with generated/vsa2.h: its function
  declarations compile as redeclarations after the header (so every type matches), and its
  vsa2_params fields and error codes are the header's.
"""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from vsa2gen import compiled
from vsa2gen.paths import c_runtime_dir, generated_dir, repo_root

ROOT = repo_root()
pytestmark = pytest.mark.skipif(ROOT is None, reason="README.md is in the source checkout")
COMPILERS = [cc for cc in ("gcc", "clang") if shutil.which(cc)]


def blocks(lang: str) -> list[str]:
    text = (ROOT / "README.md").read_text()
    return re.findall(rf"^```{lang}\n(.*?)^```", text, re.M | re.S)


def _header_text() -> str:
    return (generated_dir() / "vsa2.h").read_text()


def test_readme_has_the_blocks() -> None:
    assert len(blocks("python")) >= 1 and len(blocks("c")) >= 3


@pytest.mark.parametrize("i", range(len(blocks("python")) if ROOT else 0))
def test_python_block_runs(i: int) -> None:
    code = blocks("python")[i]
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert res.returncode == 0, f"README python block {i}:\n{code}\n{res.stderr}"
    if "print(y[4])" in code:  # "device stiffness, about 2000 N mm/rad"
        assert 1900 < float(res.stdout.split()[-1]) < 2100, res.stdout


def _program_blocks() -> list[str]:
    return [b for b in blocks("c") if "#include" in b] if ROOT else []


@pytest.mark.skipif(not COMPILERS, reason="neither gcc nor clang on PATH")
@pytest.mark.parametrize("i", range(len(_program_blocks())))
def test_c_block_compiles_with_strict_flags(tmp_path: Path, i: int) -> None:
    code = _program_blocks()[i]
    src = tmp_path / "block.c"
    src.write_text(code)
    # Both ways, always: a snippet must not fix the precision (a bare #define VSA2_SINGLE_PRECISION
    # fails -Werror as "redefined" when the build, e.g. CMake's vsa2::vsa2_f32, passes it too).
    for cc in COMPILERS:
        for defines in [(), ("-DVSA2_SINGLE_PRECISION",)]:
            cmd = [cc, "-c", *compiled.STRICT_CFLAGS, *defines, f"-I{generated_dir()}", f"-I{c_runtime_dir()}",
                   str(src), "-o", str(tmp_path / "block.o")]
            res = subprocess.run(cmd, capture_output=True, text=True)
            assert res.returncode == 0 and not res.stderr, f"README C block {i} ({cc} {' '.join(defines)}):\n{res.stderr}"


def _listing() -> str:
    (listing,) = [b for b in blocks("c") if "#include" not in b]
    return listing


@pytest.mark.skipif(not COMPILERS, reason="neither gcc nor clang on PATH")
def test_api_listing_matches_the_header(tmp_path: Path) -> None:
    listing = re.sub(r"/\*.*?\*/", "", _listing(), flags=re.S)
    decls = re.findall(r"^int vsa2_\w+\(.*?\);", listing, re.M | re.S)
    assert len(decls) >= 5
    src = tmp_path / "listing.c"
    src.write_text('#include "vsa2.h"\n' + "\n".join(decls) + "\n")
    for cc in COMPILERS:
        for defines in ((), ("-DVSA2_SINGLE_PRECISION",)):
            res = subprocess.run([cc, "-c", *compiled.STRICT_CFLAGS, *defines, f"-I{generated_dir()}", str(src),
                                  "-o", str(tmp_path / "listing.o")], capture_output=True, text=True)
            assert res.returncode == 0 and not res.stderr, res.stderr
    # The struct fields, in order, and the error codes.
    m = re.search(r"typedef struct \{ vsa2_real ([^;]*); \} vsa2_params;", listing)
    assert m, listing
    fields = [f.strip() for f in m.group(1).split(",")]
    header = _header_text()
    hm = re.search(r"typedef struct \{\n(.*?)\} vsa2_params;", header, re.S)
    assert fields == re.findall(r"vsa2_real (\w+);", hm.group(1))  # type: ignore[union-attr]
    enum = re.search(r"enum \{ VSA2_OK = 0.*?\};", listing).group(0)  # type: ignore[union-attr]
    assert " ".join(enum.split()) in " ".join(header.split())  # the same tokens (the header's layout is clang-format's)
    # Every other function the listing names exists.
    named = re.findall(r"vsa2_\w+", re.search(r"and: (.*?)\(see the header\)", _listing(), re.S).group(1))
    for fn in named:
        assert re.search(rf"^int {fn}\(", header, re.M), fn
