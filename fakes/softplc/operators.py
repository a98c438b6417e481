"""Operators of ST expressions: arithmetic, comparison, logic, with IEC/TwinCAT typing rules."""

from __future__ import annotations

import re
from keyword import kwlist
from typing import TYPE_CHECKING, Any, cast

from fakes.softplc.f32 import round_f32
from fakes.softplc.model import ELEMENTARY, EnumType, PointerType, PouKind, PouType, ReferenceType
from fakes.softplc.typesys import (
    BOOL,
    LREAL,
    NOCONST,
    REAL,
    Ex,
    int_bits,
    is_bool,
    is_float,
    is_int,
    is_intlike,
    is_num,
    is_string,
    is_time,
    literal_int_type,
    result_int_type,
    unalias,
    value_range,
    wrap_code,
    wrap_value,
)

if TYPE_CHECKING:
    from fakes.softplc.compiler import ProjectCompiler
    from fakes.softplc.errors import PlcLoadError
    from fakes.softplc.exprs import ExprGen, FnCtx


# a name, attribute chain or constant subscript: cheap and side-effect free to evaluate twice
_SIMPLE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*|\[\d+\])*")
_NUMBER = re.compile(r"-?\d+\.?\d*(?:e[-+]?\d+)?")
_CALL = re.compile(r"([A-Za-z_][A-Za-z0-9_.]*)\s*\(")
# runtime helpers that only compute a value from their arguments (no state, no fault)
_PURE_CALLS = frozenset({"abs", "float", "min", "max", "_f32", "_msqrt", "_fdiv"} | set(kwlist))


def pure(code: str) -> bool:
    """Whether generated code calls nothing that could change state: evaluating it before or
    after other pure code gives the same values (only reads, arithmetic, pure helpers)."""
    return all(m.group(1) in _PURE_CALLS for m in _CALL.finditer(code))


def once(ctx: FnCtx, code: str, reuse: bool) -> tuple[str, str]:
    """(first use, later uses) of a value needed twice in one expression: the code itself for a
    name, attribute chain or number when ``reuse`` allows evaluating it again, else a temporary
    bound with ``:=`` at the first use (generated code is always inside a function)."""
    if _NUMBER.fullmatch(code) or (reuse and _SIMPLE.fullmatch(code)):
        return code, code
    tmp = ctx.new_tmp("v")
    return f"({tmp} := {code})", tmp


class OperatorMixin:
    """Unary and binary operators; mixed into ``ExprGen``."""

    if TYPE_CHECKING:
        ctx: FnCtx
        pc: ProjectCompiler

        def expr(self, node: Any) -> Ex: ...

        def err(self, node: Any, construct: str, hint: str = "") -> PlcLoadError: ...

    def unary(self, node: Any) -> Ex:
        op = str(node.op).upper()
        a = self.expr(node.expr)
        if op == "-":
            if not (is_num(a.type) or is_time(a.type)):
                raise self.err(node, f"unary minus on {a.type.name}", "")
            if a.const is not NOCONST:
                return Ex(repr(-a.const), a.type, lit=a.lit, const=-a.const)
            if is_int(a.type):
                return self._reg_wrap(f"(-{a.code})", a.type)
            return Ex(f"(-{a.code})", a.type, exact=is_float(a.type) and a.exact)
        if op == "+":
            return a
        if op == "NOT":
            if is_bool(a.type):
                if a.const is not NOCONST:
                    return Ex(repr(not a.const), BOOL, const=not a.const)
                return Ex(f"(not {a.code})", BOOL)
            if is_int(a.type):
                et = int_bits(a.type)
                if et.kind.value == "signed":
                    return Ex(f"(~{a.code})", a.type)
                return Ex(f"({a.code} ^ {(1 << et.bits) - 1:#x})", a.type)
            raise self.err(node, f"NOT on {a.type.name}", "")
        raise self.err(node, f"unary operator {op}", "")

    def binary(self, node: Any) -> Ex:
        op = str(node.op).upper()
        if op == ":=":
            raise self.err(node, "assignment inside an expression", "")
        if op in ("AND_THEN", "OR_ELSE"):
            return self.short_circuit(op, node)
        a = self.expr(node.left)
        b = self.expr(node.right)
        if a.const is not NOCONST and b.const is not NOCONST and a.kind != "adr":
            folded = self._fold(op, a, b, node)
            if folded is not None:
                return folded
        if op in ("AND", "OR", "XOR", "AND_THEN", "OR_ELSE"):
            return self.logic(op, a, b, node)
        if op in ("=", "<>", "<", ">", "<=", ">="):
            return self.compare(op, a, b, node)
        if op in ("+", "-", "*", "/", "MOD", "**"):
            return self.arith(op, a, b, node)
        raise self.err(node, f"operator {op}", "")

    def _fold(self, op: str, a: Ex, b: Ex, node: Any) -> Ex | None:
        from fakes.softplc.declarations import _binop

        if isinstance(a.const, str) or isinstance(b.const, str):
            return None
        try:
            if (
                is_bool(a.type)
                and is_bool(b.type)
                and op in ("AND", "OR", "XOR", "AND_THEN", "OR_ELSE", "=", "<>")
            ):
                v = {
                    "AND": a.const and b.const,
                    "AND_THEN": a.const and b.const,
                    "OR": a.const or b.const,
                    "OR_ELSE": a.const or b.const,
                    "XOR": a.const != b.const,
                    "=": a.const == b.const,
                    "<>": a.const != b.const,
                }[op]
                return Ex(repr(v), BOOL, const=v)
            if op == "**":
                return None
            if not (is_num(a.type) and is_num(b.type)):
                return None
            if op == "/" and b.const == 0:
                return None
            if (is_float(a.type) or is_float(b.type)) and op == "/":
                v = a.const / b.const
            else:
                v = _binop(op, a.const, b.const)
        except Exception:
            return None
        if isinstance(v, bool):
            return Ex(repr(v), BOOL, const=v)
        if isinstance(v, float) or is_float(a.type) or is_float(b.type):
            t = LREAL if (unalias(a.type) is LREAL or unalias(b.type) is LREAL) else REAL
            if a.lit and b.lit:
                return Ex(repr(float(v)), LREAL, lit=True, const=float(v))
            if a.lit:
                t = unalias(b.type)
            elif b.lit:
                t = unalias(a.type)
            return Ex(repr(float(v)), t, const=float(v))
        if a.lit and b.lit:
            return Ex(repr(v), literal_int_type(v), lit=True, const=v)
        t = result_int_type(a, b)
        rng = value_range(t)
        if rng and not rng[0] <= v <= rng[1]:
            v = wrap_value(v, t)
        return Ex(repr(v), t, const=v)

    def short_circuit(self, op: str, node: Any) -> Ex:
        """AND_THEN / OR_ELSE: the right side runs only when the left does not decide."""
        a = self.expr(node.left)
        saved = self.ctx.pre
        self.ctx.pre = []
        try:
            b = self.expr(node.right)
            right_pre = self.ctx.pre
        finally:
            self.ctx.pre = saved
        if not (is_bool(a.type) and is_bool(b.type)):
            raise self.err(node, f"{op} needs BOOL operands", "")
        if not right_pre:
            return Ex(f"({a.code} {'and' if op == 'AND_THEN' else 'or'} {b.code})", BOOL)
        tmp = self.ctx.new_tmp("sc")
        self.ctx.pre.append(f"{tmp} = {a.code}")
        self.ctx.pre.append(f"if {'' if op == 'AND_THEN' else 'not '}{tmp}:")
        self.ctx.pre.extend("\t" + p for p in right_pre)
        self.ctx.pre.append(f"\t{tmp} = {b.code}")
        return Ex(tmp, BOOL)

    def logic(self, op: str, a: Ex, b: Ex, node: Any) -> Ex:
        if is_bool(a.type) and is_bool(b.type):
            if op == "AND_THEN":
                return Ex(f"({a.code} and {b.code})", BOOL)
            if op == "OR_ELSE":
                return Ex(f"({a.code} or {b.code})", BOOL)
            pyop = {"AND": "&", "OR": "|", "XOR": "!="}[op]
            return Ex(f"({a.code} {pyop} {b.code})", BOOL)
        if is_int(a.type) and is_int(b.type) and op in ("AND", "OR", "XOR"):
            t = result_int_type(a, b)
            pyop = {"AND": "&", "OR": "|", "XOR": "^"}[op]
            ka, kb = int_bits(a.type).kind, int_bits(b.type).kind
            exact = a.exact and b.exact and (ka == kb or op == "AND")
            return Ex(f"({a.code} {pyop} {b.code})", t, exact=exact)
        raise self.err(
            node, f"{op} on {a.type.name} and {b.type.name}", "both BOOL or both integers"
        )

    def compare(self, op: str, a: Ex, b: Ex, node: Any) -> Ex:
        pyop = {"=": "==", "<>": "!="}.get(op, op)
        ok = (
            (is_num(a.type) and is_num(b.type))
            or (is_intlike(a.type) and is_intlike(b.type))
            or (is_bool(a.type) and is_bool(b.type))
            or (is_string(a.type) and is_string(b.type))
            or (is_time(a.type) and unalias(a.type) is unalias(b.type))
        )
        if isinstance(unalias(a.type), EnumType) and isinstance(unalias(b.type), EnumType):
            ok = unalias(a.type) is unalias(b.type)
        ptrish = (PointerType, ReferenceType)
        if op in ("=", "<>") and (
            isinstance(unalias(a.type), ptrish) or _is_itf(a.type) or a.kind == "adr"
        ):
            if b.const is not NOCONST and b.const == 0:
                return Ex(f"({a.code} {'is' if op == '=' else 'is not'} None)", BOOL)
            return Ex(f"({a.code} {'is' if op == '=' else 'is not'} {b.code})", BOOL)
        if not ok:
            raise self.err(node, f"comparison of {a.type.name} with {b.type.name}", "")
        ta, tb = unalias(a.type), unalias(b.type)
        ca = _f32_literal(a, tb) if b.type is REAL else a.code
        cb = _f32_literal(b, ta) if a.type is REAL else b.code
        return Ex(f"({ca} {pyop} {cb})", BOOL)

    def arith(self, op: str, a: Ex, b: Ex, node: Any) -> Ex:
        ta, tb = unalias(a.type), unalias(b.type)
        if isinstance(ta, PointerType) or isinstance(tb, PointerType):
            return self.pointer_arith(op, a, b, node)
        if is_time(ta) or is_time(tb):
            return self.time_arith(op, a, b, node)
        if not (is_num(ta) and is_num(tb)):
            if is_intlike(ta) and is_intlike(tb):
                pass
            else:
                raise self.err(
                    node, f"arithmetic {op} on {ta.name} and {tb.name}", "use numeric operands"
                )
        if op == "**":
            return Ex(f"_expt({a.code}, {b.code})", LREAL, exact=False)
        if is_float(ta) or is_float(tb):
            if a.lit and is_float(tb):
                t = tb
            elif b.lit and is_float(ta):
                t = ta
            else:
                t = LREAL if (ta is LREAL or tb is LREAL or (a.lit and b.lit)) else REAL
                if not is_float(ta) and not a.lit:
                    t = tb if is_float(tb) else LREAL
                if not is_float(tb) and not b.lit:
                    t = ta if is_float(ta) else LREAL
            if op == "MOD":
                raise self.err(node, "MOD on REAL/LREAL", "use FMOD-like math or integers")
            ca, cb = _f32_literal(a, t), _f32_literal(b, t)
            if op == "/":
                if b.const is not NOCONST and b.const != 0:
                    code = f"({ca} / {cb})"
                else:
                    if _SIMPLE.fullmatch(cb):
                        code = f"({ca} / {cb} if {cb} else _fdiv({ca}, {cb}))"
                    elif pure(ca) and pure(cb):  # evaluated in either order, same values
                        first, tb = once(self.ctx, cb, False)
                        code = f"({ca} / {tb} if {first} else _fdiv({ca}, {tb}))"
                    else:
                        code = f"_fdiv({ca}, {cb})"
            else:
                code = f"({ca} {op} {cb})"
            if t is REAL:  # single precision: every operation rounds, as the FPU's SSE path does
                return Ex(f"_f32{code}" if code.startswith("(") else f"_f32({code})", t)
            return Ex(code, t, exact=False)
        t = result_int_type(a, b)
        if op == "/":
            if b.const is not NOCONST and b.const > 0 and _nonneg(a):
                return Ex(f"({a.code} // {b.code})", t, exact=a.exact)
            return self._reg_wrap(f"_idiv({a.code}, {b.code})", t)
        if op == "MOD":
            if b.const is not NOCONST and b.const > 0 and _nonneg(a):
                return Ex(f"({a.code} % {b.code})", t, exact=a.exact)
            return Ex(f"_imod({a.code}, {b.code})", t, exact=False)
        return self._reg_wrap(f"({a.code} {op} {b.code})", t)

    def _reg_wrap(self, code: str, t: Any) -> Ex:
        """32- and 64-bit integer operations wrap at their width in the CPU register, so an
        intermediate result (compared, passed on) is wrapped too; narrower types are computed
        in 32 bits, which cannot overflow for one operation and so is exact."""
        if int_bits(t).size >= 4:
            return Ex(wrap_code(code, t), t)
        return Ex(code, t, exact=False)

    def pointer_unit(self, t: PointerType, node: Any) -> int:
        """The size of what the pointer steps over: the array element it points into."""
        from fakes.softplc.model import ArrayType

        target = unalias(t.target)
        while isinstance(target, ArrayType):
            target = unalias(target.element)
        return int(self.pc.size_of(target, node, cast("ExprGen", self)))

    def pointer_arith(self, op: str, a: Ex, b: Ex, node: Any) -> Ex:
        """TwinCAT's address arithmetic: pointer +/- bytes, pointer - pointer (bytes)."""
        ta, tb = unalias(a.type), unalias(b.type)
        if isinstance(ta, PointerType) and isinstance(tb, PointerType) and op == "-":
            unit = self.pointer_unit(ta, node)
            udint = ELEMENTARY["UDINT"]
            return Ex(wrap_code(f"_ptr_diff({a.code}, {b.code}, {unit})", udint), udint)
        if isinstance(ta, PointerType) and is_intlike(tb) and op in ("+", "-"):
            sign = "" if op == "+" else "-"
            return Ex(f"_ptr_add({a.code}, {sign}({b.code}), {self.pointer_unit(ta, node)})", ta)
        if isinstance(tb, PointerType) and is_intlike(ta) and op == "+":
            return Ex(f"_ptr_add({b.code}, {a.code}, {self.pointer_unit(tb, node)})", tb)
        raise self.err(node, f"arithmetic {op} on {ta.name} and {tb.name}",
                       "pointers take + and - of byte offsets, and - of a pointer")  # fmt: skip

    def time_arith(self, op: str, a: Ex, b: Ex, node: Any) -> Ex:
        ta, tb = unalias(a.type), unalias(b.type)
        if op in ("+", "-") and is_time(ta) and ta is tb:
            return self._reg_wrap(f"({a.code} {op} {b.code})", ta)
        if op in ("*", "/") and is_time(ta) and is_num(tb):
            if is_float(tb):
                code = f"_round_half_away({a.code} {op} {b.code})"
            elif op == "/":
                code = f"_idiv({a.code}, {b.code})"
            else:
                code = f"({a.code} * {b.code})"
            return Ex(code, ta, exact=False)
        if op == "*" and is_num(ta) and is_time(tb):
            return self.time_arith(op, b, a, node)
        raise self.err(node, f"{ta.name} {op} {tb.name}", "TIME +/- TIME, TIME * or / a number")


def _f32_literal(e: Ex, t: Any) -> str:
    """An untyped literal in a REAL operation is a REAL constant."""
    if t is REAL and e.lit and isinstance(e.const, (int, float)):
        return repr(round_f32(float(e.const)))
    return e.code


def _nonneg(a: Ex) -> bool:
    rng = value_range(a.type)
    return a.exact and rng is not None and rng[0] >= 0


def _is_itf(t: Any) -> bool:
    t = unalias(t)
    return isinstance(t, PouType) and t.kind is PouKind.INTERFACE
