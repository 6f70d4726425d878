"""What a test needs from the machine, checked in full; a missing piece is a skip that names it.

The suite installs nothing (.ci/run and the `make *-tools` targets do). A test that needs a tool
asks `missing(...)` for all of it: the command, and where a command alone proves nothing, a probe
(arm-none-eabi-gcc without newlib has no <math.h>; clang without its runtime cannot link
libFuzzer; gcc without libasan/libubsan cannot link a sanitized program). Each missing piece is
named with its Debian package. Probes run once per session (cached).
"""
from __future__ import annotations

import functools
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

# Command -> Debian 12 package (the names .ci/run installs).
PACKAGES = {
    "arm-none-eabi-gcc": "gcc-arm-none-eabi", "arm-none-eabi-g++": "gcc-arm-none-eabi",
    "arm-none-eabi-as": "binutils-arm-none-eabi", "arm-none-eabi-ld": "binutils-arm-none-eabi",
    "arm-none-eabi-nm": "binutils-arm-none-eabi", "arm-none-eabi-objdump": "binutils-arm-none-eabi",
    "arm-none-eabi-objcopy": "binutils-arm-none-eabi", "arm-none-eabi-size": "binutils-arm-none-eabi",
    "qemu-system-arm": "qemu-system-arm", "cppcheck": "cppcheck", "clang": "clang", "valgrind": "valgrind",
    "cmake": "cmake", "gcc": "gcc", "cc": "gcc", "make": "make", "nm": "binutils",
}
M4F_FLAGS = ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard")


def _run(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=120)


@functools.lru_cache(maxsize=None)
def _probe(name: str) -> str | None:
    """None when the piece `name` works, else what is missing (with its package)."""
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        if name == "arm-newlib":
            # The C library of the cross compiler: <math.h> and libm for the M4F multilib.
            (d / "m.c").write_text("#include <math.h>\nfloat vsa2_probe(float x);\n"
                                   "float vsa2_probe(float x) { return sinf(x) + sqrtf(x); }\n")
            res = _run(["arm-none-eabi-gcc", *M4F_FLAGS, "-nostartfiles", "-Wl,--entry=vsa2_probe", "m.c", "-lm",
                        "-o", "m.elf"], d)
            return None if res.returncode == 0 else (
                "newlib for arm-none-eabi (libnewlib-arm-none-eabi): "
                + (res.stderr.strip().splitlines() or ["arm-none-eabi-gcc failed"])[0])
        if name == "sanitizers":
            (d / "s.c").write_text("int main(void) { return 0; }\n")
            res = _run(["gcc", "-fsanitize=address,undefined", "s.c", "-o", "s"], d)
            return None if res.returncode == 0 else "gcc's sanitizer runtimes (libasan8, libubsan1)"
        if name == "libfuzzer":
            rt = _run(["clang", "-print-resource-dir"], d).stdout.strip()
            major = _run(["clang", "-dumpversion"], d).stdout.strip().split(".")[0]
            if rt and list(Path(rt, "lib", "linux").glob("libclang_rt.fuzzer-*.a")):
                return None
            return f"the libFuzzer runtime (libclang-rt-{major or '<clang major>'}-dev)"
    raise ValueError(f"unknown probe {name!r}")


PROBE_NEEDS = {"arm-newlib": ("arm-none-eabi-gcc",), "sanitizers": ("gcc",), "libfuzzer": ("clang",)}


def missing(*needs: str) -> str | None:
    """None when every need is there, else one line naming each missing piece and its package.

    A need is a command on PATH, or a probe ("arm-newlib", "sanitizers", "libfuzzer") run only
    when the commands it needs are there."""
    gone = []
    for need in needs:
        if need in PROBE_NEEDS:
            if all(shutil.which(c) for c in PROBE_NEEDS[need]):
                why = _probe(need)
                if why:
                    gone.append(why)
        elif shutil.which(need) is None:
            gone.append(f"{need} ({PACKAGES.get(need, 'not packaged')})")
    return "not installed: " + "; ".join(dict.fromkeys(gone)) if gone else None


def skip_unless(*needs: str) -> pytest.MarkDecorator:
    """A skipif mark naming the missing pieces of `needs`."""
    why = missing(*needs)
    return pytest.mark.skipif(why is not None, reason=str(why))


# The tool sets of the areas (one place, so a test cannot forget a piece).
ARM = ("arm-none-eabi-gcc", "arm-none-eabi-nm", "arm-newlib")
QEMU = ("qemu-system-arm",)
PLUGIN = ("cc", "make")  # `make qemu-plugin`: a host build; failing it is a test failure, not a skip
