"""Renders the generated C sources: kernels from `derive`, printed by `emit`, through jinja2.

`render()` returns {file name: text}; `write()` puts them into a folder; `check()` compares a
folder with a fresh render (the golden test and `vsa2gen generate --check` use it).
Rendering is deterministic: no time stamps, no dict-order or hash dependence.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import textwrap
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import casadi as ca
import jinja2

from . import __version__, cformat, guard, linknames, robust, runtime_spec
from .derive import Kernel, kernels
from .emit import MATH_FUNCTIONS, CodegenConfig, EmittedKernel, StructInput, emit_function
from .geometry import ACTIVE, Geometry
from .model import MODEL_PARAMS
from .params import PAPER, PRESETS, REFERENCE_FIELDS, Params
from .paths import template_dir
from .sim import plant_spring

# Kernels whose public wrappers infer input finiteness from finite results.
LAZY_KERNELS = ("outputs", "track", "spring")
# Math functions the hand-written template code (1-dof and arm) calls besides those of the kernels.
TEMPLATE_MATH = ("fabs", "exp", "expm1")
# Static C of templates/ that the library sources (1-dof and arm) include: copied verbatim into the
# output next to them, as CasADi's code generator injects its runtime helpers.
STATIC_FILES = ("vsa2_fast_math.h",)
# Kernels of the runtime's paths, static inline in vsa2_runtime_config.h instead of vsa2.c: the
# robust law's start fade calls the smoothstep on every step of the fade, and out of line (another
# translation unit) the call cost it 18 M4F instructions per step (docs/robust.md, "Cost").
RUNTIME_INLINE_KERNELS = ("smoothstep", "drop")


@dataclass(frozen=True)
class RenderedKernel:
    name: str
    doc: str
    emitted: EmittedKernel

    @property
    def summary_lines(self) -> list[str]:
        return textwrap.wrap(self.emitted.op_summary(), 92)

    @property
    def sqrt_of_margins(self) -> bool:
        """Every square root of the kernel is of one of its own `margin` outputs (the domain margin,
        which every caller tests > 0 before it uses any result): the template may then take the
        root of |x|, equal to x wherever a result is used."""
        margins = {v for k, v in self.emitted.stored.items() if k.startswith("margin[")}
        return bool(self.emitted.sqrt_operands) and set(self.emitted.sqrt_operands) <= margins


def environment() -> jinja2.Environment:
    """The jinja2 environment of all C templates: strict, whitespace-controlled, no autoescape."""
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(template_dir())),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=False,
    )


def emit_kernels(ks: Iterable[Kernel], config: CodegenConfig) -> list[RenderedKernel]:
    return [RenderedKernel(k.name, k.doc, emit_function(k.function, config)) for k in ks]


def used_math(rendered: Iterable[RenderedKernel], extra: Iterable[str] = ()) -> list[str]:
    """Math macros the kernels and the template call, in MATH_FUNCTIONS order; "sincos"
    (last) when a kernel pairs sin and cos, which then need their macros too."""
    used = set(extra)
    for k in rendered:
        used.update(k.emitted.math_calls)
    if "sincos" in used:
        used.update(("sin", "cos"))
    return [fn for fn in MATH_FUNCTIONS if fn in used] + (["sincos"] if "sincos" in used else [])


def _info() -> dict[str, str]:
    major, minor, patch = __version__.split(".")
    return {"version": __version__, "major": major, "minor": minor, "patch": patch,
            "source": f"CasADi {ca.__version__} SX, common subexpressions eliminated"}


def formatted(files: dict[str, str]) -> dict[str, str]:
    """The rendered files laid out by the pinned clang-format (cformat): no template aligns by hand."""
    return {name: cformat.format_c(text, name) for name, text in files.items()}


def static_files() -> dict[str, str]:
    """{file name: text} of STATIC_FILES, as templates/ has them (render and arm.render add them)."""
    return {name: (template_dir() / name).read_text() for name in STATIC_FILES}


def render_header(template: jinja2.Template, ctx: dict) -> str:
    """Render a header whose `link_names` block (linknames.define_block) precedes its api block
    (and `internal_link_names` its internal block): a first pass finds the functions the blocks
    declare, the second prints their defines."""
    first = template.render({**ctx, "link_names": "", "internal_link_names": ""})
    return template.render({**ctx, "link_names": linknames.define_block(linknames.public_functions(first)),
                            "internal_link_names": linknames.define_block(linknames.internal_functions(first))})


def render(geometry: Geometry = ACTIVE, params: Params | None = None,
           params_source: str = "the preset paper") -> dict[str, str]:
    """Render generated/vsa2.h, generated/vsa2.c, the runtime's generated/vsa2_runtime_config.h and the
    reference plant's spring for the 1-dof device with `geometry`, with STATIC_FILES. params (four-bar only): the default parameters baked in
    (VSA2_PARAMS_DEFAULT and vsa2_runtime_config_default), named by params_source; None = PAPER."""
    specs = geometry.params + MODEL_PARAMS
    if params is not None and geometry != ACTIVE:
        raise ValueError(f"--params applies to the {ACTIVE.name} geometry only (its parameter set)")
    default = params if params is not None else PAPER
    config = CodegenConfig(linknames.LIBRARY, struct_inputs=(
        StructInput("p", "vsa2_params", tuple(s.name for s in specs)),
        StructInput("rp", "vsa2_refparams", REFERENCE_FIELDS),
    ))
    emitted = [k for k in kernels(geometry) if k.emit]
    rendered = emit_kernels([k for k in emitted if k.name not in RUNTIME_INLINE_KERNELS], config)
    for k in rendered:
        # The wrappers validate lazily (see templates/vsa2.c.jinja): an input the kernel never
        # reads could be NaN without the result showing it. Parameters are range-checked, and
        # the range check also rejects non-finite values.
        unread = [e for e in k.emitted.unread_elements if not e.startswith("p[")]
        if k.name in LAZY_KERNELS and unread:
            raise RuntimeError(f"kernel {k.name} never reads {', '.join(unread)}: "
                               "its wrapper would have to check those inputs explicitly")
    ranges = "; ".join(f"{s.name} {s.range_text()}" for s in specs if s.lower is not None)
    env = environment()
    ctx = {
        "info": _info(),
        "specs": specs,
        "ranges": ranges,
        "params_fields": " ".join(f"X({s.name})" for s in specs),
        "refparams_fields": " ".join(f"X({n})" for n in REFERENCE_FIELDS),
        "kernels": rendered,
        "math_functions": used_math(rendered, TEMPLATE_MATH),
        "literal": config.literal,
        "robust_expand_max": repr(robust.EXPAND_MAX),
        **domain_context(geometry),
        "presets": _presets(geometry, specs),
        "default_params": (params_source, _initializer(default, specs)) if geometry == ACTIVE else None,
    }
    table = tuple(dataclasses.replace(f, default=default) if f.kind == "params" else f
                  for f in runtime_spec.RUNTIME_CONFIG)
    guard_config = dataclasses.replace(config, struct_inputs=(
        *config.struct_inputs, StructInput("g", "vsa2_guard", tuple(n for n, _ in guard.fields(geometry)))))
    rt_ctx = {"info": ctx["info"], **runtime_spec.c_context(specs, REFERENCE_FIELDS, table),
              "guard": {"fields": guard.fields(geometry), "mid_lines": textwrap.wrap("mid_i = " + guard.mid_text(geometry), 96),
                        "kernels": emit_kernels(guard.kernels(geometry), guard_config)},
              "paths": emit_kernels([k for k in emitted if k.name in RUNTIME_INLINE_KERNELS], config)}
    return {**formatted({"vsa2.h": render_header(env.get_template("vsa2.h.jinja"), ctx),
                         "vsa2.c": env.get_template("vsa2.c.jinja").render(ctx),
                         "vsa2_runtime_config.h": env.get_template("vsa2_runtime_config.h.jinja").render(rt_ctx),
                         "vsa2_plant_spring.h": _plant_spring(env, ctx["info"], geometry)}),
            **static_files()}


def _plant_spring(env: jinja2.Environment, info: dict[str, str], geometry: Geometry) -> str:
    """generated/vsa2_plant_spring.h: the reference plant's spring for `geometry`, in double, printed
    plainly (no shared reciprocals, no sin/cos pairs, no fused multiply-adds: the plant is not
    tuned for a target)."""
    config = CodegenConfig(linknames.LIBRARY + "_plant", share_reciprocals=False, pair_sincos=False,
                           fuse_multiply_add=False)
    ks = [RenderedKernel("spring", "one side's beta, its derivatives, d(beta, beta')/dg, margin, phi_max",
                         emit_function(plant_spring.function(geometry), config)),
          RenderedKernel("spring01", "one side's beta and beta', margin (the right-hand side's)",
                         emit_function(plant_spring.rhs_function(geometry), config))]
    return env.get_template("vsa2_plant_spring.h.jinja").render(
        info=info, geometry=geometry.name, names=", ".join(s.name for s in geometry.params),
        n_geom=len(geometry.params), phi_bound=repr(float(geometry.phi_bound)), kernels=ks,
        math_functions=used_math(ks))


def domain_context(geometry: Geometry) -> dict[str, object]:
    """The templates' static domain bound of `geometry` (1-dof and arm): phi_bound and its text for
    the C comments ("pi" for pi)."""
    return {"phi_bound": geometry.phi_bound,
            "phi_bound_text": "pi" if geometry.phi_bound == math.pi else repr(geometry.phi_bound)}


def _presets(geometry: Geometry, specs: Iterable) -> list[tuple[str, str]]:
    """(VSA2_PARAMS_<NAME>, positional initializer) of each preset of vsa2gen.params: the four-bar's
    (the presets are its parameter sets; another geometry has none)."""
    if geometry != ACTIVE:
        return []
    return [("VSA2_PARAMS_" + name.upper().replace("-", "_"), _initializer(p, specs))
            for name, p in sorted(PRESETS.items())]


def _initializer(p: Params, specs: Iterable) -> str:
    """The positional C initializer of p, in struct order."""
    return "{" + ", ".join(runtime_spec.c_real(getattr(p, s.name)) for s in specs) + "}"


def write(files: dict[str, str], outdir: Path) -> list[Path]:
    """Write rendered files; files whose content is unchanged are not touched (mtimes stay)."""
    outdir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in sorted(files.items()):
        path = outdir / name
        if not path.exists() or path.read_text() != text:
            path.write_text(text)
            written.append(path)
    return written


def check(files: dict[str, str], outdir: Path) -> list[str]:
    """Unified diffs between `outdir` and the fresh render `files`; empty when identical."""
    diffs = []
    for name, text in sorted(files.items()):
        path = outdir / name
        old = path.read_text() if path.exists() else ""
        if old != text:
            diffs.append("".join(difflib.unified_diff(old.splitlines(True), text.splitlines(True),
                                                      f"committed/{name}", f"fresh/{name}")))
    return diffs
