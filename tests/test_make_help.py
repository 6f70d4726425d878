"""`make help` lists every target of Makefile and mk/*.mk (its .PHONY declarations) with one line each."""
import re
import shutil
import subprocess

import pytest

from vsa2gen.paths import repo_root

ROOT = repo_root()


@pytest.mark.skipif(ROOT is None or shutil.which("make") is None, reason="needs the source checkout and make")
def test_make_help_lists_every_target() -> None:
    phony: set[str] = set()
    for path in [ROOT / "Makefile", *sorted((ROOT / "mk").glob("*.mk"))]:
        for line in path.read_text().splitlines():
            if line.startswith(".PHONY:"):
                phony.update(line.split(":", 1)[1].split())
    out = subprocess.run(["make", "-s", "--no-print-directory", "help"], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout
    listed = {}
    for line in out.splitlines():
        m = re.match(r"^  (\S+)\s+(\S.*)$", line)
        assert m, f"not 'target description': {line!r}"
        listed[m.group(1)] = m.group(2)
    assert set(listed) == phony, (phony - set(listed), set(listed) - phony)
    assert len(out.splitlines()) == len(phony)
