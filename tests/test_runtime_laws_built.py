"""One-law builds of the runtime (-DVSA2_RUNTIME_NO_ROBUST_LAW, -DVSA2_RUNTIME_NO_PAPER_LAW):
the left-out law's configuration is rejected naming `law`, the kept law steps exactly as in the
full build, and the object no longer references the left-out law's code (what lets a linker
drop it)."""
from __future__ import annotations

import dataclasses
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest
import toolcheck
from test_runtime_plant import DT, Plant, closed_loop, rest_state, scenario_config

from vsa2gen import compiled, runtime
from vsa2gen.paths import c_runtime_dir, generated_dir, repo_root

WALL = Plant(q_wall=math.pi / 4, k_wall=1e4)
# The left-out law -> (the kept law, symbols of the left-out law's code the runtime calls).
CASES = {
    "ROBUST": ("paper", {"vsa2_f32_rt_robust"}),
    "PAPER": ("robust", {"vsa2_f32_rt_track", "vsa2_f32_rt_switch", "vsa2_f32_react_aux"}),
}


def _one_law(left_out: str) -> runtime.RuntimeLib:
    full = runtime.runtime_spec()
    spec = dataclasses.replace(full, name=f"vsa2_no_{left_out.lower()}",
                               cflags=(*full.cflags, f"-DVSA2_RUNTIME_NO_{left_out}_LAW"))
    ffi, lib = compiled.build(spec, "f64")
    return runtime.RuntimeLib(ffi, lib, "f64")


@pytest.mark.parametrize("left_out", sorted(CASES))
def test_one_law_build_rejects_the_other_and_steps_as_the_full_build(left_out: str) -> None:
    kept, _ = CASES[left_out]
    other = "robust" if kept == "paper" else "paper"
    rl, full = _one_law(left_out), runtime.load_runtime("f64")
    x0 = rest_state(WALL)
    with pytest.raises(ValueError, match="law"):
        rl.runtime(scenario_config(runtime, law=other), x0)
    cfg = scenario_config(runtime, law=kept, sigma_react=1500.0)
    n = int(round(2.5 / DT))  # through the collision with the wall and the switch to the reaction
    a = closed_loop(rl.runtime(cfg, x0), WALL, x0, n, DT)
    b = closed_loop(full.runtime(cfg, x0), WALL, x0, n, DT)
    assert (a.mode == 1).any() and (a.rc == 0).all()
    np.testing.assert_array_equal(a.tau, b.tau)
    np.testing.assert_array_equal(a.mode, b.mode)


ARM_CC = "arm-none-eabi-gcc"


def _m4f_flags(*extra: str) -> list[str]:
    """The strict flags, -O2, Cortex-M4F float and the library's include folders."""
    return [*compiled.STRICT_CFLAGS, "-O2", "-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard",
            "-DVSA2_SINGLE_PRECISION", *extra, f"-I{generated_dir()}", f"-I{c_runtime_dir()}"]


@toolcheck.skip_unless(*toolcheck.ARM)
@pytest.mark.parametrize("left_out", sorted(CASES))
def test_one_law_object_drops_the_other_law(tmp_path: Path, left_out: str) -> None:
    """Cortex-M4F, -O2: the one-law object no longer references the left-out law's functions, and
    its .text is smaller than the full build's."""
    _, gone = CASES[left_out]
    flags = _m4f_flags()
    src = c_runtime_dir() / "vsa2_runtime.c"

    def build(*extra: str) -> tuple[set[str], int]:
        obj = tmp_path / f"rt{len(extra)}.o"
        subprocess.run([ARM_CC, *flags, *extra, "-c", str(src), "-o", str(obj)], check=True,
                       capture_output=True, text=True)
        nm = subprocess.run(["arm-none-eabi-nm", "-u", str(obj)], check=True, capture_output=True, text=True)
        size = subprocess.run(["arm-none-eabi-size", str(obj)], check=True, capture_output=True, text=True)
        return {line.split()[-1] for line in nm.stdout.splitlines() if line.strip()}, \
            int(size.stdout.splitlines()[1].split()[0])

    full_undef, full_text = build()
    one_undef, one_text = build(f"-DVSA2_RUNTIME_NO_{left_out}_LAW")
    assert gone <= full_undef and not gone & one_undef
    assert one_text < full_text


_MAIN = """#include "vsa2_runtime.h"
static vsa2_runtime rt;
int main(void)
{
    vsa2_runtime_config c;
    vsa2_real x[6] = {0}, tau[2];
    vsa2_telemetry t;
    vsa2_runtime_config_default(&c, VSA2_R(1e-3));
    vsa2_runtime_init(&rt, &c, x);
    vsa2_step(&rt, x, tau);
    vsa2_runtime_telemetry(&rt, &t);
    return 0;
}
"""


def _linked_library_bytes(tmp_path: Path, *extra: str) -> int:
    """.text + .rodata of vsa2.o and vsa2_runtime.o that `ld --gc-sections` keeps under a main
    calling vsa2_runtime_init, vsa2_step and vsa2_runtime_telemetry (Cortex-M4F, float, -O2; from
    the link map's input sections, newlib's own code not counted)."""
    flags = _m4f_flags("-ffunction-sections", "-fdata-sections", *extra)
    (tmp_path / "main.c").write_text(_MAIN)
    objs = []
    for src in (generated_dir() / "vsa2.c", c_runtime_dir() / "vsa2_runtime.c", tmp_path / "main.c"):
        obj = tmp_path / f"{src.stem}{len(extra)}.o"
        subprocess.run([ARM_CC, *flags, "-c", str(src), "-o", str(obj)], check=True, capture_output=True, text=True)
        objs.append(obj)
    elf, lmap = tmp_path / "a.elf", tmp_path / "a.map"
    subprocess.run([ARM_CC, *flags, "-specs=nosys.specs", "-Wl,--gc-sections", f"-Wl,-Map={lmap}", *map(str, objs),
                    "-lm", "-o", str(elf)], check=True, capture_output=True, text=True)
    lib = {str(o) for o in objs[:2]}
    # Input-section lines of the map: " .text.name  0xaddr  0xsize  file" (a long name wraps once).
    words = lmap.read_text().split("Linker script and memory map", 1)[1].split()
    total = 0
    for i, w in enumerate(words[:-3]):
        if (w.startswith(".text") or w.startswith(".rodata")) and words[i + 1].startswith("0x") and \
                words[i + 2].startswith("0x") and words[i + 3] in lib:
            total += int(words[i + 2], 16)
    return total


@toolcheck.skip_unless(*toolcheck.ARM)
def test_one_law_link_sizes_in_the_docs(tmp_path: Path) -> None:
    """docs/integration.md's linked sizes of the runtime with both laws and with one: this link's."""
    if repo_root() is None:
        pytest.skip("the docs are in the source checkout")
    both = _linked_library_bytes(tmp_path)
    paper = _linked_library_bytes(tmp_path, "-DVSA2_RUNTIME_NO_ROBUST_LAW")
    robust = _linked_library_bytes(tmp_path, "-DVSA2_RUNTIME_NO_PAPER_LAW")
    assert paper < both and robust < both
    text = " ".join((repo_root() / "docs" / "integration.md").read_text().split())
    assert (f".text + .rodata {both:,} B with both laws, **{paper:,} B** with the paper's law only, "
            f"**{robust:,} B** with the robust law only") in text, (both, paper, robust)
