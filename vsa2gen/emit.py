"""Float-clean C printer for CasADi SX Functions.

Walks a Function's instruction list (n_instructions, instruction_id/input/output/constant) and
prints one `const` SSA statement per operation. It knows nothing about VSAs. Precision is left
to the C preprocessor: the real type is `<prefix>_real`, literals go through `<PREFIX>_R(x)`
(which appends `f` in single precision) and math calls through `<PREFIX>_SIN(x)` etc., which the
template maps to sin or sinf. So one emitted source compiles to either precision and the float
build calls only f-suffixed libm functions.
"""
from __future__ import annotations

import collections
from dataclasses import dataclass, field

import casadi as ca

_OP = {v: k[3:].lower() for k, v in vars(ca).items() if k.startswith("OP_") and isinstance(v, int)}

# Binary operators printed inline, with their C spelling.
_INFIX = {"add": "+", "sub": "-", "mul": "*", "div": "/", "lt": "<", "le": "<=", "eq": "==", "ne": "!=",
          "and": "&&", "or": "||"}
# Math functions: emitted as PREFIX_NAME(args); the template maps them to libm per precision.
MATH_FUNCTIONS = ("sin", "cos", "tan", "asin", "acos", "atan", "atan2", "exp", "log", "sqrt", "pow",
                  "fabs", "fmin", "fmax", "floor", "ceil", "sinh", "cosh", "tanh", "copysign", "fmod",
                  "expm1", "log1p", "hypot")
# The ones a firmware engineer counts as transcendental calls (fabs, fmin... are single instructions).
TRANSCENDENTAL = frozenset(("sin", "cos", "tan", "asin", "acos", "atan", "atan2", "exp", "log", "sqrt", "pow",
                            "sinh", "cosh", "tanh", "expm1", "log1p", "hypot", "fmod"))
_UNARY_FN = {"sin", "cos", "tan", "asin", "acos", "atan", "exp", "log", "sqrt", "fabs", "floor", "ceil",
             "sinh", "cosh", "tanh", "expm1", "log1p"}
_BINARY_FN = {"atan2", "pow", "fmin", "fmax", "copysign", "fmod", "hypot"}
_ALIASES = {"constpow": "pow"}


@dataclass(frozen=True)
class CodegenConfig:
    """How emitted code names things. prefix is prepended to every symbol and macro."""

    prefix: str = "vsa2"

    @property
    def real(self) -> str:
        return f"{self.prefix}_real"

    @property
    def macro(self) -> str:
        return self.prefix.upper()

    def literal(self, value: float) -> str:
        """A real literal that is exact in double and f-suffixed in single precision."""
        if value != value or value in (float("inf"), float("-inf")):
            raise ValueError(f"non-finite constant {value!r} in an expression graph")
        text = repr(float(value))
        neg = text.startswith("-")
        lit = f"{self.macro}_R({text.lstrip('-')})"
        return f"(-{lit})" if neg else lit


@dataclass(frozen=True)
class Argument:
    name: str
    size: int
    is_output: bool


@dataclass
class EmittedKernel:
    """C body of one kernel plus its signature and operation counts."""

    name: str
    arguments: list[Argument]
    body: list[str]
    op_counts: dict[str, int] = field(default_factory=dict)
    unused_inputs: list[str] = field(default_factory=list)

    @property
    def n_ops(self) -> int:
        return sum(self.op_counts.values())

    @property
    def transcendental_calls(self) -> int:
        return sum(n for op, n in self.op_counts.items() if op in TRANSCENDENTAL)

    def op_summary(self) -> str:
        parts = ", ".join(f"{op} {n}" for op, n in sorted(self.op_counts.items(), key=lambda kv: (-kv[1], kv[0])))
        return f"{self.n_ops} operations ({parts}); {self.transcendental_calls} transcendental calls"


def _check_dense(f: ca.Function) -> None:
    for i in range(f.n_in()):
        if not f.sparsity_in(i).is_dense():
            raise ValueError(f"{f.name()}: input {f.name_in(i)!r} must be dense")
    for i in range(f.n_out()):
        if not f.sparsity_out(i).is_dense():
            raise ValueError(f"{f.name()}: output {f.name_out(i)!r} must be dense (use casadi.densify)")


def emit_function(f: ca.Function, config: CodegenConfig = CodegenConfig()) -> EmittedKernel:
    """Print the straight-line C body of SX Function f.

    Inputs are `const real name[size]`, outputs `real name[size]`, named after the Function's
    input and output names. Every operation becomes `const real tN = ...;` (SSA), constants are
    inlined as literals.
    """
    if not f.is_a("SXFunction"):
        raise TypeError(f"{f.name()}: only SX Functions can be emitted, got {f.class_name()}")
    _check_dense(f)
    ins = [f.name_in(i) for i in range(f.n_in())]
    outs = [f.name_out(i) for i in range(f.n_out())]
    args = [Argument(n, f.nnz_in(i), False) for i, n in enumerate(ins)]
    args += [Argument(n, f.nnz_out(i), True) for i, n in enumerate(outs)]

    m = config.macro
    slot: dict[int, str] = {}  # work slot -> C expression currently held (SSA names or literals)
    body: list[str] = []
    counts: collections.Counter[str] = collections.Counter()
    n_tmp = 0
    written: set[tuple[int, int]] = set()
    used: set[int] = set()

    def define(out: int, expr: str, op: str) -> None:
        nonlocal n_tmp
        name = f"t{n_tmp}"
        n_tmp += 1
        body.append(f"const {config.real} {name} = {expr};")
        slot[out] = name
        counts[op] += 1

    for k in range(f.n_instructions()):
        op = _OP.get(f.instruction_id(k), str(f.instruction_id(k)))
        i_in = list(f.instruction_input(k))
        i_out = list(f.instruction_output(k))
        a = [slot[i] for i in i_in] if op not in ("input", "const") else []
        if op == "input":
            slot[i_out[0]] = f"{ins[i_in[0]]}[{i_in[1]}]"
            used.add(i_in[0])
        elif op == "output":
            body.append(f"{outs[i_out[0]]}[{i_out[1]}] = {slot[i_in[0]]};")
            written.add((i_out[0], i_out[1]))
        elif op == "const":
            slot[i_out[0]] = config.literal(f.instruction_constant(k))
        elif op == "assign":
            slot[i_out[0]] = a[0]
        elif op in _INFIX:
            define(i_out[0], f"{a[0]} {_INFIX[op]} {a[1]}", op)
        elif op == "neg":
            define(i_out[0], f"-{a[0]}", op)
        elif op == "sq":
            define(i_out[0], f"{a[0]} * {a[0]}", "mul")
        elif op == "twice":
            define(i_out[0], f"{a[0]} + {a[0]}", "add")
        elif op == "inv":
            define(i_out[0], f"{config.literal(1.0)} / {a[0]}", "div")
        elif op == "not":
            define(i_out[0], f"!{a[0]}", op)
        elif op == "sign":
            define(i_out[0], f"({a[0]} > 0 ? {config.literal(1.0)} : ({a[0]} < 0 ? {config.literal(-1.0)} : "
                   f"{config.literal(0.0)}))", op)
        elif op == "if_else_zero":
            define(i_out[0], f"({a[0]} ? {a[1]} : {config.literal(0.0)})", op)
        elif _ALIASES.get(op, op) in _UNARY_FN | _BINARY_FN:
            fn = _ALIASES.get(op, op)
            nargs = 1 if fn in _UNARY_FN else 2
            define(i_out[0], f"{m}_{fn.upper()}({', '.join(a[:nargs])})", fn)
        else:
            raise NotImplementedError(f"{f.name()}: CasADi operation {op!r} has no C printer")

    for o in range(f.n_out()):  # outputs CasADi never writes are structural zeros: write them
        for nz in range(f.nnz_out(o)):
            if (o, nz) not in written:
                body.append(f"{outs[o]}[{nz}] = {config.literal(0.0)};")
    unused = [n for i, n in enumerate(ins) if i not in used]
    return EmittedKernel(f.name(), args, body, dict(counts), unused)
