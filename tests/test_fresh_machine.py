"""The suite on a machine without the optional tools: it skips naming them and installs nothing.

A PATH of shims hides arm-none-eabi-*, qemu-system-*, cppcheck and clang*, and puts an apt-get
first that records its call and fails. Under it: the tests that need those tools skip with a
reason naming a hidden tool, the float-clean bench check passes on the host compiler, the make
targets the tests call fail naming the Debian package, and apt-get is never run. (The full
suite under the same PATH is the acceptance run of docs/firmware.md; this is its cheap part.)
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import toolcheck

from vsa2gen.paths import repo_root

ROOT = repo_root()
pytestmark = [pytest.mark.skipif(ROOT is None, reason="needs the source checkout (Makefile, mk/)"),
              toolcheck.skip_unless("make", "gcc", "cc", "nm")]
HIDDEN = ("arm-none-eabi-", "qemu-system-", "cppcheck", "clang")
# Every test that needs a hidden tool (whole files, or the test); all must skip.
GATED = ["tests/test_check_c_static.py", "tests/test_fuzz_libfuzzer.py", "tests/test_firmware_plugin.py",
         "tests/test_firmware_replay.py", "tests/test_cycle_model.py::test_micro_kernel_under_qemu",
         "tests/test_core_build.py::test_float_build_has_no_soft_double_on_cortex_m4f",
         "tests/test_runtime_laws_built.py::test_one_law_object_drops_the_other_law",
         "tests/test_integration.py::test_example_firmware_runs_under_qemu",
         "tests/test_bench_agreement.py::test_m4f_image_runs_under_qemu"]
# Runs without them (its target falls back to the host compiler).
RUNS = ["tests/test_bench_agreement.py::test_casadi_fclean_f32_is_float_clean"]


def shim_path(tmp: Path, hide: tuple[str, ...]) -> tuple[dict, Path]:
    """An environment whose PATH is one directory of links to every command of PATH except the
    hidden ones, plus a failing apt-get that writes its arguments to the returned marker file."""
    bin_dir, marker = tmp / "bin", tmp / "apt-get.called"
    bin_dir.mkdir()
    for d in os.environ.get("PATH", "").split(os.pathsep):
        if not os.path.isdir(d):
            continue
        for name in os.listdir(d):
            src = Path(d, name)
            if (bin_dir / name).exists() or name.startswith(hide) or name in ("apt-get", "apt", "aptitude"):
                continue
            if src.is_file() and os.access(src, os.X_OK):
                (bin_dir / name).symlink_to(src)
    apt = bin_dir / "apt-get"
    apt.write_text(f"#!/bin/sh\necho \"$@\" >> {marker}\nexit 100\n")
    apt.chmod(0o755)
    return {**os.environ, "PATH": str(bin_dir), "LC_ALL": "C"}, marker


@pytest.fixture(scope="module")
def hidden(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, Path]:
    return shim_path(tmp_path_factory.mktemp("fresh"), HIDDEN)


def test_tool_tests_skip_naming_the_tool_and_install_nothing(hidden: tuple[dict, Path]) -> None:
    env, marker = hidden
    res = subprocess.run([sys.executable, "-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider", *GATED, *RUNS],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    out = res.stdout + res.stderr
    assert res.returncode == 0, out[-4000:]
    skips = re.findall(r"^SKIPPED \[(\d+)\] (\S+): (.*)$", out, re.M)
    assert sum(int(n) for n, _, _ in skips) >= len(GATED), out[-4000:]
    for _, where, why in skips:
        assert "not installed:" in why and any(h in why for h in HIDDEN), (where, why)
    assert re.search(rf"\b{len(RUNS)} passed\b", out), out[-2000:]
    assert not marker.exists(), marker.read_text()


@pytest.mark.parametrize("target, package", [
    (["check-c-cppcheck"], "cppcheck"),
    (["check-c-werror"], "clang"),
    (["fuzz", "FUZZ_TIME=1"], "clang"),
    (["firmware-elf"], "gcc-arm-none-eabi"),
    (["example"], "gcc-arm-none-eabi"),
])
def test_make_targets_name_the_missing_package(hidden: tuple[dict, Path], tmp_path: Path, target: list[str],
                                               package: str) -> None:
    env, marker = hidden
    res = subprocess.run(["make", "-s", *target, f"CHECK_BUILD={tmp_path}/c", f"FUZZ_BUILD={tmp_path}/f"],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode != 0
    assert re.search(rf"missing packages:.*\b{re.escape(package)}\b", res.stderr), res.stdout + res.stderr
    assert not marker.exists(), marker.read_text()


@toolcheck.skip_unless("cmake", *toolcheck.ARM)  # so that QEMU is the first missing tool
def test_make_example_without_qemu_names_it(tmp_path: Path) -> None:
    env, marker = shim_path(tmp_path, ("qemu-system-",))
    res = subprocess.run(["make", "-s", "example"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode != 0 and "missing packages: qemu-system-arm" in res.stderr, res.stdout + res.stderr
    assert "No rule to make target" not in res.stderr
    assert not marker.exists()


def test_no_target_the_tests_call_can_install() -> None:
    # Every command make would run for them (-n -B: all out of date, nothing executed).
    targets = ["check-c-sanitize", "check-c-cppcheck", "check-c-analyzer", "check-c-werror", "fuzz", "firmware",
               "qemu-plugin", "example"]
    res = subprocess.run(["make", "-n", "-B", *targets], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "ensure_tools.sh check" in res.stdout
    assert "ensure_tools.sh install" not in res.stdout and "apt-get" not in res.stdout
