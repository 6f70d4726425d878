"""Closed-loop software-in-the-loop simulation of the VSA-II arm.

The plant (`plant`) is model (6) written from the paper and integrated in continuous time;
the controller in the loop is the compiled generated C with the firmware's supervisor
(c_runtime), called once per sample with the sampled state, torques held over the sample.
`design` holds the choices the paper leaves open, `options` the options of a run; the scenarios
(`scenarios`, one module each) reproduce the paper's Figs. 4-17; `cli` is `vsa2gen simulate`.
"""
