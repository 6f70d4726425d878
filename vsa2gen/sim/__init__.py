"""Closed-loop software-in-the-loop simulation of the VSA-II arm (issue 3).

The plant (`plant`) is model (6) written from the paper and integrated in continuous time;
the controller in the loop is the compiled generated C with the firmware's supervisor
(c_runtime), called once per sample with the sampled state, torques held over the sample.
Scenarios (`scenarios`) reproduce the paper's Figs. 4-17; `cli` is `vsa2gen simulate`.
"""

# The CLI's scenario names (kept here so `vsa2gen --help` need not import the simulation stack);
# scenarios.SCENARIOS maps exactly these names to their functions.
SCENARIO_NAMES = ("det", "matched", "initial-error", "collision", "perturbed", "rate-study", "robustness",
                  "contact-stability", "arm2-collision")
