"""Every CLI error: exit code 2, one line naming the file or option and what is wrong, no traceback;
an unknown option of a subcommand shows that subcommand's usage."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from vsa2gen.cli import main
from vsa2gen.paths import repo_root

ARMS = (repo_root() or Path(__file__).resolve().parent.parent) / "arms"


def _error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> list[str]:
    """Run the CLI; assert exit code 2 and return the stderr lines."""
    try:
        rc = main(argv)
    except SystemExit as e:  # argparse's usage errors
        rc = e.code
    assert rc == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err.strip().splitlines()


@pytest.fixture
def files(tmp_path: Path) -> dict[str, Path]:
    (tmp_path / "dir").mkdir()
    (tmp_path / "latin1.toml").write_bytes('name = "m\xf6we"\n'.encode("latin-1"))
    text = (ARMS / "wrist3.urdf").read_text()
    (tmp_path / "cut.urdf").write_text(text[: len(text) // 2])
    return {"dir": tmp_path / "dir", "latin1": tmp_path / "latin1.toml", "cut": tmp_path / "cut.urdf",
            "none": tmp_path / "none.toml", "out": tmp_path / "out"}


@pytest.mark.parametrize("case, argv, want", [
    ("arm directory", ["--arm", "{dir}"], "{dir}: is a directory, expected an arm description (TOML)"),
    ("arm missing", ["--arm", "{none}"], "{none}: no such file, expected an arm description (TOML)"),
    ("arm not UTF-8", ["--arm", "{latin1}"],
     "{latin1}: not UTF-8 text (byte 0xf6 at offset 9), expected an arm description (TOML)"),
    ("truncated URDF", ["--urdf", "{cut}"], "{cut}: not well-formed XML: "),
    ("urdf directory", ["--urdf", "{dir}"], "{dir}: is a directory, expected a URDF file"),
    ("VSA table not UTF-8", ["--urdf", str(ARMS / "wrist3.urdf"), "--vsa", "{latin1}"],
     "{latin1}: not UTF-8 text (byte 0xf6 at offset 9), expected a VSA table (TOML)"),
])
def test_generate_input_errors(capsys, files: dict[str, Path], case: str, argv: list[str], want: str) -> None:
    lines = _error(capsys, ["generate", *(a.format(**files) for a in argv), "--out", str(files["out"])])
    assert len(lines) == 1, lines
    assert lines[0].startswith("vsa2gen generate: error: " + want.format(**files)), lines
    assert not files["out"].exists()


def test_unknown_option_of_a_subcommand_shows_its_usage(capsys) -> None:
    lines = _error(capsys, ["generate", "--bogus"])
    assert lines[0].startswith("usage: vsa2gen generate ") and "--arm FILE" in " ".join(lines)
    assert lines[-1] == "vsa2gen generate: error: unrecognized arguments: --bogus"


@pytest.mark.parametrize("argv, want", [
    (["--bogus"], "vsa2gen: error: unrecognized arguments: --bogus; a command is required: "
                  "generate, bench, simulate, campaign, identify, excite"),
    ([], "vsa2gen: error: a command is required: generate, bench, simulate, campaign, identify, excite"),
])
def test_top_level_errors_name_the_commands(capsys, argv: list[str], want: str) -> None:
    lines = _error(capsys, argv)
    assert lines[0].startswith("usage: vsa2gen ") and lines[-1] == want


def test_entry_point_has_no_traceback(tmp_path: Path) -> None:
    # The installed command path (python -m vsa2gen), for the case that used to raise IsADirectoryError.
    res = subprocess.run([sys.executable, "-m", "vsa2gen", "generate", "--arm", str(tmp_path), "--out",
                          str(tmp_path / "o")], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and res.stderr.strip().count("\n") == 0, res.stderr
    assert res.stderr.startswith(f"vsa2gen generate: error: {tmp_path}: is a directory")
