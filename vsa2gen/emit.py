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
from typing import Callable

import casadi as ca

_OP = {v: k[3:].lower() for k, v in vars(ca).items() if k.startswith("OP_") and isinstance(v, int)}


@dataclass(frozen=True)
class Op:
    """One printed operation.

    arity: operands. form: the C expression, operands {0} and {1}, literals {one} and {zero}; None
    for a math function, printed PREFIX_NAME(args), which the template maps to the libm function
    `name` in double precision and `name`f in single (`libm_name`). cost: "arith" (add, sub, mul,
    neg), "div", "compare", "logic", "select", "basic" (a math function that is a few
    instructions: fabs, fmin, ...), "transcendental" (a libm call a firmware engineer counts).
    """

    arity: int
    form: str | None
    cost: str


def _fn(arity: int, cost: str = "transcendental") -> Op:
    return Op(arity, None, cost)


# Every operation the printer emits, by printed name (the name op counts use). The math functions
# come in the order of the template's precision macros.
OPS: dict[str, Op] = {
    "add": Op(2, "{0} + {1}", "arith"), "sub": Op(2, "{0} - {1}", "arith"), "mul": Op(2, "{0} * {1}", "arith"),
    "div": Op(2, "{0} / {1}", "div"), "neg": Op(1, "-{0}", "arith"),
    "lt": Op(2, "{0} < {1}", "compare"), "le": Op(2, "{0} <= {1}", "compare"),
    "eq": Op(2, "{0} == {1}", "compare"), "ne": Op(2, "{0} != {1}", "compare"),
    "and": Op(2, "{0} && {1}", "logic"), "or": Op(2, "{0} || {1}", "logic"), "not": Op(1, "!{0}", "logic"),
    "sign": Op(1, "({0} > {zero} ? {one} : ({0} < {zero} ? -{one} : {zero}))", "select"),
    "if_else_zero": Op(2, "({0} ? {1} : {zero})", "select"),
    "sin": _fn(1), "cos": _fn(1), "tan": _fn(1), "asin": _fn(1), "acos": _fn(1), "atan": _fn(1),
    "atan2": _fn(2), "exp": _fn(1), "log": _fn(1), "sqrt": _fn(1), "pow": _fn(2),
    "fabs": _fn(1, "basic"), "fmin": _fn(2, "basic"), "fmax": _fn(2, "basic"), "floor": _fn(1, "basic"),
    "ceil": _fn(1, "basic"), "sinh": _fn(1), "cosh": _fn(1), "tanh": _fn(1), "copysign": _fn(2, "basic"),
    "fmod": _fn(2), "expm1": _fn(1), "log1p": _fn(1), "hypot": _fn(2),
}
# CasADi operations printed as another one: casadi op -> (printed op, operands from CasADi's a).
REWRITES: dict[str, tuple[str, Callable[[list[str], "CodegenConfig"], list[str]]]] = {
    "sq": ("mul", lambda a, c: [a[0], a[0]]),
    "twice": ("add", lambda a, c: [a[0], a[0]]),
    "inv": ("div", lambda a, c: [c.literal(1.0), a[0]]),
    "constpow": ("pow", lambda a, c: [a[0], a[1]]),
}
# Instructions that move values without printing an operation.
_STRUCTURAL = ("input", "output", "const", "assign")

# Math functions: emitted as PREFIX_NAME(args); the template maps them to libm per precision.
MATH_FUNCTIONS = tuple(n for n, op in OPS.items() if op.form is None)
# The ones a firmware engineer counts as transcendental calls (fabs, fmin... are single instructions).
TRANSCENDENTAL = frozenset(n for n, op in OPS.items() if op.cost == "transcendental")


def libm_name(op: str, precision: str) -> str:
    """The libm function math operation `op` calls in precision "f64" or "f32" (the float build
    calls only these f-suffixed ones)."""
    if op not in MATH_FUNCTIONS:
        raise ValueError(f"operation {op!r} is not a math function: one of {', '.join(MATH_FUNCTIONS)}")
    return op + ("f" if precision == "f32" else "")


@dataclass(frozen=True)
class StructInput:
    """Read the kernel input `name` from the fields of a C struct instead of an array.

    The kernel then takes `const ctype *name` and element i is `name->fields[i]`, so callers
    pass their parameter struct directly, without packing it into an array on every call.
    """

    name: str
    ctype: str
    fields: tuple[str, ...]


@dataclass(frozen=True)
class CodegenConfig:
    """How emitted code names things and which rewrites it applies.

    prefix (required) is prepended to every symbol and macro: the caller's C library names them,
    not the printer (the library's is linknames.LIBRARY, which its templates spell; the reference
    plant's spring prints with LIBRARY + "_plant"); share_reciprocals turns repeated divisions
    by one value into a reciprocal and multiplications; pair_sincos evaluates sin and cos of
    one argument with one PREFIX_SINCOS(x), a PREFIX_sincos_pair {s, c} (the template defines
    both); fuse_multiply_add prints a product that only one sum or difference reads as one
    PREFIX_FMA(a, b, c) = a * b + c (vsa2.h defines it: C99 fma where the FPU fuses, else the
    product and the sum, bit for bit the unfused statements); struct_inputs name inputs read
    from struct fields; temp_prefix and recip_prefix name the SSA temporaries (t0, t1, ...) and
    the shared reciprocals (r0, ...).
    """

    prefix: str
    share_reciprocals: bool = True
    pair_sincos: bool = True
    fuse_multiply_add: bool = True
    struct_inputs: tuple[StructInput, ...] = ()
    temp_prefix: str = "t"
    recip_prefix: str = "r"

    def struct_input(self, name: str) -> StructInput | None:
        return next((s for s in self.struct_inputs if s.name == name), None)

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
    ctype: str | None = None  # struct type of a StructInput, else an array of reals


@dataclass
class EmittedKernel:
    """C body of one kernel plus its signature and operation counts."""

    name: str
    arguments: list[Argument]
    body: list[str]
    op_counts: dict[str, int] = field(default_factory=dict)
    unused_inputs: list[str] = field(default_factory=list)
    unread_elements: list[str] = field(default_factory=list)  # input elements the code never reads
    math_calls: set[str] = field(default_factory=set)  # PREFIX_NAME macros the body calls ("sincos", "sin", ...)
    stored: dict[str, str] = field(default_factory=dict)  # output element ("margin[0]") -> the operand it gets
    sqrt_operands: list[str] = field(default_factory=list)  # the operand of each square root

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


@dataclass
class _Stmt:
    """One SSA statement: `target = op(args)`, or an output store when op == "store".

    op == "sincos" defines two values: target = sin(args[0]) and target2 = cos(args[0]).
    """

    target: str
    op: str
    args: list[str]
    target2: str | None = None

    @property
    def defines(self) -> tuple[str, ...]:
        return (self.target,) if self.target2 is None else (self.target, self.target2)


def _lower(f: ca.Function, config: CodegenConfig) -> tuple[list[_Stmt], set[tuple[int, int]]]:
    """CasADi instruction list -> SSA statements; also returns the (input, element) pairs read."""
    ins = [f.name_in(i) for i in range(f.n_in())]
    outs = [f.name_out(i) for i in range(f.n_out())]
    slot: dict[int, str] = {}  # work slot -> operand it holds now (SSA name, input element or literal)
    stmts: list[_Stmt] = []
    used: set[tuple[int, int]] = set()
    unsupported: set[str] = set()
    n_defs = 0

    def define(out: int, op: str, *operands: str) -> None:
        nonlocal n_defs
        name = f"{config.temp_prefix}{n_defs}"
        n_defs += 1
        stmts.append(_Stmt(name, op, list(operands)))
        slot[out] = name

    for k in range(f.n_instructions()):
        op = _OP.get(f.instruction_id(k), str(f.instruction_id(k)))
        i_in = list(f.instruction_input(k))
        i_out = list(f.instruction_output(k))
        if op not in _STRUCTURAL and op not in REWRITES and op not in OPS:
            unsupported.add(op)  # reported together, after the walk
            slot.update((o, "?") for o in i_out)
            continue
        a = [slot[i] for i in i_in] if op not in ("input", "const") else []
        if op == "input":
            si = config.struct_input(ins[i_in[0]])
            slot[i_out[0]] = f"{si.name}->{si.fields[i_in[1]]}" if si else f"{ins[i_in[0]]}[{i_in[1]}]"
            used.add((i_in[0], i_in[1]))
        elif op == "output":
            stmts.append(_Stmt(f"{outs[i_out[0]]}[{i_out[1]}]", "store", [a[0]]))
        elif op == "const":
            slot[i_out[0]] = config.literal(f.instruction_constant(k))
        elif op == "assign":
            slot[i_out[0]] = a[0]
        elif op in REWRITES:
            printed, operands = REWRITES[op]
            define(i_out[0], printed, *operands(a, config))
        else:
            define(i_out[0], op, *a[:OPS[op].arity])
    if unsupported:
        raise NotImplementedError(f"{f.name()}: CasADi operation(s) {', '.join(sorted(unsupported))} have no C form "
                                  "(vsa2gen.emit.OPS)")

    stored = {st.target for st in stmts if st.op == "store"}
    for o in range(f.n_out()):  # outputs CasADi never writes are structural zeros: write them
        for nz in range(f.nnz_out(o)):
            if f"{outs[o]}[{nz}]" not in stored:
                stmts.append(_Stmt(f"{outs[o]}[{nz}]", "store", [config.literal(0.0)]))
    return stmts, used


def _share_reciprocals(stmts: list[_Stmt], config: CodegenConfig) -> list[_Stmt]:
    """Replace repeated divisions by one divisor with one reciprocal and multiplications.

    Differentiating asin and 1/M leaves dozens of divisions by the same few values; a
    Cortex-M4F divides in 14 cycles and multiplies in 1. A divisor x + x (CasADi's `twice`)
    shares the reciprocal of x, halved. Costs at most two extra roundings per division.
    Literal divisors (x / 2) are left alone: compilers already turn those into multiplies.
    """
    lit = f"{config.macro}_R("
    defs = {st.target: st for st in stmts if st.op != "store"}

    def base(d: str) -> tuple[str, bool]:  # (value whose reciprocal serves d, halve it?)
        st = defs.get(d)
        if st is not None and st.op == "add" and st.args[0] == st.args[1]:
            return st.args[0], True
        return d, False

    uses = collections.Counter(base(st.args[1])[0] for st in stmts if st.op == "div" and lit not in st.args[1])
    shared = {d for d, n in uses.items() if n >= 2}
    out: list[_Stmt] = []
    recip: dict[tuple[str, bool], str] = {}
    for st in stmts:
        b, half = base(st.args[1]) if st.op == "div" else (None, False)
        if b in shared:
            if (b, False) not in recip:
                recip[(b, False)] = f"{config.recip_prefix}{len(recip)}"
                out.append(_Stmt(recip[(b, False)], "div", [config.literal(1.0), b]))
            if half and (b, True) not in recip:
                recip[(b, True)] = f"{config.recip_prefix}{len(recip)}"
                out.append(_Stmt(recip[(b, True)], "mul", [recip[(b, False)], config.literal(0.5)]))
            r = recip[(b, half)]
            if st.args[0] == config.literal(1.0):
                st = _Stmt(st.target, "assign", [r])
            else:
                st = _Stmt(st.target, "mul", [st.args[0], r])
        out.append(st)
    return out


def _pair_sincos(stmts: list[_Stmt]) -> list[_Stmt]:
    """sin(a) and cos(a) of one argument become one sincos(a) at the first of the two.

    The two share their argument reduction and polynomial (or one libm sincos): the kernels
    take sin and cos of each half deflection and of q.
    """
    first: dict[tuple[str, str], int] = {}
    for i, st in enumerate(stmts):
        if st.op in ("sin", "cos"):
            first.setdefault((st.op, st.args[0]), i)
    out: list[_Stmt] = []
    for i, st in enumerate(stmts):
        if st.op in ("sin", "cos"):
            other = first.get(("cos" if st.op == "sin" else "sin", st.args[0]))
            if other is not None:
                if other < i:
                    continue  # merged into the earlier one
                sin_t, cos_t = (st.target, stmts[other].target) if st.op == "sin" else (stmts[other].target, st.target)
                st = _Stmt(sin_t, "sincos", [st.args[0]], cos_t)
        out.append(st)
    return out


# Calls into libm (or the template's float versions): caller-saved registers die across them.
_CALLS = frozenset(("sincos",)) | TRANSCENDENTAL - {"sqrt"}


def _calls_first(stmts: list[_Stmt]) -> list[_Stmt]:
    """The math calls and what they depend on first, then the rest, each in the original order.

    CasADi's order interleaves the calls with the arithmetic, so every value live across a
    call is spilled (all floating-point registers are caller-saved on x86-64, half on ARM);
    hoisted, only the few call results live across the later calls.
    """
    defs = {t: st for st in stmts for t in st.defines}
    cone: set[int] = set()
    for st in stmts:
        if st.op in _CALLS:
            todo = [st]
            while todo:
                cur = todo.pop()
                if id(cur) in cone:
                    continue
                cone.add(id(cur))
                todo.extend(defs[a] for a in cur.args if a in defs)
    return [st for st in stmts if id(st) in cone] + [st for st in stmts if id(st) not in cone]


def _negated(operand: str) -> str:
    """-operand as C: a negative literal (-PREFIX_R(x)) loses its sign, anything else gains one
    (operands are names, input elements, struct fields and literals: no operator to bracket)."""
    return operand[2:-1] if operand.startswith("(-") and operand.endswith(")") else f"-{operand}"


def _fuse_multiply_add(stmts: list[_Stmt]) -> list[_Stmt]:
    """A product read by nothing but one add or sub becomes part of it: p = a * b, then p + c or
    c + p is fma(a, b, c), p - c is fma(a, b, -c), c - p is fma(-a, b, c) (a sum of a product
    and a negation, exact in IEEE arithmetic, so the unfused form of the macro gives the same
    bits as the two statements). With both operands such products, the first one fuses."""
    reads = collections.Counter(a for st in stmts for a in st.args)
    products = {st.target: st for st in stmts if st.op == "mul" and reads[st.target] == 1}
    fused: set[str] = set()
    out: list[_Stmt] = []
    for st in stmts:
        if st.op in ("add", "sub"):
            x, y = st.args
            if x in products:
                a, b = products[x].args
                st = _Stmt(st.target, "fma", [a, b, y if st.op == "add" else _negated(y)])
                fused.add(x)
            elif y in products:
                a, b = products[y].args
                st = _Stmt(st.target, "fma", [a if st.op == "add" else _negated(a), b, x])
                fused.add(y)
        out.append(st)
    return [st for st in out if st.target not in fused]


def _drop_dead(stmts: list[_Stmt]) -> list[_Stmt]:
    """Remove definitions nothing reads (a divisor x + x once its division became a multiply)."""
    live: set[str] = set()
    kept: list[_Stmt] = []
    for st in reversed(stmts):
        if st.op == "store" or any(t in live for t in st.defines):
            kept.append(st)
            live.update(st.args)
    return kept[::-1]


def _c_expr(st: _Stmt, config: CodegenConfig) -> str:
    if st.op in ("assign", "store"):
        return st.args[0]
    if st.op == "fma":
        return f"{config.macro}_FMA({', '.join(st.args)})"
    form = OPS[st.op].form
    if form is None:
        return f"{config.macro}_{st.op.upper()}({', '.join(st.args)})"
    return form.format(*st.args, one=config.literal(1.0), zero=config.literal(0.0))


def emit_function(f: ca.Function, config: CodegenConfig) -> EmittedKernel:
    """Print the straight-line C body of SX Function f.

    Inputs are `const real name[size]`, outputs `real name[size]`, named after the Function's
    input and output names. Every operation becomes `const real tN = ...;` (SSA), constants are
    inlined as literals; repeated divisors become one reciprocal `rN` (see _share_reciprocals), a
    product only a sum reads one `PREFIX_FMA` (see _fuse_multiply_add).
    Operation counts are those of the printed code.
    """
    if not f.is_a("SXFunction"):
        raise TypeError(f"{f.name()}: only SX Functions can be emitted, got {f.class_name()}")
    _check_dense(f)
    ins = [f.name_in(i) for i in range(f.n_in())]
    args = []
    for i, n in enumerate(ins):
        si = config.struct_input(n)
        if si and len(si.fields) != f.nnz_in(i):
            raise ValueError(f"{f.name()}: input {n!r} has {f.nnz_in(i)} elements, struct {si.ctype} {len(si.fields)}")
        args.append(Argument(n, f.nnz_in(i), False, si.ctype if si else None))
    args += [Argument(f.name_out(i), f.nnz_out(i), True) for i in range(f.n_out())]
    stmts, used = _lower(f, config)
    if config.share_reciprocals:
        stmts = _drop_dead(_share_reciprocals(stmts, config))
    if config.pair_sincos:
        stmts = _pair_sincos(stmts)
    if config.fuse_multiply_add:
        stmts = _fuse_multiply_add(stmts)
    stmts = _calls_first(stmts)
    body, counts, calls, stored, sqrt_operands = [], collections.Counter(), set(), {}, []
    for st in stmts:
        if st.op == "store":
            body.append(f"{st.target} = {_c_expr(st, config)};")
            stored[st.target] = st.args[0]
            continue
        if st.op == "sqrt":
            sqrt_operands.append(st.args[0])
        if st.op == "sincos":
            pair = f"sc_{st.target}"
            body.append(f"const {config.prefix}_sincos_pair {pair} = {config.macro}_SINCOS({st.args[0]});")
            body.append(f"const {config.real} {st.target} = {pair}.s;")
            body.append(f"const {config.real} {st.target2} = {pair}.c;")
            counts["sin"] += 1
            counts["cos"] += 1
            calls.add("sincos")
            continue
        if st.op in MATH_FUNCTIONS:
            calls.add(st.op)
        body.append(f"const {config.real} {st.target} = {_c_expr(st, config)};")
        if st.op != "assign":
            counts[st.op] += 1
    unused = [n for i, n in enumerate(ins) if not any(u[0] == i for u in used)]
    unread = [f"{n}[{j}]" for i, n in enumerate(ins) for j in range(f.nnz_in(i)) if (i, j) not in used]
    return EmittedKernel(f.name(), args, body, dict(counts), unused, unread, calls, stored, sqrt_operands)
