"""The repository stands alone: no file cites the project notes outside it, an issue number or a
path outside the checkout; the changelog is the one place that names issues. Runs over the files
git knows (tracked and new, not ignored), as `git grep` would."""
from __future__ import annotations

import re
import subprocess

import pytest

from vsa2gen.paths import repo_root

ROOT = repo_root()
# Spelled in pieces, so that this file does not match itself.
FORBIDDEN = {
    "the notes file outside the repository": re.compile("NOTES" + r"\.md"),
    "an issue number": re.compile("issue" + r"s? #?[0-9]", re.I),
    "a folder outside the checkout": re.compile(r"\.\./" + "shared|/work/" + "shared"),
}
ALLOWED_FILES = {"CHANGELOG.md"}


def _files() -> list[str]:
    try:
        out = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                             capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    return sorted(set(out.split()))


@pytest.mark.skipif(ROOT is None, reason="needs the source checkout")
def test_no_citation_outside_the_repository() -> None:
    hits = []
    for name in _files():
        path = ROOT / name
        if name in ALLOWED_FILES or not path.is_file():
            continue
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue  # binary (figures, seeds)
        for what, rx in FORBIDDEN.items():
            for m in rx.finditer(text):
                line = text.count("\n", 0, m.start()) + 1
                hits.append(f"{name}:{line}: {what}: {text.splitlines()[line - 1].strip()[:100]}")
    assert not hits, "cite docs/errata.md or docs/findings.md instead:\n" + "\n".join(hits)


@pytest.mark.skipif(ROOT is None, reason="needs the source checkout")
def test_the_cited_documents_exist() -> None:
    for doc in ("docs/errata.md", "docs/findings.md"):
        assert (ROOT / doc).is_file(), doc
    cited = set()
    for name in _files():
        p = ROOT / name
        if p.is_file() and p.suffix in (".py", ".c", ".h", ".jinja", ".md", ".toml", ".mk"):
            cited |= set(re.findall(r"docs/[\w-]+\.md", p.read_text(errors="replace")))
    missing = sorted(d for d in cited if not (ROOT / d).is_file())
    assert not missing, missing
