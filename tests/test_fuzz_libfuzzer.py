"""`make fuzz` for a few seconds per precision: libFuzzer (clang, ASan + UBSan) over every public
function of vsa2.h and vsa2_runtime.h, the robust law included (vsa2_robust[_aux] directly, and
vsa2_step with VSA2_LAW_ROBUST from the seeds on, fuzz/seeds/switch-* reaching each law's switching
step), and over commands interleaved with steps (fuzz/fuzz_command.c), finds no crash, no sanitizer
report and no broken contract (each target's header states its checks). CI runs it briefly here; `make fuzz` runs 20 s per target."""
from __future__ import annotations

import re
import subprocess
from pathlib import Path

import toolcheck

ROOT = Path(__file__).resolve().parent.parent
pytestmark = toolcheck.skip_unless("clang", "libfuzzer", "make")


def test_fuzz_short_run(tmp_path: Path) -> None:
    res = subprocess.run(["make", "-s", "fuzz", "FUZZ_TIME=3", f"FUZZ_BUILD={tmp_path}"], cwd=ROOT,
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-4000:]
    runs = [int(n) for n in re.findall(r"stat::number_of_executed_units:\s+(\d+)", res.stdout)]
    assert len(runs) == 4 and min(runs) > 1000, res.stdout  # two targets, two precisions
    assert not list(tmp_path.glob("crash_*"))
