"""Numbers in the docs that a cheap measurement produces, compared with that measurement (the
heavy ones are compared where they are measured: the firmware report in test_firmware_replay.py,
the example's output in test_integration.py)."""
from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest
import toolcheck

from vsa2gen import cli
from vsa2gen.bench import cli as bench_cli
from vsa2gen.bench.variants import GENERATORS
from vsa2gen.paths import c_runtime_dir, generated_dir, repo_root
from vsa2gen.sim import scenarios

ROOT = repo_root()
pytestmark = pytest.mark.skipif(ROOT is None, reason="the docs are in the source checkout")


def _sizeof_runtime(tmp_path: Path, precision: str) -> int:
    src = tmp_path / "size.c"
    src.write_text('#include <stdio.h>\n#include "vsa2_runtime.h"\n'
                   'int main(void) { printf("%u\\n", (unsigned)sizeof(vsa2_runtime)); return 0; }\n')
    exe = tmp_path / f"size_{precision}"
    subprocess.run(["cc", "-std=c99", *(["-DVSA2_SINGLE_PRECISION"] if precision == "f32" else []),
                    f"-I{generated_dir()}", f"-I{c_runtime_dir()}", str(src), "-o", str(exe)], check=True)
    return int(subprocess.run([exe], capture_output=True, text=True, check=True).stdout)


@toolcheck.skip_unless("cc")
def test_runtime_struct_size_in_the_docs(tmp_path: Path) -> None:
    f32, f64 = _sizeof_runtime(tmp_path, "f32"), _sizeof_runtime(tmp_path, "f64")
    runtime = (ROOT / "docs" / "runtime.md").read_text()
    assert f"caller-allocated, {f32} B on Cortex-M4F (float)" in runtime
    assert f"`sizeof(vsa2_runtime)`: {f32} B float / {f64} B double" in runtime
    readme = (ROOT / "README.md").read_text()
    assert f"/* {f32} B on a Cortex-M4F */" in readme and f"{f32} B of state" in readme
    assert re.search(rf"\| `sizeof\(vsa2_runtime\)` \| {f32} B \| {f64} B \|", (ROOT / "docs" / "firmware.md").read_text())


def test_simulation_doc_lists_the_scenarios_taking_law() -> None:
    text = (ROOT / "docs" / "simulation.md").read_text()
    m = re.search(r"Scenarios taking `--law paper\|robust` \([^)]*\): (.*?)\. ", text, re.S)
    assert m, "docs/simulation.md's --law sentence changed shape"
    listed = re.findall(r"`([\w-]+)`", m.group(1))
    reg = scenarios.registry()
    assert sorted(listed) == sorted(n for n, sc in reg.items() if "law" in sc.options)
    m = re.search(r"law \(13\)\. (.*?) take no `--law`", text, re.S)
    assert m, "docs/simulation.md's no --law sentence changed shape"
    assert sorted(re.findall(r"`([\w-]+)`", m.group(1))) == sorted(n for n, sc in reg.items() if "law" not in sc.options)


def test_bench_help_and_readme_count_the_same_generators(capsys) -> None:
    with pytest.raises(SystemExit):
        cli.main(["bench", "--help"])
    helptext = " ".join(capsys.readouterr().out.split())
    assert bench_cli.generated_ways() in helptext
    words = {3: "three", 4: "four", 5: "five", 6: "six"}
    readme = (ROOT / "README.md").read_text()
    assert f"`make bench` compares the same control step (law + observer) generated {words[len(GENERATORS)]} ways" \
        in " ".join(readme.split())


def test_changelog_cites_no_outside_tracker() -> None:
    # A ticket number of a tracker the reader does not have means nothing: name the change.
    text = (ROOT / "CHANGELOG.md").read_text()
    assert not re.findall(r"\bissues? \d|\(#\d+\)|\b#\d+\b", text, re.I), \
        re.findall(r".{30}\bissues? \d.{10}", text, re.I)
