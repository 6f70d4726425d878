"""Renders generated/<vsa2_name>.h/.c for an arm: kernels of arm.derive, printed by vsa2gen.emit.

Uses the jinja environment and helpers of vsa2gen.render; the emitted kernels use the 1-dof
real type and macros (vsa2_real, VSA2_R, VSA2_SIN, ...), their function names the arm's prefix.
Rendering is deterministic (no time stamps), so regeneration is byte-identical.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from .. import guard, linknames
from .. import render as core
from ..emit import CodegenConfig
from ..geometry import VSA2_FOUR_BAR, Geometry
from ..paths import repo_root
from .derive import check_laws, default_laws, kernels
from .description import Arm, load, param_fields, param_values
from .runtime_fields import FIELDS

# Math functions of the hand-written template code besides the kernels': the shared ones and the
# runtime's sqrt (the retract direction).
_TEMPLATE_MATH = core.TEMPLATE_MATH + ("sqrt",)

# The arm `make generate` renders by default (arms/<name>.toml).
DEFAULT_ARM = "arm2"


@dataclass(frozen=True)
class FieldView:
    """A params struct field as the templates see it: offset into the kernels' p vector, values."""

    name: str
    spec: object
    size: int
    per_joint: bool
    offset: int
    values: tuple[float, ...]


def _fields(arm: Arm) -> list[FieldView]:
    vals = param_values(arm)
    out, off = [], 0
    for f in param_fields(arm):
        out.append(FieldView(f.name, f.spec, f.size, f.per_joint, off, tuple(vals[off:off + f.size])))
        off += f.size
    return out


def lu_ops(nn: int) -> int:
    """Arithmetic operations of the template's LU solve of an nn x nn system (scaling, elimination,
    back substitution), for the op-count comment."""
    scale = nn * nn + nn
    elim = sum((nn - k - 1) * (1 + 2 * (nn - k - 1) + 2) for k in range(nn)) + nn
    back = sum(2 * (nn - i - 1) + 1 for i in range(nn))
    return scale + elim + back


def render(arm: Arm, source: str = "", geometry: Geometry = VSA2_FOUR_BAR,
           laws: Sequence[str] | None = None) -> dict[str, str]:
    """{file name: text} of the arm's header and source, and the static C the source includes
    (render.STATIC_FILES). source names the description in comments;
    laws: the control laws to generate, "robust" and/or "paper" (default: derive.default_laws)."""
    laws = default_laws(arm) if laws is None else check_laws(laws)
    config = CodegenConfig(linknames.LIBRARY)
    rendered = core.emit_kernels([k for k in kernels(arm, geometry, laws) if k.emit], config)
    fields = _fields(arm)
    n = arm.n
    ctx = {
        "info": core._info(),
        "arm": arm,
        "source": source or f"arm {arm.name!r} given in Python",
        "prefix": arm.prefix,
        "macro": arm.prefix.upper(),
        "n": n,
        "nn": 2 * n,
        "np": sum(f.size for f in fields),
        "n_margin": 3 * n,
        "fields": fields,
        "ranges": "; ".join(f"{f.name} {f.spec.range_text()}" for f in fields if f.spec.lower is not None),
        "kernels": rendered,
        # static inline: the step inlines it (no call per joint), as the 1-dof runtime its guard_mid.
        "guard_kernel": core.emit_kernels([guard.joint_kernel(geometry)], config)[0],
        "math_functions": core.used_math(rendered, _TEMPLATE_MATH),
        "literal": config.literal,
        **core.domain_context(geometry),
        "lu_ops": lu_ops(2 * n),
        "laws": laws,
        "rt_fields": FIELDS,
        **{f"{f.name.lower()}_offset": f.offset for f in fields if f.name in ("B", "D", "k1", "k2")},
        "rl_offset": next(f.offset for f in fields if f.name == "r_over_l"),
    }
    env = core.environment()
    return {
        **core.formatted({f"{arm.prefix}.h": core.render_header(env.get_template("vsa2_arm.h.jinja"), ctx),
                          f"{arm.prefix}.c": env.get_template("vsa2_arm.c.jinja").render(ctx)}),
        **core.static_files(),
    }


def render_file(path: Path, root: Path | None = None, notes: list[str] | None = None,
                laws: Sequence[str] | None = None) -> dict[str, str]:
    """Render the arm described by the TOML file `path` (named relative to `root` in comments);
    the defaults the description relies on are appended to `notes` (description.from_dict)."""
    arm = load(path, notes)
    shown = path
    if root is not None:
        try:
            shown = path.resolve().relative_to(root.resolve())
        except ValueError:
            pass
    elif path.parent.name == "arms":  # a shipped description inside an installed package
        shown = Path("arms", path.name)
    return render(arm, source=str(shown), laws=laws)


def arm_file(name: str) -> Path:
    """The shipped description arms/<name>.toml: the checkout's, else a copy inside the package."""
    root = repo_root()
    for folder in ((root / "arms") if root else None, Path(__file__).resolve().parent.parent / "arms"):
        if folder is not None and (folder / f"{name}.toml").is_file():
            return folder / f"{name}.toml"
    raise FileNotFoundError(f"arm description {name!r} not found (looked for arms/{name}.toml)")
