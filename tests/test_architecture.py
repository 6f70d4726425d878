"""The import rules of docs/architecture.md, checked in fresh interpreters."""
import subprocess
import sys

import pytest

SYMBOLIC = {"vsa2gen.model", "vsa2gen.robust", "vsa2gen.derive", "vsa2gen.guard", "vsa2gen.emit", "vsa2gen.render"}


def _loaded(code: str) -> set[str]:
    script = f"import sys\n{code}\nprint(' '.join(m for m in sys.modules if m.startswith('vsa2gen')))"
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    return set(res.stdout.split())


def test_simulation_never_imports_the_derivation() -> None:
    loaded = _loaded("import vsa2gen.sim.plant, vsa2gen.sim.loop, vsa2gen.sim.report\n"
                     "from vsa2gen.sim import scenarios\nscenarios.registry()")
    assert "vsa2gen.sim.scenarios.matched" in loaded  # the scenarios were imported
    assert not loaded & SYMBOLIC, loaded & SYMBOLIC


def test_identification_never_imports_the_derivation() -> None:
    """The fit takes its spring from the reference plant (vsa2gen/ident/spring.py) and simulates on it."""
    loaded = _loaded("import vsa2gen.ident.fit, vsa2gen.ident.excite, vsa2gen.ident.cli, vsa2gen.ident.accuracy")
    assert not loaded & SYMBOLIC, loaded & SYMBOLIC


@pytest.mark.parametrize("module, allowed", [
    ("vsa2gen.emit", {"vsa2gen", "vsa2gen.emit"}),
    ("vsa2gen.derive", {"vsa2gen", "vsa2gen.spec", "vsa2gen.geometry", "vsa2gen.params", "vsa2gen.model",
                        "vsa2gen.robust", "vsa2gen.derive"}),
    ("vsa2gen.guard", {"vsa2gen", "vsa2gen.spec", "vsa2gen.geometry", "vsa2gen.params", "vsa2gen.model",
                       "vsa2gen.robust", "vsa2gen.derive", "vsa2gen.guard"}),
    ("vsa2gen.sim.plant_spring", {"vsa2gen", "vsa2gen.spec", "vsa2gen.geometry", "vsa2gen.sim", "vsa2gen.sim.plant_spring"}),
])
def test_layers_import_only_what_is_below(module, allowed) -> None:
    assert _loaded(f"import {module}") <= allowed


def test_command_line_help_loads_no_simulation_stack() -> None:
    loaded = _loaded("from vsa2gen import cli\ncli.parser()")
    assert not {m for m in loaded if m.startswith("vsa2gen.sim.scenarios.")} and "vsa2gen.sim.plots" not in loaded


def test_architecture_doc_names_every_directory_and_module() -> None:
    """docs/architecture.md names every top-level folder of the checkout (as `name/`), every package
    of vsa2gen (`name/`) and every module outside the scenarios (by file name); the scenarios are
    one module each, found through their registry (tests/test_sim_scenarios.py)."""
    from vsa2gen.paths import repo_root

    root = repo_root()
    if root is None:
        pytest.skip("needs the source checkout")
    doc = (root / "docs" / "architecture.md").read_text()
    files = subprocess.run(["git", "ls-files"], cwd=root, capture_output=True, text=True, check=True).stdout.split()
    missing = sorted({f.split("/")[0] + "/" for f in files if "/" in f and not f.startswith(".")} - {"generated/"})
    missing = [d for d in missing if f"`{d}" not in doc and f" {d}" not in doc]
    pkg = root / "vsa2gen"
    for p in sorted(pkg.rglob("*.py")):
        rel = p.relative_to(pkg)
        if p.name == "__init__.py":
            if len(rel.parts) > 1 and f"{rel.parts[-2]}/" not in doc:
                missing.append(str(rel.parent) + "/")
        elif "scenarios" not in rel.parts and f"`{p.name}`" not in doc and f"{rel}" not in doc:
            missing.append(str(rel))
    missing += [str(p.relative_to(pkg)) for p in sorted(pkg.rglob("*.[ch]")) if p.name not in doc]
    assert not missing, f"docs/architecture.md does not name {missing}"


def test_architecture_doc_names_every_subcommand() -> None:
    """docs/architecture.md's command-line paragraph names every subcommand of `vsa2gen` (as `name`)
    and says where it lives."""
    import argparse

    from vsa2gen import cli
    from vsa2gen.paths import repo_root

    root = repo_root()
    if root is None:
        pytest.skip("needs the source checkout")
    doc = (root / "docs" / "architecture.md").read_text()
    para = next(p for p in doc.split("\n\n") if p.startswith("The command line"))
    sub = next(a for a in cli.parser()._actions if isinstance(a, argparse._SubParsersAction))
    names = sorted(sub.choices)
    assert len(names) >= 6, names
    assert [n for n in names if f"`{n}`" not in para] == []
