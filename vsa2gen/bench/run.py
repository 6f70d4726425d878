"""The whole benchmark: generate the peers (timed), build, check agreement, measure, report.

    python -m vsa2gen bench            (make bench) -> results/bench.json, results/bench.md
"""
from __future__ import annotations

import os
import platform
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import casadi as ca
import numpy as np

from ..paths import generated_dir, repo_root
from . import build as bd
from . import measure as me
from . import runtime_cost
from . import toolchain as tc
from .problem import BenchConfig, Problem, make_problem
from .variants import Variant, all_variants, api_has_fused, kernel_info


def _log(msg: str) -> None:
    print(f"[bench] {msg}", file=sys.stderr, flush=True)


def _symforce_version() -> str | None:
    try:
        from importlib.metadata import version

        return version("symforce")
    except Exception:  # noqa: BLE001 - not installed: the row is missing, the run goes on
        return None


def machine_info() -> dict[str, object]:
    cpu = platform.processor() or platform.machine()
    try:
        info = dict(line.split(":", 1) for line in Path("/proc/cpuinfo").read_text().split("\n\n")[0].splitlines()
                    if ":" in line)
        info = {k.strip(): v.strip() for k, v in info.items()}
        cpu = (f"{info.get('model name', cpu)} (family {info.get('cpu family')}, model {info.get('model')}, "
               f"stepping {info.get('stepping')}{', virtualised' if 'hypervisor' in info.get('flags', '') else ''})")
    except OSError:
        pass
    import sympy

    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "load_average_at_start": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "os": f"{platform.system()} {platform.release()}",
        "cc": tc.version(tc.HOST.cc),
        "arm_none_eabi_gcc": tc.version("arm-none-eabi-gcc"),
        "qemu": tc.version("qemu-system-arm"),
        "valgrind": tc.version("valgrind"),
        "python": platform.python_version(),
        "casadi": ca.__version__,
        "sympy": sympy.__version__,
        "symforce": _symforce_version(),
        "numpy": np.__version__,
    }


@dataclass(frozen=True)
class GenTiming:
    seconds: list[float]

    @property
    def median(self) -> float:
        return float(statistics.median(self.seconds))


def _timed(cmd: Sequence[str], repeats: int) -> GenTiming:
    secs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        tc.run(cmd, cwd=repo_root())
        secs.append(time.perf_counter() - t0)
    return GenTiming(secs)


def generate_all(config: BenchConfig, src: Path, out_generate: Path, precisions: Sequence[str]) -> dict[str, GenTiming]:
    """Each generator end to end in a fresh Python process (start-up, imports, derivation,
    printing, writing), `generate_repeats` times. Keys: "vsa2gen", "casadi_f64", ..."""
    py = sys.executable
    n = config.generate_repeats
    out = {"vsa2gen": _timed([py, "-m", "vsa2gen", "generate", "--out", str(out_generate)], n)}
    peers = {"casadi": ("casadi", ()), "casadi_fclean": ("casadi", ("--float-clean",)), "symforce": ("symforce", ()),
             "sympy": ("sympy", ())}
    for prec in precisions:
        for peer, (module, extra) in peers.items():
            _log(f"generating {peer} {prec}")
            out[f"{peer}_{prec}"] = _timed([py, "-m", f"vsa2gen.bench.{module}_peer", "--precision", prec, *extra,
                                            "--out", str(src)], n)
    return out


@dataclass
class Results:
    config: BenchConfig
    machine: dict[str, object]
    variants: list[Variant]
    fused_api: bool
    generate: dict[str, GenTiming]
    outputs: dict[str, np.ndarray] = field(default_factory=dict)
    ns: dict[str, list[float]] = field(default_factory=dict)
    host_instructions: dict[str, float | None] = field(default_factory=dict)
    calls_source: dict[str, me.LibmCalls] = field(default_factory=dict)
    calls_o2: dict[str, me.LibmCalls] = field(default_factory=dict)
    code_bytes: dict[str, dict[str, int]] = field(default_factory=dict)  # target -> id -> bytes
    div_sqrt: dict[str, dict[str, tuple[int, int]]] = field(default_factory=dict)  # target -> id -> counts
    arm: dict[str, me.QemuResult | None] = field(default_factory=dict)
    missing: list[str] = field(default_factory=list)
    runtime_step: dict | None = None  # runtime_cost.measure(): vsa2_step per revision


def build_and_check(config: BenchConfig, root: Path, variants: Sequence[Variant], problem: Problem
                    ) -> tuple[bd.HostBuild, dict[str, np.ndarray]]:
    """Host build and each variant's per-case outputs; raises if a step fails on any case."""
    sources = bd.Sources(root / "src", kernel_info(), api_has_fused(generated_dir() / "vsa2.h"))
    host = bd.build_host(variants, sources, problem, root)
    outs = {}
    for v in variants:
        rc, out = me.outputs(host.timing, v.id)
        if rc.any():
            bad = int(np.count_nonzero(rc))
            raise RuntimeError(f"{v.id}: {bad} of {len(rc)} cases returned an error (first rc {rc[rc != 0][0]})")
        outs[v.id] = out
    return host, outs


def run(config: BenchConfig, root: Path, results_dir: Path, log: Callable[[str], None] = _log) -> Results:
    """Run everything and write results_dir/bench.json and bench.md."""
    from . import report

    t_start = time.perf_counter()
    variants = [v for v in all_variants() if config.variants is None or v.id in config.variants]
    precisions = sorted({v.precision for v in variants})
    src = root / "src"
    src.mkdir(parents=True, exist_ok=True)
    res = Results(config, machine_info(), variants, api_has_fused(generated_dir() / "vsa2.h"), {})
    log("timing the generators (fresh processes)")
    res.generate = generate_all(config, src, root / "generate", precisions)
    log("case set")
    problem = make_problem(config)
    log("host build")
    host, res.outputs = build_and_check(config, root, variants, problem)
    res.code_bytes["host"] = host.code_bytes
    log("host timing")
    res.ns = me.timing(host.timing, config.rounds, config.target_us)
    log("callgrind and libm counts")
    for v in variants:
        res.host_instructions[v.id] = me.callgrind(host.timing, v.id, config.callgrind_passes)
        res.calls_source[v.id] = me.libm_calls(host.calls, v.id)
        res.calls_o2[v.id] = me.libm_calls(host.libm_o2, v.id)
    if res.host_instructions and all(n is None for n in res.host_instructions.values()):
        res.missing.append("host_instructions: valgrind is not installed")
    log("runtime step per revision (callgrind)")
    res.runtime_step = runtime_cost.measure()
    sources = bd.Sources(src, kernel_info(), res.fused_api)
    firmware, why = bd.find_firmware()
    plugin, why_plugin = _plugin() if firmware else (None, why)
    for target in (tc.M4F, tc.M7):
        if not any(v.precision in target.precisions for v in variants):
            continue
        if not target.available():
            res.missing.append(f"{target.name}: arm-none-eabi toolchain not found (no ARM sizes or counts)")
            res.arm[target.name] = None
            continue
        log(f"{target.name} build")
        arm = bd.build_arm(target, variants, sources, problem.subset(config.n_cases_arm), root,
                           firmware if plugin else None)
        res.code_bytes[target.name] = arm.code_bytes
        res.div_sqrt[target.name] = arm.div_sqrt
        if arm.elf is None or plugin is None:
            res.missing.append(f"{target.name}_instructions: {why_plugin}")
            res.arm[target.name] = None
            continue
        log(f"{target.name} under QEMU")
        res.arm[target.name] = me.qemu_counts(target, arm.elf, arm.ids, arm.n_cases, plugin)
        if res.arm[target.name].failed:
            res.missing.append(f"{target.name}: steps failed on the target for {', '.join(res.arm[target.name].failed)}")
    results_dir.mkdir(parents=True, exist_ok=True)
    report.write(res, results_dir, time.perf_counter() - t_start)
    log(f"wrote {results_dir / 'bench.json'} and {results_dir / 'bench.md'} "
        f"in {time.perf_counter() - t_start:.0f} s")
    return res


def _plugin() -> tuple[Path | None, str]:
    """The firmware area's QEMU plugin, built by its own make target (mk/firmware.mk)."""
    root = repo_root()
    mk = root / "mk" / "firmware.mk" if root else None
    if mk is None or not mk.is_file() or "qemu-plugin:" not in mk.read_text():
        return None, "the firmware area's `make qemu-plugin` target (mk/firmware.mk) is missing"
    if not _qemu_ok():
        return None, "qemu-system-arm is not installed"
    res = subprocess.run(["make", "-s", "qemu-plugin"], cwd=root, capture_output=True, text=True)
    plugin = root / "build" / "qemu-plugin" / "libinsn.so"
    if res.returncode != 0 or not plugin.is_file():
        return None, f"`make qemu-plugin` failed: {(res.stderr or res.stdout).strip()[-300:]}"
    return plugin, ""


def _qemu_ok() -> bool:
    return tc.version("qemu-system-arm") is not None

