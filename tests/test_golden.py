"""The committed generated/ equals a fresh render, and rendering is deterministic."""
from vsa2gen import codegen
from vsa2gen.paths import generated_dir


def test_committed_generated_matches_fresh_render() -> None:
    diffs = codegen.check(codegen.render(), generated_dir())
    assert not diffs, "generated/ is out of date; run `make generate`:\n" + "\n".join(diffs)[:20000]


def test_render_is_deterministic() -> None:
    assert codegen.render() == codegen.render()
