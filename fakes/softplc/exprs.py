"""Expression compilation: blark expression trees -> Python expression code with ST types."""

from __future__ import annotations

import keyword
from typing import TYPE_CHECKING, Any

import blark.transform as tf

from fakes.softplc.declarations import AnyType, DeclItem
from fakes.softplc.errors import PlcLoadError
from fakes.softplc.f32 import round_f32
from fakes.softplc.literals import literal_value
from fakes.softplc.model import (
    ArrayType,
    EnumType,
    OpenArrayType,
    PointerType,
    PouKind,
    PouType,
    ReferenceType,
    SourceLocation,
    StringType,
    StructType,
    VarSection,
)
from fakes.softplc.operators import OperatorMixin
from fakes.softplc.pous import CallableInfo, PouInfo
from fakes.softplc.typesys import (
    BOOL,
    LREAL,
    NOCONST,
    REAL,
    Ex,
    coerce,
    int_bits,
    is_float,
    is_int,
    is_intlike,
    literal_int_type,
    unalias,
    value_range,
)

if TYPE_CHECKING:
    from fakes.softplc.compiler import ProjectCompiler


class LocalVar:
    def __init__(self, pyname: str, item: DeclItem) -> None:
        self.pyname = pyname
        self.item = item


class FnCtx:
    """The function being generated: its locals, owner instance and scratch state."""

    def __init__(
        self, pc: ProjectCompiler, file: str, owner: PouInfo | None, kind: str, name: str
    ) -> None:
        self.pc = pc
        self.file = file
        self.owner = owner  # the FB/PROGRAM whose instance is ``self``
        self.kind = kind  # body | function | method | get | set | action | init
        self.name = name
        self.locals: dict[str, LocalVar] = {}
        self.ret: LocalVar | None = None
        self.tmp = 0
        self.pre: list[str] = []
        self.loops: list[dict[str, Any]] = []
        self.callable: CallableInfo | None = None
        # Aggregate members (struct, array, FB instance) never change identity (assignments
        # copy in place), so a body may hold them in Python locals: alias -> source code.
        self.aliases: dict[str, str] | None = None
        self.counters: dict[int, tuple[str, int, int]] = {}  # id(VarDecl) -> (local, lo, hi)

    def alias(self, code: str, t: Any, stem: str) -> str:
        if self.aliases is None or not _is_stable_aggregate(t):
            return code
        name = "_a_" + stem
        self.aliases.setdefault(name, code)
        return name if self.aliases[name] == code else code

    def new_tmp(self, stem: str = "t") -> str:
        self.tmp += 1
        return f"_{stem}{self.tmp}"


def py_attr(name: str, loc: SourceLocation | None) -> str:
    if keyword.iskeyword(name) or name.startswith("__"):
        raise PlcLoadError(loc, f"the name {name} clashes with the runtime", "rename it")
    return name


class ExprGen(OperatorMixin):
    """Compiles expressions in one function context."""

    def __init__(self, ctx: FnCtx) -> None:
        self.ctx = ctx
        self.pc = ctx.pc

    # -- helpers -------------------------------------------------------------------------------
    def loc(self, node: Any) -> SourceLocation:
        meta = getattr(node, "meta", None)
        line = int(getattr(meta, "line", 0) or 0)
        if line == 0 and self.cur_line:
            line = self.cur_line
        return SourceLocation(self.ctx.file, line)

    cur_line = 0

    def err(self, node: Any, construct: str, hint: str = "") -> PlcLoadError:
        return PlcLoadError(self.loc(node), construct, hint)

    def coerce(self, ex: Ex, t: Any, node: Any, what: str) -> str:
        return coerce(ex, t, self.loc(node), what, self.pc.pous)

    # -- entry ---------------------------------------------------------------------------------
    def expr(self, node: Any) -> Ex:
        ex = self._expr(node)
        if ex.kind not in ("value", "place", "adr"):
            if ex.kind == "prop":
                return self.read_prop(ex, node)
            raise self.err(node, f"{node} is not a value", "")
        if ex.type is None:
            raise self.err(node, f"{node} has no value (a call without a return type)", "")
        return ex

    def _expr(self, node: Any) -> Ex:
        if isinstance(node, tf.Literal):
            return self.literal(node)
        if isinstance(node, tf.ParenthesizedExpression):
            return self._expr(node.expr)
        if isinstance(node, tf.BracketedExpression):
            return self._expr(node.expression)
        if isinstance(node, tf.UnaryOperation):
            return self.unary(node)
        if isinstance(node, tf.BinaryOperation):
            return self.binary(node)
        if isinstance(node, (tf.SimpleVariable, tf.MultiElementVariable)):
            return self.variable(node)
        if isinstance(node, tf.FunctionCall):
            return self.pc.calls.call_expr(self, node)
        if isinstance(node, tf.EnumeratedValue):
            return self.enum_value(node)
        raise self.err(node, f"unsupported expression {type(node).__name__}: {node}", "")

    def literal(self, node: Any) -> Ex:
        v, t, _typed = literal_value(node)
        if isinstance(v, str):
            return Ex(repr(v), t, const=v)
        if t is None:
            if isinstance(v, float):
                return Ex(repr(v), LREAL, lit=True, const=v)
            return Ex(repr(v), literal_int_type(v), lit=True, const=v)
        if is_float(t):
            v = round_f32(v) if t is REAL else float(v)
            return Ex(repr(v), t, const=v)
        if isinstance(v, int) and not isinstance(v, bool):
            rng = value_range(t)
            if rng and not rng[0] <= v <= rng[1]:
                raise self.err(node, f"literal {node} is outside the range of {t.name}", "")
        return Ex(repr(v), t, const=v)

    def enum_value(self, node: Any) -> Ex:
        name = str(node.name)
        if node.type_name is not None:  # E_Mode#Run
            return self.qualified_enum(str(node.type_name), name, node)
        if "." in name:
            q, _, n = name.rpartition(".")
            return self.qualified_enum(q, n, node)
        return self.variable(tf.SimpleVariable(node.name, False))

    def qualified_enum(self, qual: str, member: str, node: Any) -> Ex:
        et = self.pc.types.types.get(qual.lower())
        if not isinstance(et, EnumType):
            raise self.err(node, f"{qual} is not an enumeration", "")
        for k, v in et.values.items():
            if k.lower() == member.lower():
                return Ex(repr(v), et, const=v)
        raise self.err(node, f"{member} is not a value of {et.name}", "")

    # -- variables -----------------------------------------------------------------------------
    def variable(self, node: Any) -> Ex:
        if isinstance(node, tf.SimpleVariable):
            ex = self.name(str(node.name), node)
            if node.dereferenced:
                ex = self.deref(ex, node)
            return ex
        ex = self.name(str(node.name.name), node.name)
        if node.name.dereferenced:
            ex = self.deref(ex, node)
        for el in node.elements:
            if isinstance(el, tf.SubscriptList):
                ex = self.subscript(ex, el, node)
            else:
                ex = self.field(ex, el.field, node)
            if el.dereferenced:
                ex = self.deref(ex, node)
        return ex

    def deref(self, ex: Ex, node: Any) -> Ex:
        if ex.kind == "this":
            return Ex(ex.code, ex.type, kind="value")
        if ex.kind == "super":
            return Ex(ex.code, ex.type, kind="super", extra=ex.extra)
        t = unalias(ex.type)
        if not isinstance(t, PointerType):
            raise self.err(node, f"^ on a non-pointer ({getattr(t, 'name', t)})", "")
        return self.through(ex.code, t.target, ex)

    def through(self, code: str, target: Any, src: Ex) -> Ex:
        """The place a reference/pointer designates."""
        if _is_scalar(target):
            return Ex(
                f"{code}.get()", target, store=f"{code}.set({{}})", kind="place", decl=src.decl
            )
        return Ex(code, target, kind="place", decl=src.decl)

    def auto_deref(self, ex: Ex) -> Ex:
        t = unalias(ex.type)
        if isinstance(t, ReferenceType) and ex.kind in ("place", "value"):
            out = self.through(ex.code, t.target, ex)
            out.extra["ref_holder"] = ex
            return out
        return ex

    def name(self, name: str, node: Any) -> Ex:
        ctx = self.ctx
        key = name.lower()
        lv = ctx.locals.get(key)
        if lv is not None:
            counter = ctx.counters.get(id(lv.item.var))
            if counter is not None:
                return Ex(
                    counter[0],
                    lv.item.var.type,
                    decl=lv.item.var,
                    kind="value",
                    extra={"range": (counter[1], counter[2])},
                )
            return self.auto_deref(self.local_ex(lv))
        if key == "this" and ctx.owner is not None:
            return Ex("self", ctx.owner.model, kind="this")
        if key == "super" and ctx.owner is not None:
            if ctx.owner.base is None:
                raise self.err(node, f"SUPER^ in {ctx.owner.name}, which EXTENDS nothing", "")
            return Ex("self", ctx.owner.base.model, kind="super", extra={"pou": ctx.owner.base})
        inst = ctx.callable.inst_vars.get(key) if ctx.callable is not None else None
        if inst is not None and ctx.callable is not None and ctx.callable.owner is not None:
            return self.auto_deref(self.member_ex("self", inst, ctx.callable.owner, inside=True))
        if ctx.owner is not None:
            found = ctx.owner.find_var(name)
            if found is not None:
                d, holder = found
                return self.auto_deref(self.member_ex("self", d, holder, inside=True))
            prop = ctx.owner.find_prop(name)
            if prop is not None:
                return Ex("self", prop.type, kind="prop", extra={"prop": prop, "obj": "self"})
            m = ctx.owner.find_method(name)
            if m is not None:
                return Ex("self", None, kind="method", extra={"callable": m, "obj": "self"})
            a = ctx.owner.find_action(name)
            if a is not None:
                return Ex("self", None, kind="method", extra={"callable": a, "obj": "self"})
        return self.pc.global_name(self, name, node)

    def local_ex(self, lv: LocalVar) -> Ex:
        var = lv.item.var
        return Ex(
            lv.pyname,
            var.type,
            store=f"{lv.pyname} = {{}}",
            decl=var,
            kind="place",
            extra={"local": True},
        )

    def member_ex(self, obj: str, d: DeclItem, holder: PouInfo, inside: bool) -> Ex:
        var = d.var
        if var.constant and (cv := self.pc.const_of(d)) is not NOCONST:
            ex = Ex(repr(cv), var.type, const=cv, decl=var, kind="value")
            return ex
        base = f"{holder.pyname}_stat" if var.section is VarSection.STAT else obj
        code = f"{base}.{py_attr(var.name, var.source)}"
        counter = self.ctx.counters.get(id(var)) if base == "self" else None
        if counter is not None:
            return Ex(
                counter[0],
                var.type,
                decl=var,
                kind="value",
                extra={"range": (counter[1], counter[2])},
            )
        if base in ("self", f"{holder.pyname}_stat"):
            code = self.ctx.alias(code, var.type, f"{'s_' if base != 'self' else ''}{var.name}")
        return Ex(
            code,
            var.type,
            store=f"{code} = {{}}",
            decl=var,
            kind="place",
            extra={"inside": inside, "holder": holder, "ref": f"_AttrRef({base}, {var.name!r})"},
        )

    def subscript(self, ex: Ex, el: Any, node: Any) -> Ex:
        if ex.kind == "prop":
            ex = self.read_prop(ex, node)
        ex = self.auto_deref(ex)
        t = unalias(ex.type)
        if isinstance(t, PointerType) and not isinstance(unalias(t.target), ArrayType):
            # p[i] = (p + i * SIZEOF(p^))^: the i-th element from where p points
            subs = [self.expr(s) for s in el.subscripts]
            if len(subs) != 1 or not is_intlike(subs[0].type):
                raise self.err(node, "a pointer takes one integer index", "write p[i]")
            unit = self.pointer_unit(t, node)
            moved = Ex(f"_ptr_add({ex.code}, ({subs[0].code}) * {unit}, {unit})", t)
            return self.through(moved.code, t.target, ex)
        if isinstance(t, PointerType):
            raise self.err(node, "indexing a POINTER TO ARRAY", "dereference it first (p^[i])")
        if isinstance(t, OpenArrayType):  # bounds known at run time: the argument carries them
            subs = [self.expr(s) for s in el.subscripts]
            if len(subs) != t.ndims or not all(is_intlike(s.type) for s in subs):
                raise self.err(node, f"{len(subs)} index(es) for {t.name}",
                               f"give {t.ndims} integer index(es)")  # fmt: skip
            at = f"{ex.code}.flat({', '.join(s.code for s in subs)})"
            code = f"{ex.code}.seq[{at}]"
            return _part_of(ex, code, t.element, f"_ItemRef({ex.code}.seq, {at})")
        if not isinstance(t, ArrayType):
            raise self.err(node, f"[] on a non-array ({getattr(t, 'name', t)})", "")
        subs = [self.expr(s) for s in el.subscripts]
        if len(subs) != len(t.dims):
            raise self.err(node, f"{len(subs)} index(es) for a {len(t.dims)}-dimensional array", "")
        for s in subs:
            if not is_intlike(s.type):
                raise self.err(node, f"array index of type {s.type.name}", "use an integer")
        parts: list[str] = []
        stride = 1
        strides = []
        for lo, hi in reversed(t.dims):
            strides.append(stride)
            stride *= hi - lo + 1
        strides.reverse()
        all_const = True
        flat_const = 0
        for s, (lo, hi), st in zip(subs, t.dims, strides, strict=True):
            if s.const is not NOCONST:
                if not lo <= s.const <= hi:
                    raise self.err(node, f"index {s.const} is outside {lo}..{hi}", "")
                flat_const += (s.const - lo) * st
                continue
            all_const = False
            srng = s.extra.get("range") or (value_range(s.type) if s.exact else None)
            if srng is not None and lo <= srng[0] and srng[1] <= hi:
                idx = s.code if lo == 0 else f"({s.code} - {lo})"
            elif srng is not None and lo <= srng[0] and len(t.dims) == 1:
                # cannot be below the lower bound; above the upper one Python's IndexError
                # faults the cycle just as _ix would
                idx = s.code if lo == 0 else f"({s.code} - {lo})"
            else:
                idx = f"_ix({s.code}, {lo}, {hi})"
            parts.append(idx if st == 1 else f"{idx} * {st}")
        if all_const:
            code_idx = str(flat_const)
        else:
            if flat_const:
                parts.append(str(flat_const))
            code_idx = " + ".join(parts)
        return _part_of(ex, f"{ex.code}[{code_idx}]", t.element, f"_ItemRef({ex.code}, {code_idx})")

    def field(self, ex: Ex, fld: Any, node: Any) -> Ex:
        if not isinstance(fld, tf.SimpleVariable):
            return self.bit_access(ex, int(str(fld)), node)
        name = str(fld.name)
        if ex.kind == "ns_gvl":
            return self.pc.gvl_member(self, ex.extra["gvl"], name, node)
        if ex.kind == "ns_enum":
            return self.qualified_enum(ex.extra["enum"].name, name, node)
        if ex.kind == "ns_lib":
            return self.pc.global_name(self, name, node)
        if ex.kind == "prop":
            ex = self.read_prop(ex, node)
        if ex.kind == "super":
            pou: PouInfo = ex.extra["pou"]
            m = pou.find_method(name)
            if m is None:
                raise self.err(node, f"{pou.name} has no method {name}", "")
            return Ex(
                "self", None, kind="method", extra={"callable": m, "obj": "self", "super": pou}
            )
        ex = self.auto_deref(ex)
        t = unalias(ex.type)
        if isinstance(t, StructType):
            m2 = self.pc.struct_member(t, name)
            if m2 is None:
                raise self.err(node, f"{t.name} has no member {name}", "")
            ref = f"_AttrRef({ex.code}, {m2.name!r})"
            return _part_of(ex, f"{ex.code}.{m2.name}", m2.type, ref)
        if isinstance(t, PouType):
            info = self.pc.pous[t.name.lower()]
            found = info.find_var(name)
            if found is not None and t.kind is not PouKind.INTERFACE:
                d, holder = found
                inside = ex.kind == "this" or (
                    self.ctx.owner is not None
                    and self.pc.is_same_or_derived(self.ctx.owner, info)
                    and ex.code == "self"
                )
                if not inside and d.var.section in (VarSection.TEMP,):
                    raise self.err(node, f"{name} is a VAR_TEMP of {t.name}", "")
                out = self.member_ex(ex.code, d, holder, inside)
                out.extra["inside"] = inside
                out.extra["outer_section"] = d.var.section
                out.extra["fbkind"] = t.kind
                return self.auto_deref(out)
            prop = info.find_prop(name)
            if prop is not None:
                return Ex(ex.code, prop.type, kind="prop", extra={"prop": prop, "obj": ex.code})
            m = info.find_method(name) or info.find_action(name)
            if m is not None:
                return Ex(ex.code, None, kind="method", extra={"callable": m, "obj": ex.code})
            raise self.err(node, f"{t.name} has no member {name}", "")
        raise self.err(node, f".{name} on {getattr(t, 'name', t)}", "")

    def bit_access(self, ex: Ex, bit: int, node: Any) -> Ex:
        ex = self.auto_deref(ex)
        if not is_int(ex.type) or bit >= int_bits(ex.type).bits:
            raise self.err(node, f"bit access .{bit} on {getattr(ex.type, 'name', '?')}", "")
        code = f"(({ex.code} >> {bit}) & 1 == 1)"
        store = None
        if ex.store is not None:
            mask = 1 << bit
            et = int_bits(ex.type)
            setv = f"({ex.code} | {mask})"
            clr = f"({ex.code} & ~{mask})"
            if et.kind.value == "signed":
                from fakes.softplc.typesys import wrap_code

                setv = wrap_code(setv, et)
            store = ex.store.replace("{}", f"({setv} if {{}} else {clr})")
        return Ex(code, BOOL, store=store, decl=ex.decl, kind="place", extra=ex.extra)

    def read_prop(self, ex: Ex, node: Any) -> Ex:
        prop = ex.extra["prop"]
        if prop.getter is None:
            raise self.err(node, f"property {prop.name} has no Get accessor", "")
        obj = ex.extra["obj"]
        code = f"{obj}.{prop.getter.pyname}()"
        store = f"{obj}.{prop.setter.pyname}({{}})" if prop.setter is not None else None
        return Ex(code, prop.type, store=store, kind="place", extra={"prop": prop, "rvalue": True})


def _is_stable_aggregate(t: Any) -> bool:
    t = unalias(t)
    if isinstance(t, (StructType, ArrayType)):
        return True
    return isinstance(t, PouType) and t.kind in (PouKind.FUNCTION_BLOCK, PouKind.PROGRAM)


def _is_scalar(t: Any) -> bool:
    t = unalias(t)
    if isinstance(t, (StructType, ArrayType)):
        return False
    return not (isinstance(t, PouType))


__all__ = ["AnyType", "ExprGen", "FnCtx", "LocalVar", "StringType"]


def _part_of(whole: Ex, code: str, t: Any, ref: str) -> Ex:
    """An element or member of a place: assignable, and inside/rvalue as its whole is."""
    return Ex(
        code,
        t,
        store=f"{code} = {{}}",
        decl=whole.decl,
        kind="place",
        extra={
            "inside": whole.extra.get("inside", True),
            "rvalue": whole.extra.get("rvalue", False),
            "ref": ref,
        },
    )
