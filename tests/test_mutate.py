"""tools/mutate.py's mutant list stays applicable: every mutant's text occurs exactly once in its
file (a refactor that moves the text must update the list, not silently skip the mutant), its
tests exist, ids are unique, and every kept survivor is a mutant with a reason."""
from __future__ import annotations

import importlib.util
import sys

import pytest

from vsa2gen.paths import repo_root

ROOT = repo_root()


@pytest.mark.skipif(ROOT is None, reason="needs the source checkout")
def test_every_mutant_applies_once_to_the_current_sources() -> None:
    spec = importlib.util.spec_from_file_location("vsa2_tools_mutate", ROOT / "tools" / "mutate.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("vsa2_tools_mutate", mod)  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    ids = [m.id for m in mod.MUTANTS]
    assert len(ids) == len(set(ids)) >= 25
    for m in mod.MUTANTS:
        assert (ROOT / m.file).read_text().count(m.old) == 1, m.id
        assert m.old != m.new and m.tests, m.id
        for t in m.tests:
            assert (ROOT / t.split("::")[0]).is_file(), (m.id, t)
    assert set(mod.KEPT) <= set(ids) and all(mod.KEPT.values())
