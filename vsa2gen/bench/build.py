"""Builds the harness executables: host (timing, libm counts) and Cortex-M ELF images.

Layout under build/bench/: src/ (peer sources, glue, case set), <target>/<mode>/ (objects).
Modes: "opt" is what is timed and sized; "nobuiltin" is the same code with -fno-builtin for
the source-level libm call count (toolchain.NO_BUILTIN).
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

from ..paths import c_runtime_dir, generated_dir, repo_root
from . import toolchain as tc
from .problem import CASE_LEN, Problem, write_cases_c
from .variants import KernelInfo, Variant, render_glue

# Bytes per case in the largest precision, plus the rest of a context (bench/variant_impl.h).
_CTX_SLACK = 1024


def bench_c_dir() -> Path:
    root = repo_root()
    if root is None or not (root / "bench" / "bench.h").is_file():
        raise FileNotFoundError("the bench harness (bench/*.c, bench/*.h) is only in a source checkout")
    return root / "bench"


def wrapped_functions() -> list[str]:
    """The libm functions bench/wrap_math.c counts (its __wrap_ definitions)."""
    text = (bench_c_dir() / "wrap_math.c").read_text()
    names = re.findall(r"X\((\w+)\)", text) + re.findall(r"__wrap_(\w+)\(", text)
    return sorted(set(names) - {"f"})


@dataclass
class Sources:
    """Where the generated inputs of the build are: generated/ and the peer sources."""

    src: Path
    info: KernelInfo
    fused_api: bool

    def of(self, v: Variant) -> list[tc.Source]:
        glue = self.src / f"glue_{v.id}.c"
        text = render_glue(v, self.info, self.fused_api)
        if not glue.exists() or glue.read_text() != text:
            glue.write_text(text)
        out = [tc.Source(glue, tc.OURS)]
        if v.kind in ("api", "api_plain"):
            out.append(tc.Source(generated_dir() / "vsa2.c", tc.OURS))
        elif v.kind in ("casadi", "casadi_fclean", "sympy"):
            out.append(tc.Source(self.src / f"{v.kind}_{v.precision}.c", tc.PEER))
        elif v.kind == "symforce":
            out.append(tc.Source(self.src / f"symforce_{v.precision}.cpp", tc.PEER_CXX))
        return out


@dataclass
class VariantObjects:
    objects: dict[str, Path] = field(default_factory=dict)   # id -> linkable object
    code_bytes: dict[str, int] = field(default_factory=dict)  # id -> bytes reachable from the step
    div_sqrt: dict[str, tuple[int, int]] = field(default_factory=dict)  # id -> (VDIV, VSQRT), ARM only


def build_variants(target: tc.Target, variants: Sequence[Variant], sources: Sources, outdir: Path,
                   max_cases: int, extra_flags: tuple[str, ...] = (), sizes: bool = True) -> VariantObjects:
    include = tc_include_dirs(sources)
    jobs, per_variant = [], {}
    for v in variants:
        objs = []
        for src in sources.of(v):
            flags = tc.Source(src.path, src.flags + extra_flags)
            obj = outdir / v.id / f"{src.path.stem}.o"
            defines = (*tc.PRECISION_DEFINES[v.precision], f"-DBENCH_MAX_CASES={max_cases}")
            jobs.append((flags, obj, defines, include))
            objs.append(obj)
        per_variant[v.id] = objs
    tc.compile_all(target, jobs)
    out = VariantObjects()
    for v in variants:
        objs = per_variant[v.id]
        out.objects[v.id] = tc.variant_object(target, objs, v.id, outdir / f"{v.id}.o")
        if sizes:
            step = outdir / f"{v.id}.step.o"
            out.code_bytes[v.id] = tc.step_code_bytes(target, objs, v.id, step)
            if target.binutils_prefix.startswith("arm"):
                out.div_sqrt[v.id] = tc.fp_div_sqrt(target, step)
    return out


def tc_include_dirs(sources: Sources) -> tuple[Path, ...]:
    return (bench_c_dir(), generated_dir(), sources.src, c_runtime_dir())


@dataclass
class HostBuild:
    timing: Path       # the timed harness
    libm_o2: Path      # the timed objects linked with the libm counters
    calls: Path        # -fno-builtin objects with the libm counters
    code_bytes: dict[str, int]


def _common_objects(target: tc.Target, sources: Sources, outdir: Path, ids: Sequence[str], problem: Problem,
                    harness: str, harness_defines: tuple[str, ...] = ()) -> list[Path]:
    cases = write_cases_c(problem, sources.src / f"cases_{target.name}.c")
    registry = tc.write_registry(ids, sources.src / f"registry_{target.name}.c")
    jobs = [(tc.Source(bench_c_dir() / harness, tc.OURS), outdir / f"{Path(harness).stem}.o", harness_defines,
             tc_include_dirs(sources)),
            (tc.Source(cases, tc.OURS), outdir / "cases.o", (), tc_include_dirs(sources)),
            (tc.Source(registry, tc.OURS), outdir / "registry.o", (), tc_include_dirs(sources))]
    return tc.compile_all(target, jobs)


def build_host(variants: Sequence[Variant], sources: Sources, problem: Problem, root: Path) -> HostBuild:
    t = tc.HOST
    ids = [v.id for v in variants]
    n = len(problem.cases)
    opt = build_variants(t, variants, sources, root / "host" / "opt", n)
    nob = build_variants(t, variants, sources, root / "host" / "nobuiltin", n, tc.NO_BUILTIN, sizes=False)
    common = _common_objects(t, sources, root / "host", ids, problem, "harness_host.c")
    wrap_common = tc.compile_all(t, [
        (tc.Source(bench_c_dir() / "harness_host.c", tc.OURS), root / "host" / "harness_host_wrap.o",
         ("-DBENCH_WRAP",), tc_include_dirs(sources)),
        (tc.Source(bench_c_dir() / "wrap_math.c", ("-std=gnu99", "-O2", "-Wall", "-Wextra", "-Werror")),
         root / "host" / "wrap_math.o", (), tc_include_dirs(sources)),
    ])
    wrap_flags = [f"-Wl,--wrap={f}" for f in wrapped_functions()]
    exes = {}
    for name, objs, extra, harness in (("bench_host", opt, [], common[0]),
                                       ("bench_host_libm", opt, wrap_flags, wrap_common[0]),
                                       ("bench_host_calls", nob, wrap_flags, wrap_common[0])):
        link = [harness, *common[1:], *[objs.objects[i] for i in ids]]
        if extra:
            link.append(wrap_common[1])
        exe = root / "host" / name
        # -z now: libm symbols are bound at load, so no lazy-binding work lands in a counted step.
        tc.run([t.cc, "-o", str(exe), *map(str, link), *extra, "-Wl,-z,now", "-lm"])
        exes[name] = exe
    return HostBuild(exes["bench_host"], exes["bench_host_libm"], exes["bench_host_calls"], opt.code_bytes)


@dataclass(frozen=True)
class Firmware:
    """The firmware area's bare-metal pieces this bench reuses (c_runtime/, firmware/)."""

    startup: tuple[Path, ...]
    linker_scripts: dict[str, Path]  # target name -> script
    plugin_source: Path


def find_firmware() -> tuple[Firmware | None, str]:
    """The firmware area's start-up code, linker scripts and QEMU plugin source, or a reason."""
    root = repo_root()
    rt = c_runtime_dir()
    need = [rt / "startup_cm.c", rt / "semihost.c", rt / "semihost.h", rt / "mps2_an386.ld", rt / "mps2_an500.ld"]
    plugin = root / "firmware" / "qemu_insn_plugin.c" if root else None
    missing = [str(p) for p in need if not p.is_file()]
    if plugin is None or not plugin.is_file():
        missing.append("firmware/qemu_insn_plugin.c")
    if missing:
        return None, "the firmware area's start-up code / QEMU plugin is missing: " + ", ".join(missing)
    return Firmware((rt / "startup_cm.c", rt / "semihost.c"), {"m4f": rt / "mps2_an386.ld", "m7": rt / "mps2_an500.ld"},
                    plugin), ""


@dataclass
class ArmBuild:
    target: tc.Target
    elf: Path | None
    ids: list[str]
    code_bytes: dict[str, int]
    div_sqrt: dict[str, tuple[int, int]]
    n_cases: int


def build_arm(target: tc.Target, variants: Sequence[Variant], sources: Sources, problem: Problem, root: Path,
              firmware: Firmware | None) -> ArmBuild:
    """Variant objects (sizes) for `target`; with the firmware pieces also the ELF image."""
    vs = [v for v in variants if v.precision in target.precisions]
    ids = [v.id for v in vs]
    n = len(problem.cases)
    outdir = root / target.name
    objs = build_variants(target, vs, sources, outdir, n)
    if firmware is None:
        return ArmBuild(target, None, ids, objs.code_bytes, objs.div_sqrt, n)
    ctx_bytes = n * CASE_LEN * 8 + _CTX_SLACK
    common = _common_objects(target, sources, outdir, ids, problem, "harness_arm.c",
                             (f"-DBENCH_CTX_BYTES={ctx_bytes}",))
    startup = tc.compile_all(target, [(tc.Source(s, tc.OURS), outdir / f"{s.stem}.o", (), tc_include_dirs(sources))
                                      for s in firmware.startup])
    script = firmware.linker_scripts[target.name]
    elf = outdir / f"bench_{target.name}.elf"
    tc.run([target.cc, *target.machine, "-nostartfiles", "-T", str(script), f"-L{script.parent}",
            "-Wl,--gc-sections", "-o", str(elf), *map(str, startup + common), *[str(objs.objects[i]) for i in ids],
            "-lm", "-lc", "-lgcc"])
    return ArmBuild(target, elf, ids, objs.code_bytes, objs.div_sqrt, n)
