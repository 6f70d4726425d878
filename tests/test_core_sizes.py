"""The C sources' shared helpers and size macros.

The size macros of generated/vsa2.h (VSA2_NX, ...) are what the library's function bodies loop
over; the api blocks spell the same sizes as numbers (they are also the cffi declarations).
Checked here against every array of those blocks, by argument name. The finiteness, zeroing and
output helpers exist once, in vsa2.h, for generated/vsa2.c, the arm sources and the runtime.
"""
from __future__ import annotations

import re

from vsa2gen.paths import repo_root

ROOT = repo_root()

# Size macro -> the argument and field names of the api blocks that have that size.
NAMES = {
    "VSA2_NX": ("x", "x0", "x_meas"),
    "VSA2_NTAU": ("tau", "tau_law", "tau_applied"),
    "VSA2_NY": ("y",),
    "VSA2_NB": ("b",),
    "VSA2_NA": ("A",),
    "VSA2_NSPRING": ("s",),
    "VSA2_NKQ": ("kq",),
    "VSA2_NKS": ("ks",),
    "VSA2_NKR": ("kr",),
    "VSA2_NQD": ("qd",),
    "VSA2_NSD": ("sd",),
    "VSA2_NAUX": ("aux",),
    "VSA2_NKM": ("km",),
    "VSA2_NLIM": ("lim", "phi_lim"),
    "VSA2_NTJ": ("tj",),
    "VSA2_NPHI": ("phi0", "phi", "phi_star"),
}
_API = re.compile(r"/\* vsa2gen:api-begin[^\n]*\n(.*?)/\* vsa2gen:api-end \*/", re.S)


def _api_arrays(path) -> list[tuple[str, int]]:
    block = _API.search(path.read_text()).group(1)
    block = re.sub(r"/\*.*?\*/", "", block, flags=re.S)
    return [(m.group(1), int(m.group(2))) for m in re.finditer(r"\b(\w+)\[(\d+)\]", block)]


def test_size_macros_match_every_api_array():
    header = (ROOT / "generated" / "vsa2.h").read_text()
    macros = {m.group(1): int(m.group(2)) for m in re.finditer(r"^#define (VSA2_N[A-Z]+) +(\d+)\b", header, re.M)}
    assert set(macros) == set(NAMES), "a size macro without names here, or names without a macro"
    arrays = _api_arrays(ROOT / "generated" / "vsa2.h") + _api_arrays(ROOT / "c_runtime" / "vsa2_runtime.h")
    seen = set()
    for macro, names in NAMES.items():
        for name, size in arrays:
            if name in names:
                assert size == macros[macro], f"{name}[{size}] in an api block, but {macro} is {macros[macro]}"
                seen.add(macro)
    assert seen == set(NAMES), f"macros no api array uses: {sorted(set(NAMES) - seen)}"


def test_function_bodies_use_the_size_macros():
    # The signatures copy the api block (numbers); the helper calls in the bodies name the size.
    names = {n for ns in NAMES.values() for n in ns}
    runtime = ("c_runtime/vsa2_runtime.c", *sorted(f"c_runtime/{p.name}" for p in (ROOT / "c_runtime").glob("rt_*.c")))
    for rel in ("templates/vsa2.c.jinja", runtime):
        text = "".join((ROOT / r).read_text() for r in ((rel,) if isinstance(rel, str) else rel))
        calls = re.findall(r"vsa2_all_finite\((?:c->)?(\w+), (\w+)\)|vsa2_put\(\w+, (\w+), (\w+),", text)
        literal = [(a or c, b or d) for a, b, c, d in calls if (a or c) in names and not (b or d).startswith("VSA2_N")]
        assert len(calls) >= 5 and not literal, f"{rel}: literal sizes {literal}"


def test_one_definition_of_the_array_helpers():
    # Every function over (vsa2_real array, length) is one of the shared helpers of vsa2.h.
    sources = [*sorted((ROOT / "templates").glob("*.jinja")), *sorted((ROOT / "c_runtime").glob("*.[ch]"))]
    found = {p.name: re.findall(r"^static (?:inline )?\w+ (\w+)\((?:const )?vsa2_real \*\w+, [^)]*\bint n\b", p.read_text(), re.M)
             for p in sources}
    assert {k: v for k, v in found.items() if v} == {"vsa2.h.jinja": ["vsa2_all_finite", "vsa2_zero", "vsa2_put"]}
