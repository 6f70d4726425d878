"""vsa2gen: symbolic code generation for the VSA-II variable stiffness actuator controller."""
__version__ = "0.3.0"
