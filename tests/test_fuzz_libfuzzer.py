"""`make fuzz` for a few seconds per precision: libFuzzer (clang, ASan + UBSan) over every public
function of vsa2.h and vsa2_runtime.h, the robust law included (vsa2_robust[_aux] directly, and
vsa2_step with VSA2_LAW_ROBUST from the seeds on, fuzz/seeds/switch-* reaching each law's switching
step), and over commands interleaved with steps (fuzz/fuzz_command.c), finds no crash, no sanitizer
report and no broken contract (each target's header states its checks). CI runs a fixed number of inputs per target here; `make fuzz` runs 20 s per target."""
from __future__ import annotations

import re
import subprocess
from pathlib import Path

import toolcheck

ROOT = Path(__file__).resolve().parent.parent
pytestmark = toolcheck.skip_unless("clang", "libfuzzer", "make")
# Inputs per target: the API's (about 10,000 per second here) and the commands' (about 400).
RUNS, COMMAND_RUNS = 20000, 1500


def test_fuzz_short_run(tmp_path: Path) -> None:
    # A count of inputs, not a time: on a slow 2-core machine under the other tests' load the commands'
    # target ran 839 inputs in 3 s (the time cap only stops a stuck run).
    res = subprocess.run(["make", "-s", "fuzz", f"FUZZ_RUNS={RUNS}", f"FUZZ_COMMAND_RUNS={COMMAND_RUNS}",
                          "FUZZ_TIME=120", f"FUZZ_BUILD={tmp_path}"], cwd=ROOT, capture_output=True, text=True,
                         timeout=900)
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-4000:]
    runs = [int(n) for n in re.findall(r"stat::number_of_executed_units:\s+(\d+)", res.stdout)]
    assert runs == [RUNS, COMMAND_RUNS] * 2, res.stdout  # two targets, two precisions
    assert not list(tmp_path.glob("crash_*"))
