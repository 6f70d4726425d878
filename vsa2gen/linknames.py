"""Link names of the C API: the precision is part of every exported symbol.

A user writes `vsa2_track`; the header maps it to `vsa2_f32_track` (VSA2_SINGLE_PRECISION) or
`vsa2_f64_track`, so a float caller linked against a double object fails to link ("undefined
reference to vsa2_f32_track") instead of passing doubles where floats are read, and one program
can link both precisions. The mapping is a block of `#define vsa2_X VSA2_LINK_NAME(X)` lines in
front of each header's api block, one per function that block declares: the generated headers
get it from `define_block()` at render time, the hand-written c_runtime/vsa2_runtime.h carries
the same text (a test compares it), so a new public function gets its link name by being
declared in the api block. The library's own entry points for the runtime (vsa2.h's internal block,
seen only with VSA2_INTERNAL) get their link names the same way.
"""
from __future__ import annotations

import re

# The C library's name prefix: its functions, types and macros (LIBRARY.upper()), in the templates
# and in the emitted kernels (render passes it to emit.CodegenConfig).
LIBRARY = "vsa2"
PREFIX = LIBRARY + "_"
PRECISIONS = ("f32", "f64")  # the tags of compiled.PRECISIONS, as the symbols spell them

_BLOCK = r"/\* vsa2gen:{0}-begin[^\n]*\n(.*?)/\* vsa2gen:{0}-end \*/"
# A function declaration at the start of a line: return type, name, '('.
_DECL = re.compile(r"^[A-Za-z_][\w \t\*]*?\b(" + PREFIX + r"\w+)\s*\(", re.M)


def link_name(name: str, precision: str) -> str:
    """The exported symbol of the public C function `name` ("vsa2_step") in `precision` ("f32", "f64")."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision {precision!r} is invalid: must be one of {', '.join(PRECISIONS)}")
    if not name.startswith(PREFIX):
        raise ValueError(f"C function name {name!r} is invalid: must start with {PREFIX!r}")
    return f"{PREFIX}{precision}_{name[len(PREFIX):]}"


def public_functions(header: str) -> list[str]:
    """Names of the functions declared in the header's api block, in order of declaration."""
    m = re.search(_BLOCK.format("api"), header, re.S)
    if not m:
        raise ValueError("header has no /* vsa2gen:api-begin */ ... /* vsa2gen:api-end */ block")
    return _declared(m.group(1))


def internal_functions(header: str) -> list[str]:
    """Names of the functions declared in the header's internal block (none without one)."""
    m = re.search(_BLOCK.format("internal"), header, re.S)
    return _declared(m.group(1)) if m else []


def _declared(block: str) -> list[str]:
    body = re.sub(r"/\*.*?\*/", "", block, flags=re.S)
    body = re.sub(r"typedef\s+struct\s*\{.*?\}\s*\w+\s*;", "", body, flags=re.S)
    return list(dict.fromkeys(_DECL.findall(body)))


def define_block(names: list[str]) -> str:
    """The `#define` lines that give each public function its precision's link name."""
    width = max((len(n) for n in names), default=0)
    return "\n".join(f"#define {n:<{width}} {LIBRARY.upper()}_LINK_NAME({n[len(PREFIX):]})" for n in names)
