"""Every public function, method and class of the Python API (vsa2gen.compiled, runtime, runtime_spec, checks,
vsa2gen.sim and vsa2gen.campaign) has a docstring and type hints on its arguments and return value."""
from __future__ import annotations

import ast
from pathlib import Path

import vsa2gen

PKG = Path(vsa2gen.__file__).resolve().parent
MODULES = [PKG / "compiled.py", PKG / "runtime.py", PKG / "runtime_spec.py", PKG / "checks.py", *sorted((PKG / "sim").rglob("*.py")),
           *sorted((PKG / "campaign").rglob("*.py"))]


def _missing(path: Path) -> list[str]:
    out: list[str] = []

    def visit(node: ast.AST, owner: str = "") -> None:
        for n in ast.iter_child_nodes(node):
            if isinstance(n, ast.ClassDef) and not n.name.startswith("_"):
                if not ast.get_docstring(n):
                    out.append(f"{path.name}:{n.lineno} class {n.name}: no docstring")
                visit(n, n.name + ".")
            elif isinstance(n, ast.FunctionDef) and not n.name.startswith("_"):
                args = [a for a in n.args.args + n.args.kwonlyargs if a.arg not in ("self", "cls")]
                what = [w for w, bad in (("docstring", not ast.get_docstring(n)),
                                         ("argument types", any(a.annotation is None for a in args)),
                                         ("return type", n.returns is None)) if bad]
                if what:
                    out.append(f"{path.name}:{n.lineno} {owner}{n.name}: no {', '.join(what)}")

    visit(ast.parse(path.read_text()))
    return out


def test_public_api_is_documented_and_typed() -> None:
    missing = [m for p in MODULES for m in _missing(p)]
    assert not missing, "\n".join(missing)
