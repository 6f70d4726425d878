"""The committed generated/ equals a fresh render, and rendering is deterministic."""
from vsa2gen import render
from vsa2gen.paths import generated_dir


def test_committed_generated_matches_fresh_render() -> None:
    diffs = render.check(render.render(), generated_dir())
    assert not diffs, "generated/ is out of date; run `make generate`:\n" + "\n".join(diffs)[:20000]


def test_render_is_deterministic() -> None:
    assert render.render() == render.render()
