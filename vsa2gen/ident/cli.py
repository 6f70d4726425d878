"""`vsa2gen identify LOG... --out FILE.toml [--preset NAME] [--report DIR]` and
`vsa2gen excite --out PLAN.csv [--preset NAME | --params FILE] [--duration S] [--rate HZ] [--seed N]`."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .. import params as params_mod

_IDENTIFY_DOC = """Fit the parameters of one VSA-II (r_over_l, k1, k2, B, D, M, Dq, mgd) to logged runs.

Each LOG is a CSV file with the header t,theta1,theta2,q,tau1,tau2 (s, rad, the preset's torque unit;
tau = the torques applied to the motors over [t_k, t_k + dt)) or an .npz file with those keys, uniformly
sampled; several logs of one device are fitted together. The model's equations are filtered as a whole
(no differentiation of the encoders) and fitted by nonlinear least squares; FILE.toml gets [params]
(read by --params of simulate, campaign, generate and vsa2gen.params.load), [stddev] (block-robust
standard deviations), [residuals] and [correlation]. Bad or unidentifiable logs: one line naming the
problem, exit code 2. Method and measured accuracy: docs/identify.md."""


def register(sub: argparse._SubParsersAction) -> None:
    """Add the `identify` and `excite` subcommands to the CLI's subparsers."""
    p = sub.add_parser("identify", help="fit a device's parameters to logged runs (docs/identify.md)",
                       description=_IDENTIFY_DOC, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("logs", nargs="+", type=Path, metavar="LOG", help="log files (.csv or .npz) of one device")
    p.add_argument("--out", type=Path, required=True, metavar="FILE.toml", help="parameter file to write")
    p.add_argument("--preset", default="paper", choices=sorted(params_mod.PRESETS),
                   help="starting point and unit set of the fit (default paper: N mm, kg m mm, s)")
    p.add_argument("--report", type=Path, default=None, metavar="DIR",
                   help="also write DIR/identify.md with plots (spring torques per side, link dynamics, residuals)")
    p.set_defaults(run=run_identify)
    e = sub.add_parser("excite", help="write an excitation plan for identify, with its expected stddevs",
                       description="Write an excitation plan: motor position references theta1_ref, theta2_ref "
                                   "(CSV: t,theta1_ref,theta2_ref) for the device's motor position loops that make "
                                   "every parameter identifiable within the deflection guard and the torque limit "
                                   "of the runtime's defaults, and PLAN.expected.toml with the standard deviations "
                                   "identify reaches on a simulated device of the preset recording it "
                                   "(docs/identify.md, 'Recording on a device').")
    e.add_argument("--out", type=Path, required=True, metavar="PLAN.csv", help="plan file to write")
    src = e.add_mutually_exclusive_group()
    src.add_argument("--preset", default=None, choices=sorted(params_mod.PRESETS), help="device model (default paper)")
    src.add_argument("--params", type=Path, default=None, metavar="FILE.toml", help="device model from a parameter file")
    e.add_argument("--duration", type=float, default=20.0, metavar="S", help="plan length [s] (default 20)")
    e.add_argument("--rate", type=float, default=1000.0, metavar="HZ", help="sample rate [Hz] (default 1000)")
    e.add_argument("--seed", type=int, default=1, metavar="N", help="phases of the multisines (default 1)")
    e.set_defaults(run=run_excite)


def run_identify(args: argparse.Namespace) -> int:
    """`vsa2gen identify`: read and check the logs, fit, write the parameter file (and the report)."""
    from . import fit, logs, result

    nominal = params_mod.preset(args.preset)
    # Angles beyond the four-bar's static bound cannot be deflections in rad (degrees, mrad).
    data = [logs.read(p, phi_limit=1.5 * nominal.phi_max) for p in args.logs]
    res = fit.fit(data, nominal)
    sources = [str(p) for p in args.logs]
    out = result.write(args.out, res, sources)
    if args.report is not None:
        from . import report

        report.write(args.report, res, sources, out)
    sd = res.stddev
    for n in fit.NAMES:
        v = getattr(res.params, n)
        print(f"{n:9s} {v:12.6g} +- {sd[n]:.3g}")
    print(f"vsa2gen identify: wrote {out}", file=sys.stderr)
    return 0


def run_excite(args: argparse.Namespace) -> int:
    """`vsa2gen excite`: the plan, checked and its expected stddevs measured on a simulated device."""
    from . import excite, fit

    device = params_mod.load(args.params) if args.params is not None else params_mod.preset(args.preset or "paper")
    spec = excite.PlanSpec(rate_hz=args.rate, duration=args.duration, seed=args.seed)
    pl = excite.plan(spec)
    log = excite.record(pl, device)
    limits = excite.check_limits(log, device)
    res = fit.fit([log], device)
    out = args.out
    out.parent.mkdir(parents=True, exist_ok=True)
    excite.write_plan(out, pl)
    expected = out.with_suffix(".expected.toml")
    sd = res.stddev
    expected.write_text(
        f"# Expected standard deviations of `vsa2gen identify` on a log of {out.name}, recorded by a simulated device\n"
        "# of the model below with the defaults of vsa2gen.ident.excite.Recorder (motor PD loops of 25 Hz,\n"
        "# 14-bit encoders, torque noise 1 [torque] rms).\n\n[expected_stddev]\n"
        + "".join(f"{n} = {sd[n]!r}\n" for n in fit.NAMES)
        + "\n[limits]  # on the simulated device\n" + "".join(f"{k} = {v!r}\n" for k, v in limits.items()))
    for n in fit.NAMES:
        v = getattr(device, n)
        rel = f" ({100 * sd[n] / abs(v):.2g} %)" if v else ""
        print(f"{n:9s} expected stddev {sd[n]:.3g}{rel}")
    print(f"vsa2gen excite: wrote {out} ({pl.t.size} samples, {spec.duration:g} s) and {expected}; max |phi| "
          f"{limits['max_abs_phi_rad']:.3f} rad, max |tau| {limits['max_abs_tau']:.4g}", file=sys.stderr)
    return 0
