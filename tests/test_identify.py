"""`vsa2gen identify` / `vsa2gen excite`: the estimator on simulated devices of the
independent plant (vsa2gen/sim: 14-bit encoders, noisy torques), its parts against closed forms, the
parameter file and every bad log. The 200-device study is `make identify-accuracy` (docs/identify.md);
here a few devices with 10 s logs."""
from __future__ import annotations

import math
import re
from pathlib import Path

import independent_plant
import numpy as np
import pytest

from vsa2gen import params
from vsa2gen.cli import main
from vsa2gen.ident import accuracy, excite, filters, fit, logs, online, spring
from vsa2gen.sim.plant import spring_terms

PAPER = params.PAPER
SHORT = excite.PlanSpec(duration=10.0)
N_DEVICES = 4


def test_spring_matches_the_independent_model_and_its_rho_derivative() -> None:
    phi = np.linspace(-1.1, 1.1, 45)
    for rho in (1.7, 1.75, 1.8):
        f, df = spring.f_and_drho(phi, rho)
        np.testing.assert_allclose(f, independent_plant.spring(phi, rho, 1.0)[1], rtol=1e-13, atol=1e-15)
        h = 1e-6
        fd = (spring.f_and_drho(phi, rho + h)[0] - spring.f_and_drho(phi, rho - h)[0]) / (2 * h)
        np.testing.assert_allclose(df, fd, rtol=1e-7, atol=1e-10)
    with pytest.raises(ValueError, match="phi_max"):
        spring.f_and_drho(np.array([1.25]), 1.75)


@pytest.mark.parametrize("sigma_t", [0.004, 0.015])
def test_kernels_against_closed_forms(sigma_t: float) -> None:
    """h * x, h' * x = h * x', h'' * x = h * x'' of sin(w t): the Gaussian's response exp(-w^2 s^2/2);
    the hold kernel of zero-order-held samples is the point kernel half a sample later."""
    dt = 1e-3
    t = np.arange(6000) * dt
    k = filters.Kernel.gaussian(sigma_t, dt)
    tc = t[k.centres(t.size, 1)]
    for f_hz in (0.1, 1.0, 10.0):
        w = 2 * math.pi * f_hz
        x, g = np.sin(w * t) + 2.0, math.exp(-0.5 * (w * sigma_t) ** 2)   # the offset checks the DC response
        # (the 4.5-sigma kernel of a first version leaked 1.4 rad/s^2 per rad of offset into h'' * x)
        assert np.max(np.abs(k.apply(x, "h", 1) - (g * np.sin(w * tc) + 2.0))) < 1e-8
        assert np.max(np.abs(k.apply(x, "dh", 1) - g * w * np.cos(w * tc))) < 1e-7 * (1 + w)
        assert np.max(np.abs(k.apply(x, "ddh", 1) + g * w * w * np.sin(w * tc))) < 1e-5 * (1 + w * w)
        shifted = g * np.sin(w * (tc - dt / 2)) + 2.0
        assert np.max(np.abs(k.apply(x, "hold", 1) - shifted)) < (w * dt) ** 2 / 20 + 1e-7  # sinc(w dt / 2)
    with pytest.raises(ValueError, match="sigma_t"):
        filters.Kernel.gaussian(0.001, dt)


@pytest.fixture(scope="module")
def devices() -> list[tuple[params.Params, logs.Log, fit.Fit]]:
    pl = excite.plan(SHORT)
    out = []
    for i in range(N_DEVICES):
        rng = np.random.default_rng(np.random.SeedSequence(77, spawn_key=(i,)))
        dev = excite.random_device(rng, PAPER)
        log = excite.record(pl, dev, seed=i)
        out.append((dev, log, fit.fit([log], PAPER)))
    return out


def test_accuracy_and_coverage_on_simulated_devices(devices) -> None:
    """Every parameter within the issue's bounds; the true values within 3 reported stddevs (all but
    at most one of the 32 values) and the stddevs not grossly conservative (rms z >= 0.3)."""
    rows = [{"true": d.as_dict(), "fit": f.params.as_dict(), "stddev": f.stddev} for d, _, f in devices]
    s = accuracy.summarise(rows)
    for n, target in accuracy.TARGETS.items():
        assert s[n]["max_error"] <= target, (n, s[n])
    z = np.array([[(r["fit"][n] - r["true"][n]) / r["stddev"][n] for n in fit.NAMES] for r in rows])
    print("\nz:", np.round(z, 2).tolist())
    assert np.count_nonzero(np.abs(z) > 3) <= 1
    assert np.sqrt(np.mean(z ** 2)) >= 0.3
    assert all(abs(r["fit"]["D"] - r["true"]["D"]) < 0.05 for r in rows)


def test_two_logs_fit_together(devices) -> None:
    """Two halves of one run give the whole run's values within their stddevs."""
    dev, log, whole = devices[0]
    n = log.t.size // 2
    halves = [logs.Log(f"half{i}", *(getattr(log, c)[sl] for c in logs.COLUMNS))
              for i, sl in enumerate((slice(0, n), slice(n, None)))]
    both = fit.fit(halves, PAPER)
    for n_ in ("r_over_l", "k1", "k2", "B", "Dq", "mgd"):
        assert abs(getattr(both.params, n_) - getattr(whole.params, n_)) < 3 * both.stddev[n_], n_


def test_identify_cli_writes_a_loadable_parameter_file(devices, tmp_path: Path) -> None:
    dev, log, res = devices[1]
    csv = tmp_path / "run.csv"
    logs.write_csv(csv, log)
    out, rep = tmp_path / "dev.toml", tmp_path / "report"
    assert main(["identify", str(csv), "--out", str(out), "--report", str(rep)]) == 0
    p = params.load(out)
    assert p == res.params  # the CSV round trip is exact
    from vsa2gen.runtime import RuntimeConfig
    assert RuntimeConfig(params=params.load(out)).params == p
    import tomllib
    data = tomllib.loads(out.read_text())
    assert set(data["stddev"]) == set(fit.NAMES) and data["stddev"]["k1"] == pytest.approx(res.stddev["k1"])
    assert data["residuals"]["motor1_rms"] > 0 and len(data["correlation"]["matrix"]) == 8
    assert {p_.name for p_ in rep.iterdir()} == {"identify.md", "springs.png", "link.png", "residuals.png"}
    assert (rep / "springs.png").stat().st_size > 10_000


def _bad(tmp_path: Path, log: logs.Log, capsys, edit) -> str:
    cols = {c: log.column(c).copy() for c in logs.COLUMNS}
    name = edit(cols) or "bad.csv"
    path = tmp_path / name
    if path.suffix == ".csv":
        keys = [c for c in logs.COLUMNS if c in cols]
        with path.open("w") as fh:
            fh.write(",".join(keys) + "\n")
            np.savetxt(fh, np.column_stack([cols[c] for c in keys]), delimiter=",", fmt="%.17g")
    else:
        np.savez(path, **cols)
    capsys.readouterr()
    assert main(["identify", str(path), "--out", str(tmp_path / "x.toml")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    return err


def _set(cols: dict, key: str, fn) -> None:
    cols[key] = fn(cols[key])


@pytest.mark.parametrize("edit, message", [
    (lambda c: [c.pop("tau2"), None][1], "missing column tau2: the header must name t, theta1, theta2, q, tau1, tau2"),
    (lambda c: [c.pop("q"), "bad.npz"][1], "missing key q"),
    (lambda c: _set(c, "theta1", lambda v: np.where(np.arange(v.size) == 500, np.nan, v)),
     "line 502: theta1 = nan is not finite"),
    (lambda c: _set(c, "t", lambda v: np.where(np.arange(v.size) == 300, v[298], v)), "t is not increasing at line 302"),
    (lambda c: [c.update({k: v[:1] for k, v in c.items()}), None][1], "1 sample: a log needs at least"),
    (lambda c: [_set(c, "tau1", lambda v: v / 1000), _set(c, "tau2", lambda v: v / 1000)][1],
     r"the logged torques are 1/(9\d\d|10\d\d) of what the preset predicts"),
    (lambda c: [_set(c, "tau1", lambda v: v * 1000), _set(c, "tau2", lambda v: v * 1000)][1],
     r"the logged torques are (9\d\d|10\d\d) times what the preset predicts"),
    (lambda c: [c.update({k: c[k] * 1000 for k in ("theta1", "theta2", "q")}), None][1],
     "rad, beyond the model's deflection limit"),
    (lambda c: _set(c, "t", lambda v: v * np.where(np.arange(v.size) > 100, 1.5, 1.0)), "t is not uniformly sampled"),
    (lambda c: [c.update({k: v[:3000] for k, v in c.items()}), None][1], "too short: 3 s of data"),
])
def test_bad_logs_get_one_line_and_exit_code_2(devices, tmp_path, capsys, edit, message: str) -> None:
    err = _bad(tmp_path, devices[0][1], capsys, edit)  # the device is within 20 % of the preset
    assert message in err or re.search(message, err), err


def test_unidentifiable_logs_name_what_is_missing(tmp_path) -> None:
    dev = PAPER
    rest = logs.Log("rest", np.arange(6000) * 1e-3, *(np.full(6000, v) for v in (0.5, -0.5, 0.0)),
                    np.full(6000, 2 * spring_terms(0.5, dev.r_over_l, dev.k1)[1]),
                    np.full(6000, 2 * spring_terms(-0.5, dev.r_over_l, dev.k2)[1]))
    with pytest.raises(fit.Unidentifiable, match="no motor motion"):
        fit.fit([rest], PAPER)
    flat = excite.record(excite.plan(excite.PlanSpec(duration=6.0, p_lo=0.6, p_hi=0.6001)), dev)
    with pytest.raises(fit.Unidentifiable, match="no stiffness change"):
        fit.fit([flat], PAPER)
    fixed = logs.Log("fixed", flat.t, flat.theta1, flat.theta2, np.zeros_like(flat.q), flat.tau1, flat.tau2)
    with pytest.raises(fit.Unidentifiable, match="no link motion"):
        fit.fit([fixed], PAPER)
    # The link swings a little and nothing else moves fast: M comes out too vague (36 %) to report.
    slow = excite.record(excite.plan(excite.PlanSpec(duration=5.0, common=1e-5, swing=0.015, motor=1e-5)), dev)
    with pytest.raises(fit.Unidentifiable, match=r"not identifiable from these logs: M \("):
        fit.fit([slow], PAPER)


def test_excite_writes_a_plan_within_the_limits(tmp_path: Path, capsys) -> None:
    out = tmp_path / "plan.csv"
    assert main(["excite", "--out", str(out), "--duration", "8"]) == 0
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert out.read_text().startswith("t,theta1_ref,theta2_ref\n") and data.shape == (8001, 3)
    import tomllib
    exp = tomllib.loads((tmp_path / "plan.expected.toml").read_text())
    assert set(exp["expected_stddev"]) == set(fit.NAMES)
    assert exp["limits"]["max_abs_phi_rad"] < excite.PHI_GUARD and exp["limits"]["max_abs_tau"] < excite.TAU_MAX
    assert 0 < exp["expected_stddev"]["k1"] < 0.01 * PAPER.k1
    assert "expected stddev" in capsys.readouterr().out


def test_params_load_errors(tmp_path: Path) -> None:
    f = tmp_path / "p.toml"
    f.write_text("[params]\nr_over_l = 1.7\nk = 480.0\nB = 7\nD = 0\nM = 0.1\nDq = 90\nmgd = 14\n[stddev]\nk1 = 1\n")
    p = params.load(f)
    assert (p.k1, p.k2, p.r_over_l) == (480.0, 480.0, 1.7)
    for text, msg in (("[params]\nk1 = 1\n", "params.r_over_l = <missing>"), ("x = 1\n", "[params] = <missing>"),
                      ("[params]\nr_over_l = 1.7\nk = 1\nk1 = 2\n", "params.k is invalid"),
                      (f.read_text().replace("Dq = 90", "Dq = 90\nmass = 3"), "params.mass is invalid: must be absent"),
                      (f.read_text().replace("B = 7", "B = -7"), "parameter B=-7.0 is invalid: must be > 0"),
                      (f.read_text().replace("B = 7", "B = '7'"), "params.B = '7' is invalid: must be a number"),
                      ("[params\n", "not valid TOML")):
        f.write_text(text)
        with pytest.raises(ValueError, match=msg.replace("[", r"\[").replace(".", r"\.")):
            params.load(f)
    with pytest.raises(FileNotFoundError):
        params.load(tmp_path / "missing.toml")


@pytest.fixture(scope="module")
def params_file(devices, tmp_path_factory) -> tuple[Path, params.Params]:
    """An identified device's parameter file (written by the library, as identify does)."""
    from vsa2gen.ident import result
    dev, log, res = devices[2]
    path = tmp_path_factory.mktemp("pf") / "dev.toml"
    result.write(path, res, ["simulated"])
    return path, res.params


def test_generate_takes_the_parameter_file(params_file, tmp_path: Path) -> None:
    path, p = params_file
    assert main(["generate", "--params", str(path), "--out", str(tmp_path)]) == 0
    h = (tmp_path / "vsa2.h").read_text()
    k1 = next(line for line in h.splitlines() if line.startswith("#define VSA2_PARAMS_DEFAULT"))
    assert f"VSA2_R({p.k1!r})" in k1 and f"VSA2_R({p.k2!r})" in k1 and f"VSA2_R({p.r_over_l!r})" in k1
    rc = (tmp_path / "vsa2_runtime_config.h").read_text()
    assert f"DEFAULT(params.k2, VSA2_R({p.k2!r}))" in rc
    assert main(["generate", "--params", str(path), "--arm", "arms/arm2.toml", "--out", str(tmp_path)]) == 2


def test_simulate_and_campaign_take_the_parameter_file(params_file, tmp_path: Path) -> None:
    import json
    path, p = params_file
    assert main(["simulate", "det", "--params", str(path), "--out", str(tmp_path), "--quiet"]) == 0
    js = json.loads((tmp_path / "det.json").read_text())["params"]
    assert js["preset"] == str(path) and js["k1"] == p.k1 and js["M"] == p.M
    assert main(["simulate", "det", "--params", str(path), "--preset", "paper", "--out", str(tmp_path)]) == 2
    from vsa2gen.campaign import evaluate
    spec = evaluate.Spec(law="paper", nominal=p, nominal_name=str(path))
    d, _, plant, cfg, _ = evaluate.simulate_draw(spec, 0)
    assert plant.params.k1 == p.k1 * d.factor("k1") and plant.params.r_over_l == p.r_over_l
    assert cfg.params == p  # the controller keeps the nominal model


def test_online_spring_estimate_agrees_with_the_offline_fit(devices) -> None:
    """The robust law's online spring estimate (the runtime's C estimator replayed on the same logs,
    vsa2gen/ident/online.py) against identify. The runtime's model: each device's own parameters with the
    preset's springs (springs 10 % off the model at most, the rest known), then the offline fit itself.
    The mean and the last reading agree with the fit within 3 of their combined stated stddevs; the
    stated stddev of every settled reading covers the true spring (>= 99 % within 3, rms z >= 0.5: not
    grossly conservative)."""
    opts = online.OnlineOptions()
    for dev, log, res in devices:
        model = dev.replace(k1=PAPER.k1, k2=PAPER.k2)
        tr = online.replay(log, model, opts)
        on = online.summarise([log], [tr], model, opts)
        off = np.array([res.params.k1, res.params.k2])
        off_sd = np.array([res.stddev["k1"], res.stddev["k2"]])
        z_mean = (on.mean - off) / np.hypot(on.mean_sd, off_sd)
        z_final = (on.final - off) / np.hypot(on.final_sd, off_sd)
        skip = round(opts.settle / log.dt)
        z_true = (tr[skip:] * [model.k1, model.k2] - [dev.k1, dev.k2]) / on.reading_sd
        print(f"\nk {dev.k1:.2f}, {dev.k2:.2f}: offline {off.round(2)} +- {off_sd.round(3)}, online mean "
              f"{on.mean.round(2)} +- {on.mean_sd.round(3)}, last {on.final.round(2)} +- {on.final_sd.round(3)}; "
              f"z {z_mean.round(2)}, {z_final.round(2)}; readings rms z {np.sqrt(np.mean(z_true ** 2, axis=0)).round(2)}")
        assert not on.at_bound and np.all(np.abs(z_mean) <= 3) and np.all(np.abs(z_final) <= 3)
        assert np.all(np.mean(np.abs(z_true) <= 3, axis=0) >= 0.99)
        assert np.all(np.sqrt(np.mean(z_true ** 2, axis=0)) >= 0.5)
        # With the fit as the runtime's model the estimate stays at the fitted springs: kf = 1 within its stddev.
        on_id = online.summarise([log], [online.replay(log, res.params, opts)], res.params, opts)
        assert np.all(np.abs(on_id.mean - off) <= 3 * np.hypot(on_id.mean_sd, off_sd))
    # online.compare does both on the log (its own fit: the same as the fixture's) and says they agree.
    dev, log, res = devices[0]
    both = online.compare([log], PAPER, dev.replace(k1=PAPER.k1, k2=PAPER.k2))
    assert both["agree"] and both["fit"].params == res.params
    assert all(abs(both["sides"][n]["z_mean"]) <= 3 and both["sides"][n]["offline"] == getattr(res.params, n)
               for n in ("k1", "k2"))


def test_online_replay_is_the_runtimes_estimate_in_its_loop() -> None:
    """The robust law driving a device with springs x(1.06, 0.95) on the paper's reference (14-bit
    encoders, differenced velocities): replaying its log gives the runtime's own telemetry kf (to
    rounding), and the last reading holds the true springs within 3 stated stddevs."""
    dev = PAPER.replace(k1=PAPER.k1 * 1.06, k2=PAPER.k2 * 0.95)
    log, kf = online.closed_loop(dev, PAPER, t_end=3.0)
    tr = online.replay(log, PAPER)
    assert np.max(np.abs(tr - kf)) < 1e-12
    on = online.summarise([log], [tr], PAPER, online.OnlineOptions(settle=1.0))
    z = (on.final - [dev.k1, dev.k2]) / on.final_sd
    print(f"\nlast reading {on.final.round(3)} +- {on.final_sd.round(3)} (true {dev.k1:g}, {dev.k2:g}): z {z.round(2)}")
    assert np.all(np.abs(z) <= 3) and np.all(on.final_sd < 0.002 * np.array([dev.k1, dev.k2]))


def test_online_bad_input() -> None:
    with pytest.raises(ValueError, match="online batch = 0.5 s is invalid: must be >= 10 t_spring"):
        online.OnlineOptions(batch=0.5)
    with pytest.raises(ValueError, match="online t_spring = -1 is invalid"):
        online.OnlineOptions(t_spring=-1)
    short = excite.record(excite.plan(excite.PlanSpec(duration=4.0)), PAPER)
    with pytest.raises(ValueError, match="less than two batches"):
        online.summarise([short], [online.replay(short, PAPER)], PAPER, online.OnlineOptions(settle=3.0))


def test_control_laws_with_the_identified_parameters(devices) -> None:
    """The robust law with the fitted model on the device it was fitted on (paper's reference, free
    motion, 1 kHz): max |q - q_d| <= 1e-3 rad and max |sigma - sigma_d| <= 1 % of sigma_d, where the
    preset's model misses the stiffness by more than 1 %. The paper's law at 10 kHz on the device of
    Figs. 15-17 (springs +5 % / -5 %) with the parameters fitted to a 10 s plan of it tracks the free
    motion without a fault, where the figures' model (the preset, inertias +30 %) goes singular."""
    pres = []
    for dev, _, res in devices[:2]:
        ident = accuracy.free_motion(dev, res.params, "robust", 1000.0)
        pres.append(accuracy.free_motion(dev, PAPER, "robust", 1000.0))
        print(f"\nrobust, identified: {ident}\n        preset: {pres[-1]}")
        assert not ident["fault"] and ident["max_q_error_rad"] <= 1e-3 and ident["max_sigma_error_rel"] <= 0.01
    assert max(p["max_sigma_error_rel"] for p in pres) > 0.01
    from vsa2gen.sim.scenarios.perturbed import PERTURB_INERTIA
    fig = accuracy.figs_15_17_device(PAPER)
    ident = fit.fit([excite.record(excite.plan(SHORT), fig, seed=99)], PAPER).params
    paper = accuracy.free_motion(fig, ident, "paper", 10_000.0)
    figs = accuracy.free_motion(fig, PAPER.replace(M=PAPER.M * PERTURB_INERTIA, B=PAPER.B * PERTURB_INERTIA),
                                "paper", 10_000.0)
    print(f"paper's law, identified: {paper}\n              figures' model: {figs}")
    assert not paper["fault"] and paper["t_end_s"] == pytest.approx(5.0) and paper["max_q_error_rad"] < 0.1
    assert paper["max_sigma_error_rel"] < 1e-3
    assert figs["fault"] and figs["t_fault_s"] < 0.5 and figs["fault_rc"] == -3  # VSA2_E_SINGULAR


def test_identify_and_excite_help(capsys) -> None:
    for cmd, words in (("identify", ("LOG", "--out FILE.toml", "--preset", "--report DIR", "t,theta1,theta2,q,tau1,tau2",
                                     "[stddev]", "exit code 2", "docs/identify.md")),
                       ("excite", ("--out PLAN.csv", "--params FILE.toml", "--duration S", "t,theta1_ref,theta2_ref"))):
        with pytest.raises(SystemExit) as e:
            main([cmd, "--help"])
        assert e.value.code == 0
        out = " ".join(capsys.readouterr().out.split())
        for w in words:
            assert w in out, (cmd, w)
