"""Calls: FUNCTIONs, FB instances, PROGRAMs, METHODs, actions and the standard functions."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import blark.transform as tf

from fakes.softplc.builtins import BUILTINS, _ref_of, conversion
from fakes.softplc.errors import PlcLoadError
from fakes.softplc.exprs import ExprGen
from fakes.softplc.model import PouKind, PouType, ReferenceType, VarSection
from fakes.softplc.pous import CallableInfo, PouInfo
from fakes.softplc.stmts import assign_template
from fakes.softplc.typesys import Ex, is_aggregate, unalias

if TYPE_CHECKING:
    from fakes.softplc.compiler import ProjectCompiler


def _pname(p: Any) -> str | None:
    return str(p.name.name) if p.name is not None else None


_ONE_INPUT = ("ABS", "SQRT", "LN", "LOG", "EXP", "SIN", "COS", "TAN", "ASIN", "ACOS", "ATAN")
# The parameter names of the standard functions (IEC 61131-3, Beckhoff's Tc2_Standard docs)
STD_PARAMS: dict[str, tuple[str, ...]] = {
    "LEN": ("STR",),
    "LEFT": ("STR", "SIZE"),
    "RIGHT": ("STR", "SIZE"),
    "MID": ("STR", "LEN", "POS"),
    "CONCAT": ("STR1", "STR2"),
    "INSERT": ("STR1", "STR2", "POS"),
    "DELETE": ("STR", "LEN", "POS"),
    "REPLACE": ("STR1", "STR2", "L", "P"),
    "FIND": ("STR1", "STR2"),
    "SEL": ("G", "IN0", "IN1"),
    "LIMIT": ("MN", "IN", "MX"),
    "EXPT": ("IN1", "IN2"),
    "MEMCPY": ("DESTADDR", "SRCADDR", "N"),
    "MEMMOVE": ("DESTADDR", "SRCADDR", "N"),
    "MEMSET": ("DESTADDR", "FILLBYTE", "N"),
    **{f: ("IN", "N") for f in ("SHL", "SHR", "ROL", "ROR")},
    **{f: ("IN",) for f in (*_ONE_INPUT, "TRUNC", "TRUNC_INT", "MOVE")},
}
# Tc2_Standard's WSTRING functions take the parameters of their STRING functions
_W_FUNCTIONS = ("LEN", "LEFT", "RIGHT", "MID", "CONCAT", "INSERT", "DELETE", "REPLACE", "FIND")
STD_PARAMS.update({f"W{f}": STD_PARAMS[f] for f in _W_FUNCTIONS})


class Calls:
    def __init__(self, pc: ProjectCompiler) -> None:
        self.pc = pc

    # -- resolution ----------------------------------------------------------------------------
    def callee(self, g: ExprGen, node: Any) -> Ex:
        name_node = node.name
        if isinstance(name_node, tf.SimpleVariable) and not name_node.dereferenced:
            key = str(name_node.name).upper()
            owner = g.ctx.owner
            shadowed = g.ctx.locals.get(key.lower()) is not None or (
                owner is not None
                and (
                    owner.find_var(key) is not None
                    or owner.find_method(key) is not None
                    or owner.find_action(key) is not None
                )
            )
            builtin = key in BUILTINS or conversion(key) is not None
            if not shadowed and builtin and self.pc.user_function(key) is None:
                return Ex(key, None, kind="builtin")
        if (
            isinstance(name_node, tf.SimpleVariable)
            and name_node.dereferenced
            and str(name_node.name).upper() == "SUPER"
        ):
            ex = g.name("SUPER", name_node)
            return Ex("self", ex.type, kind="super_body", extra=ex.extra)
        return g._expr(name_node)

    def call_expr(self, g: ExprGen, node: Any) -> Ex:
        c = self.callee(g, node)
        if c.kind == "builtin":
            if c.code == "SIZEOF" and len(node.parameters) == 1:
                t = self._type_arg(g, node.parameters[0].value)
                if t is not None:
                    return self._builtin(g, c.code, [Ex("None", t)], node)
            args = [g.expr(v) for v in self._builtin_values(g, c.code, node)]
            return self._builtin(g, c.code, args, node)
        if c.kind == "pou" and c.extra["pou"].kind is PouKind.FUNCTION:
            fn = c.extra["pou"].func
            return self.invoke(g, fn, None, node)
        if c.kind == "method":
            return self.invoke(g, c.extra["callable"], c.extra, node)
        if c.kind in ("pou", "place", "value", "super_body"):
            raise g.err(
                node,
                f"{node.name} is called inside an expression",
                "call function blocks and programs as statements",
            )
        raise g.err(node, f"{node.name} is not callable", "")

    def call_stmt(self, g: ExprGen, node: Any) -> list[str]:
        c = self.callee(g, node)
        if c.kind == "builtin" or (c.kind == "pou" and c.extra["pou"].kind is PouKind.FUNCTION):
            ex = self.call_expr(g, node)
            return [ex.code]
        if c.kind == "method":
            ex = self.invoke(g, c.extra["callable"], c.extra, node, statement=True)
            return [ex.code]
        if c.kind == "super_body":
            base: PouInfo = c.extra["pou"]
            if node.parameters:
                raise g.err(node, "SUPER^() with arguments", "set the inputs before the call")
            return [f"{base.pyname}._body(self)"]
        if c.kind == "pou" and c.extra["pou"].kind is PouKind.PROGRAM:
            info = c.extra["pou"]
            return self.fb_call(g, f"P_{info.name}", info, node)
        t = unalias(c.type)
        if (
            isinstance(t, PouType)
            and t.kind in (PouKind.FUNCTION_BLOCK, PouKind.PROGRAM)
            and c.kind
            in (
                "place",
                "value",
            )
        ):
            return self.fb_call(g, c.code, self.pc.pous[t.name.lower()], node)
        raise g.err(node, f"{node.name} is not callable", "")

    # -- helpers -------------------------------------------------------------------------------
    def _type_arg(self, g: ExprGen, v: Any) -> Any:
        """The type a bare type name stands for (SIZEOF(ST_X)), or None for a value."""
        if not isinstance(v, tf.SimpleVariable) or v.dereferenced:
            return None
        name = str(v.name)
        if g.ctx.locals.get(name.lower()) or (g.ctx.owner and g.ctx.owner.find_var(name)):
            return None
        if self.pc.global_vars.get(name.lower()):
            return None
        try:
            return self.pc.types.named(name, g.loc(v))
        except PlcLoadError:
            return None

    def _builtin_values(self, g: ExprGen, name: str, node: Any) -> list[Any]:
        """The argument expressions of a standard function in parameter order: positional, or
        named with the documented parameter names (``LEN(STR := s)``, ``LIMIT(MN := 0, ...)``)."""
        params = list(node.parameters)
        named = [p for p in params if isinstance(p, tf.InputParameterAssignment) and p.name]
        if not named:
            return [self._positional(g, p, node).value for p in params]
        order = STD_PARAMS.get(name.upper()) or (("IN",) if conversion(name) else None)
        if order is None or len(named) != len(params):
            raise g.err(node, f"named arguments in a call of {node.name}",
                        "pass them all by position" if order is None
                        else f"name all of them: {', '.join(order)}")  # fmt: skip
        given = {str(p.name).upper(): p.value for p in named}
        unknown = sorted(set(given) - set(order))
        missing = [n for n in order if n not in given]
        if unknown or missing:
            what = f"unknown {', '.join(unknown)}" if unknown else f"missing {', '.join(missing)}"
            raise g.err(node, f"{node.name}: {what}", f"its parameters are {', '.join(order)}")
        return [given[n] for n in order]

    def _positional(self, g: ExprGen, p: Any, node: Any) -> Any:
        if not isinstance(p, tf.InputParameterAssignment) or p.name is not None:
            raise g.err(
                node,
                f"named argument in a call of {node.name}",
                "standard functions take positional arguments",
            )
        return p

    def _builtin(self, g: ExprGen, name: str, args: list[Ex], node: Any) -> Ex:
        conv = conversion(name)
        if conv is not None:
            if len(args) != 1:
                raise g.err(node, f"{name} takes one argument, got {len(args)}", "")
            return conv(g, args[0], node)
        return BUILTINS[name](g, args, node)  # type: ignore[no-any-return]

    def _bind(
        self, g: ExprGen, ci: CallableInfo, params: list[Any], node: Any
    ) -> tuple[list[str], list[str], list[tuple[int, Ex]]]:
        """(argument codes, output store templates by result index, in-out places)."""
        formal = [
            d
            for d in ci.items
            if d.var.section in (VarSection.INPUT, VarSection.IN_OUT, VarSection.OUTPUT)
        ]
        given: dict[str, Any] = {}
        outs: dict[str, Any] = {}
        for i, p in enumerate(params):
            pname = _pname(p)
            if isinstance(p, tf.OutputParameterAssignment):
                if p.inverted:
                    raise g.err(node, "inverted output binding =>NOT", "invert in a statement")
                outs[pname.lower()] = p.value  # type: ignore[union-attr]
                continue
            if pname is None:
                if i >= len(formal):
                    raise g.err(node, f"too many arguments for {ci.name} ({len(params)})", "")
                d = formal[i]
                if d.var.section is VarSection.OUTPUT:
                    outs[d.var.name.lower()] = p.value
                    continue
                given[d.var.name.lower()] = p.value
            else:
                given[pname.lower()] = p.value
        names = {d.var.name.lower(): d for d in formal}
        for k in list(given) + list(outs):
            if k not in names:
                raise g.err(node, f"{ci.name} has no parameter {k}", "check the declaration")
        args: list[str] = []
        inouts: list[tuple[int, Ex]] = []
        stores: list[str] = []
        for d in ci.inputs:
            v = given.get(d.var.name.lower())
            if v is None:
                args.append(self.pc.init_code(d, g))
            else:
                args.append(self._input_code(g, g.expr(v), d.var.type, node, d.var.name))
        result_index = 1
        for d in ci.outputs:
            target = outs.get(d.var.name.lower())
            if target is not None:
                place = g.expr(target)
                stores.append(self._store_tmpl(g, place, d.var.type, node, d.var.name))
            else:
                stores.append("")
            result_index += 1
        for d in ci.in_outs:
            v = given.get(d.var.name.lower())
            if v is None:
                raise g.err(node, f"VAR_IN_OUT {d.var.name} of {ci.name} must be given", "")
            place = g.expr(v)
            if place.store is None and not is_aggregate(place.type):
                raise g.err(node, f"VAR_IN_OUT {d.var.name} needs a variable", "")
            args.append(g.coerce(place, d.var.type, node, f"in-out {d.var.name}"))
            inouts.append((result_index, place))
            result_index += 1
        return args, stores, inouts

    def _input_code(self, g: ExprGen, val: Ex, t: Any, node: Any, name: str) -> str:
        """An input value; a REFERENCE TO input binds to the caller's variable."""
        code = g.coerce(val, t, node, f"input {name}")
        if isinstance(unalias(t), ReferenceType):
            return _ref_of(g, val, node, f"REFERENCE input {name}")
        return code

    def _store_tmpl(self, g: ExprGen, place: Ex, t: Any, node: Any, what: str) -> str:
        if place.store is None:
            raise g.err(node, f"output {what} is bound to something that is not a variable", "")
        return self.pc.stmts_assign_tmpl(g, place, t, node)

    def invoke(
        self,
        g: ExprGen,
        ci: CallableInfo,
        target: dict[str, Any] | None,
        node: Any,
        statement: bool = False,
    ) -> Ex:
        args, stores, inouts = self._bind(g, ci, node.parameters, node)
        if target is None:
            fcode = ci.pyname
        elif "super" in target:
            fcode = f"{target['super'].pyname}.{ci.pyname}"
            args.insert(0, "self")
        else:
            fcode = f"{target['obj']}.{ci.pyname}"
        call = f"{fcode}({', '.join(args)})"
        if not ci.returns_tuple:
            if statement or ci.ret_type is None:
                return Ex(call, ci.ret_type, exact=False)
            return Ex(call, ci.ret_type, exact=True)
        tmp = g.ctx.new_tmp("r")
        g.ctx.pre.append(f"{tmp} = {call}")
        for i, st in enumerate(stores):
            if st:
                g.ctx.pre.append(st.format(f"{tmp}[{i + 1}]"))
        for idx, place in inouts:
            if not is_aggregate(place.type) and place.store is not None:
                g.ctx.pre.append(place.store.format(f"{tmp}[{idx}]"))
        return Ex(f"{tmp}[0]", ci.ret_type)

    def fb_call(self, g: ExprGen, inst: str, info: PouInfo, node: Any) -> list[str]:
        lines: list[str] = []
        f = g.ctx.new_tmp("f")
        lines.append(f"{f} = {inst}")
        post: list[str] = []
        for p in node.parameters:
            pname = _pname(p)
            if pname is None:
                raise g.err(
                    node,
                    f"positional argument in a call of {node.name}",
                    "function block calls name their inputs (IN := x)",
                )
            found = info.find_var(pname)
            if found is None:
                raise g.err(node, f"{info.name} has no input or output {pname}", "")
            d, _ = found
            sec = d.var.section
            if isinstance(p, tf.OutputParameterAssignment):
                if sec is not VarSection.OUTPUT:
                    raise g.err(node, f"{pname} is not a VAR_OUTPUT of {info.name}", "")
                if p.value is None:
                    continue
                place = g.expr(p.value)
                src = Ex(f"{f}.{d.var.name}", d.var.type)
                post.append(self._store_tmpl(g, place, d.var.type, node, pname).format(src.code))
                continue
            if sec is VarSection.IN_OUT:
                place = g.expr(p.value)
                lines.extend(g.ctx.pre)
                g.ctx.pre.clear()
                if is_aggregate(place.type):
                    lines.append(f"{f}.{d.var.name} = {g.coerce(place, d.var.type, node, pname)}")
                else:
                    if place.store is None:
                        raise g.err(node, f"VAR_IN_OUT {pname} needs a variable", "")
                    lines.append(f"{f}.{d.var.name} = {g.coerce(place, d.var.type, node, pname)}")
                    post.append(place.store.format(f"{f}.{d.var.name}"))
                continue
            if sec is not VarSection.INPUT:
                raise g.err(
                    node,
                    f"{pname} is not a VAR_INPUT of {info.name}",
                    "only inputs can be set in a call",
                )
            val = g.expr(p.value)
            code = self._input_code(g, val, d.var.type, node, pname)
            lines.extend(g.ctx.pre)
            g.ctx.pre.clear()
            target = Ex(f"{f}.{d.var.name}", d.var.type, store=f"{f}.{d.var.name} = {{}}")
            if isinstance(unalias(d.var.type), ReferenceType):
                lines.append(target.store.format(code))  # type: ignore[union-attr]
            else:
                lines.append(assign_template(g, target, d.var.type, node).format(code))
        for d in info.all_items():
            if d.var.section is VarSection.IN_OUT and not any(
                (_pname(p) or "").lower() == d.var.name.lower() for p in node.parameters
            ):
                raise PlcLoadError(
                    g.loc(node),
                    f"VAR_IN_OUT {d.var.name} of {info.name} must be given in every call",
                    "",
                )
        lines.append(f"{f}._body()")
        lines.extend(post)
        return lines
