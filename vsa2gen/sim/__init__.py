"""Closed-loop software-in-the-loop simulation of the VSA-II arm.

The plant (`plant`) is model (6) written from the paper and integrated in continuous time;
the controller in the loop is the compiled generated C with the firmware's supervisor
(c_runtime), called once per sample with the sampled state, torques held over the sample.
`design` holds the choices the paper leaves open, `options` the options of a run; the scenarios
(`scenarios`, one module each) reproduce the paper's Figs. 4-17; `cli` is `vsa2gen simulate`.
"""

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .api import Result


def run(scenario: str, **options: Any) -> "Result":
    """Run one scenario from Python and return its result object (vsa2gen.sim.api.run: time
    series as numpy arrays, metrics, the JSON dict, figures); writes files only if out_dir is
    given. Loads the simulation stack on first use."""
    from .api import run as _run

    return _run(scenario, **options)
