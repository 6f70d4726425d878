"""Argument checks shared by the Python wrappers of the C code (compiled, runtime, arm.library).

Every check names the argument and what it must be, in one layout:
    `NAME = VALUE is invalid: must be WHAT`
TypeError for a value of the wrong kind (a string, a complex number, None, a mapping where
numbers belong), ValueError for the right kind in the wrong shape, size or with unknown keys.
Finiteness is not checked here: NaN and inf are valid inputs of the C API, which answers them
with VSA2_E_NONFINITE (callers that need finite values check that themselves).
"""
from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

__all__ = ["describe", "invalid", "real_array", "real_scalar", "named_values"]


def describe(value: Any, limit: int = 60) -> str:
    """A short repr of `value` for an error message (long arrays are cut)."""
    text = repr(value.tolist() if isinstance(value, np.ndarray) else value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def invalid(name: str, value: Any, must: str, error: type[Exception] = ValueError) -> Exception:
    """The exception `NAME = VALUE is invalid: must be MUST` (returned, for `raise`)."""
    return error(f"{name} = {describe(value)} is invalid: must be {must}")


def _numeric(value: Any, name: str, must: str) -> np.ndarray:
    if isinstance(value, (str, bytes, Mapping)) or value is None:
        raise invalid(name, value, must, TypeError)
    if np.ma.isMaskedArray(value):  # np.asarray would pass on the values hidden under the mask
        raise invalid(name, value, must + ", not a masked array (fill it explicitly: value.filled(...))", TypeError)
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):  # ragged nesting
        raise invalid(name, value, must, ValueError) from None
    if arr.dtype.kind == "c":
        raise invalid(name, value, must + " (real, not complex)", TypeError)
    if arr.dtype.kind == "b":  # True/False are not measurements or parameters
        raise invalid(name, value, must + " (numbers, not bools)", TypeError)
    if arr.dtype.kind not in "iuf":  # strings, objects (None, nested ragged lists, ...)
        raise invalid(name, value, must, TypeError)
    return arr


def real_array(value: Any, shape: Sequence[int] | int, name: str, meaning: str = "") -> np.ndarray:
    """`value` as a float64 array of exactly `shape` (not just its size).

    A scalar where a vector belongs, a nested list of the same size but another shape, a
    string, a complex or non-numeric value raise, naming `name`; `meaning` (e.g. "theta1,
    theta2, q, ...") is added to the message. Returns a new C-contiguous float64 array.
    """
    shp = (shape,) if isinstance(shape, int) else tuple(shape)
    what = f"an array of shape {shp} of real numbers" + (f" ({meaning})" if meaning else "")
    arr = _numeric(value, name, what)
    if arr.shape != shp:
        raise invalid(name, value, f"{what}, got shape {arr.shape}", ValueError)
    return np.array(arr, dtype=np.float64, order="C")


def real_scalar(value: Any, name: str, meaning: str = "") -> float:
    """`value` as a Python float; an array or list (even of one element), a string, a complex
    or non-numeric value raise, naming `name`."""
    what = "a real number" + (f" ({meaning})" if meaning else "")
    arr = _numeric(value, name, what)
    if arr.shape != ():
        raise invalid(name, value, f"{what}, got an array of shape {arr.shape}", ValueError)
    return float(arr)


def named_values(value: Any, names: Sequence[str], name: str) -> list[float]:
    """The values of a parameter set given as a mapping {field: number} with exactly the keys
    `names`, or as a sequence of len(names) numbers in that order. Unknown or missing keys and
    wrong lengths raise ValueError naming `name` and the valid fields."""
    fields = ", ".join(names)
    if isinstance(value, Mapping):
        unknown = [k for k in value if k not in names]
        if unknown:
            raise invalid(f"{name}[{unknown[0]!r}]", value[unknown[0]], f"absent: the fields are {fields}")
        missing = [k for k in names if k not in value]
        if missing:
            raise invalid(name, dict(value), f"a mapping with every field ({fields}); missing {', '.join(missing)}")
        return [real_scalar(value[k], f"{name}[{k!r}]") for k in names]
    return real_array(value, len(names), name, fields).tolist()

