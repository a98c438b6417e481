"""Generation of the project's Python module: classes for STRUCTs, FBs, PROGRAMs and GVLs, and
functions for FUNCTIONs, METHODs, property accessors and actions."""

from __future__ import annotations

from typing import Any

import blark.transform as tf

from fakes.softplc.declarations import DeclItem, FbInitArgs
from fakes.softplc.errors import PlcLoadError
from fakes.softplc.exprs import ExprGen, FnCtx, LocalVar, py_attr
from fakes.softplc.model import (
    ArrayType,
    ElementaryType,
    EnumType,
    PouKind,
    SourceLocation,
    StringType,
    StructType,
    VarSection,
)
from fakes.softplc.pous import CallableInfo, PouInfo
from fakes.softplc.scan import scan_body
from fakes.softplc.stmts import Line, StmtGen
from fakes.softplc.typesys import Ex, coerce, is_aggregate, is_fb, unalias


class Emitter:
    def __init__(self) -> None:
        self.lines: list[str] = []
        self.locs: list[SourceLocation | None] = []
        # per generated STRUCT/FB class: its base class and its own variables, from which the
        # native backend declares typed attributes (native.py)
        self.classes: dict[str, tuple[str | None, list[DeclItem]]] = {}

    def emit(self, depth: int, text: str, loc: SourceLocation | None = None) -> None:
        self.lines.append("    " * depth + text)
        self.locs.append(loc)

    def emit_lines(self, base: int, lines: list[Line], file: str) -> None:
        for depth, text, line in lines:
            self.emit(base + depth, text, SourceLocation(file, line))

    @property
    def source(self) -> str:
        return "\n".join(self.lines) + "\n"


# ---- initial values ------------------------------------------------------------------------------
def default_code(pc: Any, t: Any) -> str:
    t = unalias(t)
    if isinstance(t, ElementaryType):
        if t.name == "BOOL":
            return "False"
        return "0.0" if t.kind.value == "float" else "0"
    if isinstance(t, StringType):
        return "''"
    if isinstance(t, EnumType):
        init = t.attributes.get("__init")
        if init is not None:
            for k, v in t.values.items():
                if k.lower() == init.lower():
                    return repr(v)
        # CODESYS/TwinCAT: the first member, unless some member is 0 (then 0)
        values = list(t.values.values())
        if not values or 0 in values:
            return "0"
        return repr(values[0])
    if isinstance(t, StructType):
        return f"S_{t.name}()"
    if isinstance(t, ArrayType):
        elem = default_code(pc, t.element)
        if is_aggregate(t.element):
            return f"[{elem} for _ in range({t.count})]"
        return f"[{elem}] * {t.count}"
    if is_fb(t):
        return f"C_{t.name}()"
    return "None"  # references, pointers, interfaces


def _flatten(
    pc: Any, init: Any, g: ExprGen, loc: SourceLocation | None, keep_lists: bool
) -> list[tuple[Any, int]]:
    """(initial value node, repeat count) per element; nested brackets are flattened unless the
    elements are arrays themselves (ARRAY OF ARRAY takes one bracketed list per element)."""
    out: list[tuple[Any, int]] = []
    for el in init.elements:
        count = 1
        if el.count is not None:
            count = pc.types.const_int(el.count, loc)
        elem = el.element
        if isinstance(elem, tf.ArrayInitialization) and not (keep_lists and elem.brackets):
            sub = _flatten(pc, elem, g, loc, keep_lists)
            out.extend(sub * count if count > 1 else sub)
        else:
            out.append((elem, count))
    return out


def fb_init_args(pc: Any, g: ExprGen, info: Any, args: FbInitArgs, loc: Any) -> list[str]:
    """The extra FB_init arguments of a declaration, in parameter order, as code."""
    fb_init = info.find_method("FB_init")
    extra = list(fb_init.inputs[2:]) if fb_init is not None else []
    if not extra:
        raise PlcLoadError(loc, f"initialisation arguments for {info.name}, whose FB_init takes "
                           "none beyond bInitRetains and bInCopyCode",
                           "declare the parameters in FB_init's VAR_INPUT")  # fmt: skip
    given: dict[str, Any] = {}
    for i, p in enumerate(args.params):
        name = str(p.name.name) if getattr(p, "name", None) is not None else None
        if name is None:
            if i >= len(extra):
                raise PlcLoadError(loc, f"{len(args.params)} arguments for {info.name}'s FB_init",
                                   f"it takes {len(extra)}")  # fmt: skip
            name = extra[i].var.name
        given[name.lower()] = p.value
    codes = []
    for d in extra:
        node = given.pop(d.var.name.lower(), None)
        codes.append(init_code(pc, g, d.var.type, node, loc) if node is not None
                     else default_code(pc, d.var.type))  # fmt: skip
    if given:
        raise PlcLoadError(loc, f"{info.name}'s FB_init has no parameter {next(iter(given))}", "")
    return codes


def init_code(pc: Any, g: ExprGen, t: Any, node: Any, loc: SourceLocation | None) -> str:
    tt = unalias(t)
    if node is None:
        return default_code(pc, t)
    if isinstance(node, FbInitArgs):
        if not is_fb(tt):
            raise PlcLoadError(loc, f"initialisation arguments for {getattr(tt, 'name', tt)}",
                               "only function blocks take them (for FB_init)")  # fmt: skip
        info = pc.pous[tt.name.lower()]
        return f"C_{tt.name}({', '.join(fb_init_args(pc, g, info, node, loc))})"
    if isinstance(tt, ArrayType):
        if not isinstance(node, tf.ArrayInitialization):
            raise PlcLoadError(loc, f"initial value {node} for an array", "use [a, b, n(c)]")
        elems = _flatten(pc, node, g, loc, isinstance(unalias(tt.element), ArrayType))
        total = sum(c for _, c in elems)
        if total > tt.count:
            raise PlcLoadError(loc, f"{total} initial values for {tt.count} array elements", "")
        parts: list[str] = []
        for elem, count in elems:
            code = init_code(pc, g, tt.element, elem, loc)
            if is_aggregate(tt.element):
                parts.append(f"*[{code} for _ in range({count})]" if count > 1 else code)
            else:
                parts.append(f"*[{code}] * {count}" if count > 1 else code)
        rest = tt.count - total
        body = f"[{', '.join(parts)}]"
        if rest:
            body += f" + {default_code(pc, ArrayType(tt.element, [(1, rest)]))}"
        return body
    if isinstance(tt, StructType) or is_fb(tt):
        pairs = _struct_pairs(node)
        if pairs is None:
            raise PlcLoadError(loc, f"initial value {node} for {tt.name}", "use (member := value)")
        codes = []
        for name, value in pairs:
            if isinstance(tt, StructType):
                m = pc.struct_member(tt, name)
                if m is None:
                    raise PlcLoadError(loc, f"{tt.name} has no member {name}", "")
                mname, mtype = m.name, m.type
            else:
                found = pc.pous[tt.name.lower()].find_var(name)
                if found is None:
                    raise PlcLoadError(loc, f"{tt.name} has no variable {name}", "")
                mname, mtype = found[0].var.name, found[0].var.type
            codes.append(f"({mname!r}, {init_code(pc, g, mtype, value, loc)})")
        return f"_init_obj({default_code(pc, tt)}, ({', '.join(codes)},))"
    ex = g.expr(node)
    return coerce(ex, t, loc or SourceLocation(g.ctx.file, 0), "initial value", pc.pous)


def _split_nested(value: Any) -> tuple[Any, list[Any]]:
    """blark reads ``(a := (b := 1), c := 2, d := 3)`` as a := [(b := 1), [c := 2, d := 3]]
    (and ``(a := 1, b := 2, c := 3)`` as a := [[1, [b := 2, c := 3]]], nested variously): the
    value, and the ``name := value`` pairs that really belong to the enclosing structure."""
    if not (isinstance(value, tf.ArrayInitialization) and not value.brackets):
        return value, []
    leaves: list[Any] = []

    def flatten(node: Any) -> bool:
        for el in node.elements:
            if el.count is not None:
                return False
            e = el.element
            if isinstance(e, tf.ArrayInitialization) and not e.brackets:
                if not flatten(e):
                    return False
            else:
                leaves.append(e)
        return True

    if not flatten(value) or len(leaves) < 2:
        return value, []

    def is_pair(e: Any) -> bool:
        return isinstance(e, tf.BinaryOperation) and str(e.op) == ":="

    first, rest = leaves[0], leaves[1:]
    if is_pair(first) or not all(is_pair(e) for e in rest):
        return value, []
    return first, rest


def _struct_pairs(node: Any) -> list[tuple[str, Any]] | None:
    if (
        isinstance(node, tf.ArrayInitialization)
        and not getattr(node, "brackets", True)
        and len(node.elements) == 1
        and node.elements[0].count is None
    ):  # blark reads a nested (a := 1, b := 2) as an unbracketed list around the structure
        return _struct_pairs(node.elements[0].element)
    if isinstance(node, tf.StructureInitialization):
        out = []
        for el in node.elements:
            if el.name is None:
                return None
            value, siblings = _split_nested(el.value)
            out.append((str(el.name), value))
            for extra in siblings:
                pairs = _struct_pairs(tf.ParenthesizedExpression(extra))
                if pairs is None:
                    return None
                out.extend(pairs)
        return out
    if isinstance(node, tf.ParenthesizedExpression):
        e = node.expr
        if (
            isinstance(e, tf.BinaryOperation)
            and str(e.op) == ":="
            and isinstance(e.left, tf.SimpleVariable)
        ):
            return [(str(e.left.name), e.right)]
    return None


# ---- returns -------------------------------------------------------------------------------------
def return_stmt(ctx: FnCtx) -> str:
    ci = ctx.callable
    if ci is None or ctx.kind in ("body", "action", "set"):
        return "return"
    ret = ctx.ret.pyname if ctx.ret is not None else "None"
    if ci.returns_tuple:
        parts = [ret] + [ctx.locals[d.var.name.lower()].pyname for d in ci.outputs + ci.in_outs]
        return f"return ({', '.join(parts)},)"
    return f"return {ret}"


# ---- generation ----------------------------------------------------------------------------------
class ModuleGen:
    def __init__(self, pc: Any) -> None:
        self.pc = pc
        self.em = Emitter()
        self.make: list[tuple[str, SourceLocation | None]] = []
        self.current: SourceLocation | None = None  # the POU being generated, for error messages

    def generate(self) -> Emitter:
        pc = self.pc
        for st, u, _decls in pc.struct_units.values():
            self.gen_struct(st, u.file)
        for info in self._ordered_fbs():
            self.gen_fb(info)
        for info in pc.pous.values():
            if info.kind is PouKind.FUNCTION:
                assert info.func is not None
                self.gen_callable(info.func, None)
        for gi in pc.gvls.values():
            self.gen_gvl(gi)
        em = self.em
        em.emit(0, "def _make():")
        names = [gi.pyname for gi in pc.gvls.values()] + [
            f"P_{p.name}" for p in pc.pous.values() if p.kind is PouKind.PROGRAM
        ]
        if names:
            em.emit(1, f"global {', '.join(names)}")
        for text, loc in self.make:
            em.emit(1, text, loc)
        for gi in pc.gvls.values():
            em.emit(1, f"{gi.pyname} = {gi.pyname}_cls()")
        for p in pc.pous.values():
            if p.kind is PouKind.PROGRAM:
                em.emit(1, f"P_{p.name} = {p.pyname}()")
        em.emit(1, "return None")
        # a cold start: fresh objects whose values the runtime copies into the live ones
        em.emit(0, "def _fresh():")
        for text, loc in self.make:
            em.emit(1, text, loc)
        em.emit(1, "return {")
        for gi in pc.gvls.values():
            em.emit(2, f"{gi.name!r}: {gi.pyname}_cls(),")
        for p in pc.pous.values():
            if p.kind is PouKind.PROGRAM:
                em.emit(2, f"{p.name!r}: {p.pyname}(),")
        em.emit(1, "}")
        return em

    def _ordered_fbs(self) -> list[PouInfo]:
        out: list[PouInfo] = []
        seen: set[str] = set()

        def visit(p: PouInfo) -> None:
            if p.name in seen:
                return
            if p.base is not None:
                visit(p.base)
            seen.add(p.name)
            out.append(p)

        for p in self.pc.pous.values():
            if p.kind in (PouKind.FUNCTION_BLOCK, PouKind.PROGRAM):
                visit(p)
        return out

    def _init_ctx(self, file: str, owner: PouInfo | None) -> ExprGen:
        return ExprGen(FnCtx(self.pc, file, owner, "init", "__init__"))

    def _slots(self, items: list[DeclItem]) -> list[str]:
        return [
            py_attr(d.var.name, d.var.source)
            for d in items
            if d.var.section not in (VarSection.TEMP, VarSection.STAT)
        ]

    def _set_lines(self, depth: int, items: list[DeclItem]) -> None:
        em = self.em
        any_line = False
        for d in items:
            if d.var.section in (VarSection.TEMP, VarSection.STAT):
                continue
            n = d.var.name
            t = unalias(d.var.type)
            if d.var.section is VarSection.IN_OUT:
                em.emit(depth, f"self.{n} = o.{n}")  # the binding, not the bound value
            elif isinstance(t, ArrayType):
                et = unalias(t.element)
                if isinstance(et, (ArrayType, StructType)) or is_fb(et):
                    em.emit(depth, f"_deep_set(self.{n}, o.{n})")
                else:  # scalar elements: a slice copy (the same length: the same type)
                    em.emit(depth, f"self.{n}[:] = o.{n}")
            elif isinstance(t, StructType) or is_fb(t):
                em.emit(depth, f"self.{n}._set(o.{n})")
            else:
                em.emit(depth, f"self.{n} = o.{n}")
            any_line = True
        if not any_line:
            em.emit(depth, "pass")

    def gen_struct(self, st: StructType, file: str) -> None:
        if st.is_union:
            self.gen_union(st, file)
            return
        em = self.em
        items = self.pc.struct_members_all(st)
        g = self._init_ctx(file, None)
        em.emit(0, f"class S_{st.name}:")
        em.emit(1, f"__slots__ = {tuple(self._slots(items))!r}")
        # a STRUCT's class holds all its members; the base named only tells what extends what
        em.classes[f"S_{st.name}"] = (f"S_{st.extends}" if st.extends else None, items)
        em.emit(1, "def __init__(self):")
        for d in items:
            g.cur_line = d.var.source.line if d.var.source else 0
            code = init_code(self.pc, g, d.var.type, d.init_node, d.var.source)
            em.emit(2, f"self.{d.var.name} = {code}", d.var.source)
        if not items:
            em.emit(2, "pass")
        em.emit(1, "def _set(self, o):")
        self._set_lines(2, items)
        em.emit(0, "")

    def gen_union(self, st: StructType, file: str) -> None:
        """A UNION: one bytearray the members read and write in place (see unions.py)."""
        from fakes.softplc.image_codec import scalar_plan
        from fakes.softplc.layout import Layouts

        pc, em = self.pc, self.em
        if pc.layouts is None:
            pc.layouts = Layouts(pc.model)
        items = pc.struct_members_all(st)
        size = int(pc.layouts.size_align(st)[0])
        g = self._init_ctx(file, None)
        em.emit(0, f"class S_{st.name}:", st.location)
        em.emit(1, "__slots__ = ('_b',)")
        for d in items:
            t = unalias(d.var.type)
            elem = unalias(t.element) if isinstance(t, ArrayType) else t
            plan = scalar_plan(elem)
            if plan is None or plan.decode is None:
                raise PlcLoadError(
                    d.var.source,
                    f"UNION {st.name}: member {d.var.name} of type {getattr(t, 'name', t)}",
                    "UNION members here are elementary types, STRINGs and arrays of them",
                )
            base = unalias(elem.base) if isinstance(elem, EnumType) else elem
            if isinstance(base, StringType):
                plan_code = f"_union_plan('STRING', {base.length}, {base.wide})"
            else:
                plan_code = f"_union_plan({base.name!r})"
            if isinstance(t, ArrayType):
                stride = int(pc.layouts.size_align(t.element)[0])
                em.emit(1, f"{d.var.name} = _UnionArray(0, {plan_code}, {t.count}, {stride})")
            else:
                em.emit(1, f"{d.var.name} = _UnionScalar(0, {plan_code})")
        em.emit(1, "def __init__(self):")
        em.emit(2, f"self._b = bytearray({size})")
        for d in items:  # initial values in declaration order: the last one written wins
            if d.init_node is None:
                continue
            g.cur_line = d.var.source.line if d.var.source else 0
            code = init_code(self.pc, g, d.var.type, d.init_node, d.var.source)
            em.emit(2, f"self.{d.var.name} = {code}", d.var.source)
        em.emit(1, "def _set(self, o):")
        em.emit(2, "self._b[:] = o._b")
        em.emit(0, "")

    def gen_fb(self, info: PouInfo) -> None:
        self.current = info.loc
        em = self.em
        base = info.base.pyname if info.base is not None else "_FbBase"
        em.emit(0, f"class {info.pyname}({base}):", info.loc)
        em.emit(1, f"__slots__ = {tuple(self._slots(info.items))!r}")
        em.classes[info.pyname] = (info.base.pyname if info.base is not None else None, info.items)
        fb_init = info.methods.get("fb_init")
        n_extra = len(fb_init.inputs) - 2 if fb_init is not None else 0
        params = [f"_a{i}" for i in range(n_extra)]
        em.emit(1, f"def __init__(self{''.join(f', {p}=None' for p in params)}):")
        if info.base is not None:
            em.emit(2, f"{info.base.pyname}.__init__(self)")
        g = self._init_ctx(info.file, info)
        for d in info.items:
            if d.var.section in (VarSection.TEMP, VarSection.STAT):
                continue
            g.cur_line = d.var.source.line if d.var.source else 0
            if d.var.section is VarSection.IN_OUT:
                code = "None"  # bound by every call, unset (0) before the first one
            else:
                code = init_code(self.pc, g, d.var.type, d.init_node, d.var.source)
            em.emit(2, f"self.{d.var.name} = {code}", d.var.source)
        if fb_init is not None:
            # TwinCAT calls every level's FB_init implicitly once the instance is initialised,
            # with the declaration's arguments (fb : FB_X(a, b)) after the two flags
            if len(fb_init.inputs) < 2 or fb_init.in_outs:
                raise PlcLoadError(fb_init.loc, f"FB_init of {info.name} without bInitRetains "
                                   "and bInCopyCode, or with VAR_IN_OUT",
                                   "declare FB_init as TwinCAT documents it")  # fmt: skip
            for p, d in zip(params, fb_init.inputs[2:], strict=True):
                em.emit(2, f"if {p} is None:")
                em.emit(3, f"{p} = {default_code(self.pc, d.var.type)}")
            args = "".join(f", {p}" for p in params)
            em.emit(2, f"{info.pyname}.{fb_init.pyname}(self, False, False{args})", fb_init.loc)
        em.emit(2, "return None")
        em.emit(1, "def _set(self, o):")
        if info.base is not None:
            em.emit(2, f"{info.base.pyname}._set(self, o)")
        self._set_lines(2, info.items)
        # the body
        em.emit(1, "def _body(self):", info.loc)
        if info.impl is not None:
            args = "_rt, self" if info.impl_ctx else "self"
            self.pc.extra_names[f"_impl_{info.name}"] = info.impl
            em.emit(2, f"_impl_{info.name}({args})")
        else:
            body_ci = CallableInfo(
                info.name,
                info.file,
                info.loc,
                [d for d in info.items if d.var.section is VarSection.TEMP],
                info.body,
                None,
                pyname="_body",
                owner=info,
                kind="body",
            )
            self.gen_body(body_ci, info, 2)
        for ci in info.methods.values():
            self.gen_callable(ci, info, depth=1)
        for prop in info.props.values():
            if prop.getter is not None:
                self.gen_callable(prop.getter, info, depth=1)
            if prop.setter is not None:
                self.gen_callable(prop.setter, info, depth=1)
        for ci in info.actions.values():
            em.emit(1, f"def {ci.pyname}(self):", ci.loc)
            self.gen_body(ci, info, 2)
        em.emit(0, "")
        stat = [d for d in info.items if d.var.section is VarSection.STAT]
        if stat:
            em.emit(0, f"{info.pyname}_stat = _Stat()")
            for d in stat:
                code = init_code(self.pc, g, d.var.type, d.init_node, d.var.source)
                self.make.append((f"{info.pyname}_stat.{d.var.name} = {code}", d.var.source))

    def gen_gvl(self, gi: Any) -> None:
        em = self.em
        items = [d for d in gi.items]
        em.emit(0, f"class {gi.pyname}_cls:")
        em.emit(1, f"__slots__ = {tuple(self._slots(items))!r}")
        em.emit(1, "def __init__(self):")
        g = self._init_ctx(gi.file, None)
        for d in items:
            g.cur_line = d.var.source.line if d.var.source else 0
            code = init_code(self.pc, g, d.var.type, d.init_node, d.var.source)
            em.emit(2, f"self.{d.var.name} = {code}", d.var.source)
        em.emit(2, "return None")
        em.emit(1, "def _set(self, o):")
        self._set_lines(2, items)
        em.emit(0, f"{gi.pyname} = None")
        em.emit(0, "")

    def gen_callable(self, ci: CallableInfo, owner: PouInfo | None, depth: int = 0) -> None:
        self.current = ci.loc
        em = self.em
        params = [f"l_{d.var.name}" for d in ci.inputs + ci.in_outs]
        if ci.kind == "set":
            params = [f"l_{ci.name}"]
        if owner is not None:
            params.insert(0, "self")
        em.emit(depth, f"def {ci.pyname}({', '.join(params)}):", ci.loc)
        if ci.impl is not None:
            self.pc.extra_names[f"_impl_{ci.pyname}"] = ci.impl
            args = [p for p in params]
            if ci.impl_ctx:
                args.insert(0, "_rt")
            call = f"_impl_{ci.pyname}({', '.join(args)})"
            if ci.ret_type is not None and not ci.returns_tuple:
                g = self._init_ctx(ci.file, owner)
                from fakes.softplc.declarations import AnyType

                if isinstance(ci.ret_type, AnyType):
                    em.emit(depth + 1, f"return {call}")
                else:
                    em.emit(depth + 1, "_v = " + call)
                    code = (
                        coerce(
                            Ex("_v", ci.ret_type, exact=False),
                            ci.ret_type,
                            ci.loc,
                            "library result",
                            self.pc.pous,
                        )
                        if _wrappable(ci.ret_type)
                        else "_v"
                    )
                    del g
                    em.emit(depth + 1, f"return {code}")
            else:
                em.emit(depth + 1, f"return {call}")
            return
        self.gen_body(ci, owner, depth + 1)

    def gen_body(self, ci: CallableInfo, owner: PouInfo | None, depth: int) -> None:
        pc = self.pc
        ctx = FnCtx(pc, ci.file, owner, ci.kind, ci.name)
        ctx.callable = ci
        ctx.aliases = {}
        em = self.em
        g = StmtGen(ctx)
        prologue: list[tuple[str, SourceLocation | None]] = []
        for d in ci.items:
            if d.var.section is VarSection.STAT:
                raise PlcLoadError(
                    d.var.source, "VAR_STAT in a FUNCTION or METHOD", "use a GVL or an FB variable"
                )
            py = f"l_{d.var.name}"
            ctx.locals[d.var.name.lower()] = LocalVar(py, d)
        if ci.ret_type is not None:
            from fakes.softplc.model import VarDecl

            rv = DeclItem(VarDecl(ci.name, ci.ret_type, VarSection.OUTPUT, source=ci.loc), None)
            ctx.ret = LocalVar("_rv" if ci.kind != "get" else f"l_{ci.name}", rv)
            ctx.locals[ci.name.lower()] = ctx.ret
        if ci.kind == "set":
            from fakes.softplc.model import VarDecl

            prop = owner.find_prop(ci.name) if owner else None
            ptype: Any = prop.type if prop else None
            rv = DeclItem(VarDecl(ci.name, ptype, VarSection.INPUT, source=ci.loc), None)
            ctx.locals[ci.name.lower()] = LocalVar(f"l_{ci.name}", rv)
        assigned, _names = scan_body(ci.body) if ci.body is not None else (set(), set())
        for d in ci.items:
            sec = d.var.section
            lv = ctx.locals[d.var.name.lower()]
            if sec in (VarSection.INPUT, VarSection.IN_OUT):
                # a by-value aggregate input is copied unless the body provably leaves it alone
                if (
                    sec is VarSection.INPUT
                    and is_aggregate(d.var.type)
                    and (
                        d.var.name.lower() in assigned or d.var.name.lower() in pc.referenced_names
                    )
                ):
                    prologue.append((f"{lv.pyname} = _clone({lv.pyname})", d.var.source))
                continue
            g.cur_line = d.var.source.line if d.var.source else 0
            code = init_code(pc, g, d.var.type, d.init_node, d.var.source)
            prologue.append((f"{lv.pyname} = {code}", d.var.source))
        if ctx.ret is not None and ci.kind != "set":
            prologue.append((f"{ctx.ret.pyname} = {default_code(pc, ci.ret_type)}", ci.loc))
        g.cur_line = ci.loc.line
        lines = g.block(ci.body, 0) if ci.body is not None else []
        for alias, source in ctx.aliases.items():
            em.emit(depth, f"{alias} = {source}", ci.loc)
        for text, loc in prologue:
            em.emit(depth, text, loc)
        em.emit_lines(depth, lines, ci.file)
        ret = return_stmt(ctx)
        em.emit(depth, ret if ret != "return" else "return None", ci.loc)


def _wrappable(t: Any) -> bool:
    from fakes.softplc.typesys import is_float, is_intlike, is_string

    return is_intlike(t) or is_float(t) or is_string(t)
