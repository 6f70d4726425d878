"""vsa2gen.sim.run (the notebook API), the strict `simulate` options, `--help` of every
subcommand, and the progress display (terminal only)."""
from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest

from vsa2gen import cli, sim
from vsa2gen.sim import loop


@pytest.fixture(scope="module")
def collision() -> sim.api.Result:
    return sim.run("collision", t_end=3.2)


def test_run_returns_series_metrics_json_and_writes_nothing(collision, tmp_path: Path,
                                                             monkeypatch: pytest.MonkeyPatch) -> None:
    res = collision
    n = len(res.t)
    assert n == 3201 and res.t[1] == pytest.approx(1e-3)
    assert res.x.shape == (n, 6) and res.tau.shape == (n, 2)
    for name in ("r", "q_d", "sigma", "sigma_d", "mode"):
        assert getattr(res, name).shape == (n,), name
    # The arrays are the run the metrics were computed from (recomputed here from the arrays).
    m = res.metrics
    assert res.json["scenario"] == "collision" and m is res.json["metrics"]
    k = int(np.argmax(res.mode == 1))
    assert res.mode[k - 1] == 0 and res.t[k] == pytest.approx(m["t_detect_s"], abs=1e-12)
    assert float(res.sigma[-1]) == pytest.approx(m["sigma_final"], rel=1e-12)
    assert float(res.x[-1, 2]) == pytest.approx(m["q_final_rad"], rel=1e-12)
    assert np.all(res.q_d[k:] == res.q_d[k])                  # q_d held at the detection pose while reacting
    assert set(res.figures) == {"collision.png"} and res.figures["collision.png"][:4] == b"\x89PNG"
    # No file was written where a user would see it; save() writes them on request.
    monkeypatch.chdir(tmp_path)
    assert sorted(p.name for p in res.save("out")) == ["collision.json", "collision.png"]
    assert json.loads((tmp_path / "out" / "collision.json").read_text()) == res.json
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_run_with_out_dir_writes_like_the_cli(tmp_path: Path) -> None:
    res = sim.run("det", out_dir=tmp_path, precision="f32")
    assert (tmp_path / "det.json").is_file() and (tmp_path / "det.png").is_file()
    assert res.t is None and res.x is None                      # det is a grid, not a closed-loop run
    assert res.json["precision"] == "f32" and res.metrics["nonsingular_off_line"] is True


def test_run_option_errors_name_the_option() -> None:
    with pytest.raises(ValueError, match=r"option 'rate_hz' does not apply to scenario 'det': it takes precision, "
                                         r"preset"):
        sim.run("det", rate_hz=2000.0)
    with pytest.raises(ValueError, match=r"option 'preset' does not apply to scenario 'arm2-collision'"):
        sim.run("arm2-collision", preset="paper-m1")
    with pytest.raises(TypeError, match=r"option 'rate' is invalid: must be one of .*rate_hz"):
        sim.run("matched", rate=2000.0)
    with pytest.raises(TypeError, match=r"rate_hz = '2000' is invalid: must be a real number"):
        sim.run("matched", rate_hz="2000")
    with pytest.raises(ValueError, match=r"rate 50.0 Hz is invalid: must be in \[100, 1e6\] Hz"):
        sim.run("matched", rate_hz=50.0)
    with pytest.raises(KeyError, match="unknown scenario 'fig4'"):
        sim.run("fig4")


@pytest.mark.parametrize("argv, flag", [
    (["simulate", "det", "--rate", "2000"], "--rate"),
    (["simulate", "arm2-collision", "--preset", "paper-m1"], "--preset"),
    (["simulate", "contact-stability", "--rate", "1000"], "--rate"),
])
def test_cli_option_that_does_not_apply_is_an_error(argv, flag: str, tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main([*argv, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert f"option {flag} does not apply to scenario {argv[1]!r}" in err, err
    assert not any(tmp_path.iterdir())                         # refused before running


def test_every_subcommand_help_has_a_description_and_ranges() -> None:
    subs = cli.parser()._subparsers._group_actions[0].choices
    assert set(subs) >= {"generate", "simulate", "bench"}
    for name, p in subs.items():
        assert p.description and len(p.description) > 40, name
    sim_help = subs["simulate"].format_help()
    for text in ("100 to 1e6", "f64 or f32", "paper, paper-m1", "det ", "--precision --preset",
                 "arm2-collision", "--rate --precision"):
        assert text in sim_help, text
    gen_help = subs["generate"].format_help()
    for text in ("--urdf FILE", "--vsa TABLE", "1 to 6 revolute joints", "./generated"):
        assert text in " ".join(gen_help.split()), text
    bench_help = " ".join(subs["bench"].format_help().split())
    assert ">= 1" in bench_help and "> 0" in bench_help


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_only_on_a_terminal() -> None:
    log = io.StringIO()
    with loop.Progress("sweep", 3, stream=log) as prog:
        for _ in range(3):
            prog.tick("x")
    assert log.getvalue() == ""                                # a log file gets no carriage returns
    tty = _Tty()
    with loop.Progress("sweep", 3, stream=tty) as prog:
        prog.tick("x")
    assert tty.getvalue().startswith("\r  sweep: 0/3") and "1/3" in tty.getvalue() and tty.getvalue().endswith("\n")
