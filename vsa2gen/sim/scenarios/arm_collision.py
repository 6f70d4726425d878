"""arm-collision: any arm description (--arm FILE / --urdf FILE [--vsa FILE]) runs into a sphere, on the
builtin plant or in MuJoCo (--engine), with the robust law through the arm runtime or the paper's law
(vsa2gen.arm.collision)."""
from __future__ import annotations

from ..markdown import table
from ..options import Options

NAME = "arm-collision"
TITLE = "N-dof arm collision: detection and reaction, builtin plant or MuJoCo"
ORDER = 95
OPTIONS = ("rate_hz", "law", "arm_file", "urdf_file", "vsa_file", "engine")
METRICS = ("engine", "law", "fault_rc", "detect_delay_s", "max_tracking_error_rad", "sigma_final", "realtime_factor")
COMPARE = (("free-motion max tracking error [rad]", "max_tracking_error_rad"),
           ("detection delay after the first contact [s]", "detect_delay_s"), ("fault code", "fault_rc"),
           ("passed (detected in 10 ms, no fault, at rest out of contact)", "pass"))
LAW_IN_NAME = False  # OUT/arm-collision.json for either law (the JSON says which)


def run(ctx: Options) -> dict:
    """Run arm-collision (vsa2gen.arm.collision.run) with ctx's arm, engine, law and rate; returns the
    JSON dict with its details (the files: OUT/arm-collision.json, -details.json, .png)."""
    try:
        from ...arm import collision
    except ImportError as e:  # the N-dof area is optional for the 1-dof scenarios
        raise FileNotFoundError(f"arm-collision needs vsa2gen.arm.collision, which is not importable: {e}") from e
    if ctx.engine == "mujoco":
        try:
            import mujoco  # noqa: F401
        except ImportError as e:
            raise FileNotFoundError(f"arm-collision --engine mujoco needs the python package mujoco: {e}") from e
    arm = collision.load_arm(ctx.arm_file, ctx.urdf_file, ctx.vsa_file)
    return collision.run(ctx.out_dir, arm, ctx.engine, ctx.law, rate_hz=ctx.rate_hz)


def details(res: dict) -> list[str]:
    """The report's text: the contract's keys and the run's details."""
    d = res.get("details", {})
    rows = [(k, res[k]) for k in METRICS] + [(k, v) for k, v in d.items() if not isinstance(v, (dict, list))]
    return [""] + table(["metric", "value"], rows)
