"""Python-side validation: Params, presets, library marshalling; errors name the parameter
and its valid range."""
from __future__ import annotations

import ast
import inspect
import math
from dataclasses import fields
from pathlib import Path

import pytest

from vsa2gen import compiled, params
from vsa2gen.params import ALL_PARAMS, Params

RANGES = {"r_over_l": "> 1", "k1": "> 0", "k2": "> 0", "B": "> 0", "D": ">= 0", "M": "> 0", "Dq": ">= 0",
          "mgd": "any finite value"}
BAD = {"r_over_l": (1.0, 0.5, -2.0), "k1": (0.0, -1.0), "k2": (0.0, -1.0), "B": (0.0, -7.3), "M": (0.0, -0.1),
       "D": (-1e-12, -1.0), "Dq": (-1e-300, -100.0), "mgd": ()}


def test_every_c_field_has_a_documented_range() -> None:
    assert tuple(s.name for s in ALL_PARAMS) == tuple(RANGES)  # the C struct's order
    assert {s.name: s.range_text() for s in ALL_PARAMS} == RANGES


@pytest.mark.parametrize("name", list(RANGES))
def test_invalid_values_name_parameter_and_range(name: str) -> None:
    for bad in (*BAD[name], math.nan, math.inf, -math.inf):
        with pytest.raises(ValueError) as e:
            Params(**{name: bad})
        msg = str(e.value)
        assert msg.startswith(f"parameter {name}=") and f"must be {RANGES[name]}" in msg, msg


@pytest.mark.parametrize("name, value", [("D", 0.0), ("Dq", 0.0), ("mgd", -1e6), ("r_over_l", 1.0000001),
                                         ("k1", 1e-300), ("k2", 1e-300), ("M", 1e300)])
def test_boundary_values_are_accepted(name: str, value: float) -> None:
    assert getattr(Params(**{name: value}), name) == value


def test_replace_validates_and_phi_max() -> None:
    with pytest.raises(ValueError, match="parameter k1=-1"):
        params.PAPER.replace(k=-1)
    with pytest.raises(ValueError, match="parameter k2=-1"):
        params.PAPER.replace(k2=-1)
    assert params.PAPER.replace(r_over_l=2.0).phi_max == pytest.approx(2 * math.asin(0.5))
    assert params.PAPER.phi_max == pytest.approx(1.2164911578204192, rel=1e-15)


def test_preset_lookup() -> None:
    assert params.preset("paper") is params.PAPER
    with pytest.raises(KeyError, match="valid: paper"):
        params.preset("papr")


def test_library_marshalling_errors(lib64) -> None:
    with pytest.raises(ValueError, match=r"p = \[1.75, 500.0\] is invalid: must be an array of shape \(8,\)"):
        lib64.outputs([1.75, 500.0], [0.5, -0.5, 0, 0, 0, 0])
    with pytest.raises(ValueError, match=r"x = .* is invalid: must be an array of shape \(6,\).*got shape \(5,\)"):
        lib64.outputs(params.PAPER, [0.5, -0.5, 0, 0, 0])
    with pytest.raises(ValueError, match="precision 'f16' is invalid: must be one of f64, f32"):
        compiled.build(compiled.vsa2_spec(), "f16")
    with pytest.raises(compiled.Vsa2Error, match="vsa2_outputs returned VSA2_E_RANGE") as e:
        lib64.outputs(params.PAPER, [1.3, -0.5, 0, 0, 0, 0])
    assert e.value.code == -2


def test_k_sets_both_springs() -> None:
    """Params(k=...) is the paper's even-spring form: k1 = k2 = k; with k1 or k2 it is ambiguous."""
    p = Params(k=321.0)
    assert (p.k1, p.k2) == (321.0, 321.0) and "k" not in p.as_dict()
    assert params.PAPER.replace(k=250.0).as_tuple()[1:3] == (250.0, 250.0)
    assert (params.PAPER.k1, params.PAPER.k2) == (500.0, 500.0)
    for bad in ({"k": 1.0, "k1": 2.0}, {"k": 1.0, "k2": 2.0}):
        with pytest.raises(TypeError, match="give either k or"):
            Params(**bad)
        with pytest.raises(TypeError, match="give either k or"):
            params.PAPER.replace(**bad)


def _declared_params() -> ast.ClassDef:
    """The class Params that type checkers see (params.py, under `if TYPE_CHECKING:`)."""
    tree = ast.parse(Path(params.__file__).read_text())
    for node in tree.body:
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            for cls in node.body:
                if isinstance(cls, ast.ClassDef) and cls.name == "Params":
                    return cls
    raise AssertionError("params.py declares no Params under TYPE_CHECKING")


def test_declared_params_match_the_spec_table() -> None:
    """The fields type checkers see are the ones built at run time from ALL_PARAMS: names, order,
    float annotations and the specs' defaults; then units; the __init__ declared with the same
    parameters and defaults, plus the keyword k."""
    cls = _declared_params()
    declared = [(n.target.id, ast.unparse(n.annotation), n.value) for n in cls.body if isinstance(n, ast.AnnAssign)]
    runtime = [(f.name, f.type if isinstance(f.type, str) else f.type.__name__, f.default) for f in fields(Params)]
    assert [(n, a) for n, a, _ in declared] == [(n, a) for n, a, _ in runtime]
    assert [s.name for s in ALL_PARAMS] + ["units"] == [n for n, _, _ in declared]
    defaults = [ast.literal_eval(v) for _, _, v in declared[:-1]]
    assert defaults == [s.default for s in ALL_PARAMS]
    assert ast.unparse(declared[-1][2]) == "field(default=DEFAULT_UNITS, compare=False)"
    init = next(n for n in cls.body if isinstance(n, ast.FunctionDef) and n.name == "__init__")
    args = [a.arg for a in init.args.args[1:]]
    assert args == [s.name for s in ALL_PARAMS] + ["units"]
    assert [ast.literal_eval(d) for d in init.args.defaults[:-1]] == [s.default for s in ALL_PARAMS]
    assert [a.arg for a in init.args.kwonlyargs] == ["k"]
    assert list(inspect.signature(Params).parameters) == args  # the run-time __init__ (k is caught by its wrapper)
