"""The import rules of docs/architecture.md, checked in fresh interpreters."""
import subprocess
import sys

import pytest

SYMBOLIC = {"vsa2gen.model", "vsa2gen.robust", "vsa2gen.derive", "vsa2gen.emit", "vsa2gen.render"}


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
])
def test_layers_import_only_what_is_below(module, allowed) -> None:
    assert _loaded(f"import {module}") <= allowed


def test_command_line_help_loads_no_simulation_stack() -> None:
    loaded = _loaded("from vsa2gen import cli\ncli.parser()")
    assert not {m for m in loaded if m.startswith("vsa2gen.sim.scenarios.")} and "vsa2gen.sim.plots" not in loaded
