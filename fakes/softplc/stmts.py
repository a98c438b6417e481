"""Statement compilation: blark statement lists -> indented Python lines with ST line numbers."""

from __future__ import annotations

from typing import Any

import blark.transform as tf

from fakes.softplc.exprs import ExprGen
from fakes.softplc.model import PouKind, PouType, VarSection
from fakes.softplc.scan import scan_body
from fakes.softplc.typesys import BOOL, NOCONST, Ex, is_bool, is_intlike, unalias, value_range

Line = tuple[int, str, int]  # (indent depth, code, ST line)


def tabbed(depth: int, text: str, line: int) -> Line:
    """A generated line; leading tabs nest it deeper (short-circuit pre-statements)."""
    body = text.lstrip("\t")
    return (depth + len(text) - len(body), body, line)


def assign_template(g: ExprGen, place: Ex, t: Any, node: Any) -> str:
    """A ``str.format`` template storing one value (already coerced) into ``place``."""
    from fakes.softplc.model import ArrayType, StructType
    from fakes.softplc.typesys import is_fb

    tt = unalias(t)
    if isinstance(tt, ArrayType):
        et = unalias(tt.element)
        if not (isinstance(et, (ArrayType, StructType)) or is_fb(et)):
            return f"{place.code}[:] = {{}}"  # scalar elements: a slice copy
        return f"_deep_set({place.code}, {{}})"
    if isinstance(tt, StructType) or is_fb(tt):
        return f"{place.code}._set({{}})"
    if place.store is None:
        raise g.err(node, f"{node} cannot be assigned", "")
    return place.store


class StmtGen(ExprGen):
    def block(self, stl: Any, depth: int) -> list[Line]:
        out: list[Line] = []
        stmts = getattr(stl, "statements", None) or []
        for s in stmts:
            out.extend(self.statement(s, depth))
        if not out:
            out.append((depth, "pass", self.cur_line))
        return out

    def _flush(self, depth: int, line: int) -> list[Line]:
        # a leading tab marks a line nested one level deeper (short-circuit evaluation)
        pre = [tabbed(depth, p, line) for p in self.ctx.pre]
        self.ctx.pre.clear()
        return pre

    def statement(self, s: Any, depth: int) -> list[Line]:
        line = int(getattr(getattr(s, "meta", None), "line", 0) or 0) or self.cur_line
        self.cur_line = line
        out: list[Line]
        if isinstance(s, tf.AssignmentStatement):
            body = self.assignment(s)
        elif isinstance(s, tf.FunctionCallStatement):
            body = self.pc.calls.call_stmt(self, s)
        elif isinstance(s, tf.IfStatement):
            return self.if_stmt(s, depth, line)
        elif isinstance(s, tf.CaseStatement):
            return self.case_stmt(s, depth, line)
        elif isinstance(s, tf.ForStatement):
            return self.for_stmt(s, depth, line)
        elif isinstance(s, tf.WhileStatement):
            return self.while_stmt(s, depth, line)
        elif isinstance(s, tf.RepeatStatement):
            return self.repeat_stmt(s, depth, line)
        elif isinstance(s, tf.ExitStatement):
            if not self.ctx.loops:
                raise self.err(s, "EXIT outside a loop", "")
            body = ["break"]
        elif isinstance(s, tf.ContinueStatement):
            if not self.ctx.loops:
                raise self.err(s, "CONTINUE outside a loop", "")
            loop = self.ctx.loops[-1]
            out = []
            for ln in loop.get("continue_lines", []):
                out.append(tabbed(depth, ln, line))
            out.append((depth, "continue", line))
            return out
        elif isinstance(s, tf.ReturnStatement):
            body = [self.pc.return_code(self.ctx)]
        elif isinstance(s, (tf.SetStatement, tf.ResetStatement)):
            return self.set_reset(s, depth, line)
        elif isinstance(s, tf.ReferenceAssignmentStatement):
            body = self.ref_assign(s)
        elif isinstance(s, tf.NoOpStatement):
            ex = self.expr(s.variable)
            body = [f"{ex.code}"] if ex.code and "(" in ex.code else ["pass"]
        elif isinstance(s, (tf.JumpStatement, tf.LabeledStatement)):
            raise self.err(s, "JMP and labels are not supported", "use loops and IF")
        else:
            raise self.err(s, f"unsupported statement {type(s).__name__}", "")
        out = self._flush(depth, line)
        out.extend(tabbed(depth, b, line) for b in body)
        return out

    # -- assignments ---------------------------------------------------------------------------
    def target(self, node: Any) -> Ex:
        ex = self._expr(node)
        if ex.kind == "prop":
            prop = ex.extra["prop"]
            if prop.setter is None:
                raise self.err(node, f"property {prop.name} has no Set accessor", "")
            return Ex(
                "",
                prop.type,
                store=f"{ex.extra['obj']}.{prop.setter.pyname}({{}})",
                kind="place",
                extra={"prop": prop},
            )
        self.check_writable(ex, node)
        return ex

    def check_writable(self, ex: Ex, node: Any) -> None:
        var = ex.decl
        if ex.extra.get("rvalue") and ex.extra.get("prop") is None:
            raise self.err(node, f"{node} is part of a value returned by a property or call",
                           "assign the whole property, or a variable")  # fmt: skip
        if var is not None and var.constant:
            raise self.err(
                node,
                f"assignment to the constant {var.name}",
                "VAR CONSTANT cannot be changed at run time",
            )
        if ex.extra.get("prop") is not None and ex.store is None:
            raise self.err(node, f"property {ex.extra['prop'].name} has no Set accessor", "")
        if ex.kind not in ("place",) or (ex.store is None and ex.decl is None):
            raise self.err(node, f"{node} is not a variable and cannot be assigned", "")
        if var is not None and var.constant:
            raise self.err(
                node,
                f"assignment to the constant {var.name}",
                "VAR CONSTANT cannot be changed at run time",
            )
        sec = ex.extra.get("outer_section")
        if sec is not None and not ex.extra.get("inside", True):
            fbkind = ex.extra.get("fbkind")
            if fbkind is PouKind.FUNCTION_BLOCK and sec is not VarSection.INPUT:
                raise self.err(
                    node,
                    f"assignment to {node} from outside the function block "
                    f"({sec.value} {var.name})",
                    "only VAR_INPUTs of an instance can be written from outside",
                )

    def assignment(self, s: Any) -> list[str]:
        val = self.expr(s.expression)
        lines: list[str] = []
        for tnode in s.variables:
            place = self.target(tnode)
            code = self.coerce(val, place.type, tnode, f"assignment to {tnode}")
            if place.extra.get("prop") is not None:
                tmpl = place.store or ""  # a property takes the whole value through its setter
            else:
                tmpl = assign_template(self, place, place.type, tnode)
            lines.append(tmpl.format(code))
        return lines

    def ref_assign(self, s: Any) -> list[str]:
        from fakes.softplc.builtins import _ref_of
        from fakes.softplc.model import ReferenceType
        from fakes.softplc.typesys import same_type

        tgt = self._expr(s.variable)
        holder = tgt.extra.get("ref_holder")
        if holder is None or holder.store is None:
            raise self.err(s, f"REF= to {s.variable}, which is not a REFERENCE variable", "")
        rt = unalias(holder.type)
        assert isinstance(rt, ReferenceType)
        src = self.expr(s.expression)
        if src.const is not NOCONST and src.const == 0:
            return [holder.store.format("None")]
        st = unalias(src.type)
        if not (same_type(st, rt.target) or self.pc.derives(st, rt.target)):
            raise self.err(s, f"REF= of a {getattr(st, 'name', st)} to a {rt.name}", "")
        return [holder.store.format(_ref_of(self, src, s, "REF="))]

    def set_reset(self, s: Any, depth: int, line: int) -> list[Line]:
        place = self.target(s.variable)
        cond = self.expr(s.expression)
        if not (is_bool(place.type) and is_bool(cond.type)):
            raise self.err(s, "S=/R= need BOOL operands", "")
        value = "True" if isinstance(s, tf.SetStatement) else "False"
        out = self._flush(depth, line)
        out.append((depth, f"if {cond.code}:", line))
        out.append((depth + 1, place.store.format(value), line))  # type: ignore[union-attr]
        return out

    # -- control flow --------------------------------------------------------------------------
    def cond(self, node: Any) -> Ex:
        c = self.expr(node)
        if not is_bool(c.type):
            raise self.err(
                node,
                f"condition of type {getattr(c.type, 'name', c.type)}",
                "conditions must be BOOL (compare with 0 for integers)",
            )
        return c

    def if_stmt(self, s: Any, depth: int, line: int) -> list[Line]:
        c = self.cond(s.if_expression)
        out = self._flush(depth, line)
        out.append((depth, f"if {c.code}:", line))
        out.extend(self.block(s.statements, depth + 1))
        cur_depth = depth
        for elif_ in s.else_ifs:
            self.cur_line = int(getattr(getattr(elif_, "meta", None), "line", 0) or line)
            c2 = self.cond(elif_.if_expression)
            if self.ctx.pre:
                out.append((cur_depth, "else:", self.cur_line))
                cur_depth += 1
                out.extend(self._flush(cur_depth, self.cur_line))
                out.append((cur_depth, f"if {c2.code}:", self.cur_line))
            else:
                out.append((cur_depth, f"elif {c2.code}:", self.cur_line))
            out.extend(self.block(elif_.statements, cur_depth + 1))
        if s.else_clause is not None:
            out.append((cur_depth, "else:", line))
            out.extend(self.block(s.else_clause.statements, cur_depth + 1))
        return out

    def case_stmt(self, s: Any, depth: int, line: int) -> list[Line]:
        sel = self.expr(s.expression)
        if not is_intlike(sel.type):
            raise self.err(
                s,
                f"CASE on {getattr(sel.type, 'name', sel.type)}",
                "CASE needs an integer or enumeration selector",
            )
        out = self._flush(depth, line)
        v = self.ctx.new_tmp("c")
        out.append((depth, f"{v} = {sel.code}", line))
        first = True
        seen: set[int] = set()
        for el in s.cases:
            conds: list[str] = []
            singles: list[str] = []
            for m in el.matches:
                if isinstance(m, tf.PartialSubrange):
                    lo, hi = self.case_const(m.start, s), self.case_const(m.stop, s)
                    conds.append(f"{lo} <= {v} <= {hi}")
                else:
                    c = self.case_const(m, s)
                    if c in seen:
                        raise self.err(s, f"CASE label {c} appears twice", "")
                    seen.add(c)
                    singles.append(repr(c))
            if len(singles) == 1:
                conds.append(f"{v} == {singles[0]}")
            elif singles:
                conds.append(f"{v} in ({', '.join(singles)})")
            el_line = int(getattr(getattr(el, "meta", None), "line", 0) or line)
            kw = "if" if first else "elif"
            out.append((depth, f"{kw} {' or '.join(conds)}:", el_line))
            out.extend(self.block(el.statements, depth + 1))
            first = False
        if s.else_clause is not None:
            if first:
                out.append((depth, "if True:", line))
            else:
                out.append((depth, "else:", line))
            out.extend(self.block(s.else_clause.statements, depth + 1))
        return out

    def case_const(self, node: Any, s: Any) -> int:
        ex = self.expr(node)
        if ex.const is NOCONST or isinstance(ex.const, (str, float)):
            raise self.err(s, f"CASE label {node} is not an integer constant", "")
        return int(ex.const)

    def for_stmt(self, s: Any, depth: int, line: int) -> list[Line]:
        ctl = self.target(s.control)
        if not is_intlike(ctl.type):
            raise self.err(s, "FOR counter must be an integer variable", "")
        start = self.expr(s.from_)
        stop = self.expr(s.to)
        step = self.expr(s.step) if s.step is not None else Ex("1", ctl.type, lit=True, const=1)
        out = self._flush(depth, line)
        if step.const is NOCONST or step.const == 0:
            raise self.err(s, "FOR ... BY needs a non-zero constant step", "")
        st = int(step.const)
        a = self.coerce(start, ctl.type, s, "FOR start")
        # an end value whose variables the body changes is compared afresh each iteration, as
        # the loop TwinCAT generates (counter := start; WHILE counter <= end ...) does
        assigned, _names = scan_body(s.statements)
        _a, end_names = scan_body(s.to)
        moving_end = bool(assigned & end_names) and stop.const is NOCONST
        if not moving_end and self._fast_for_ok(s, ctl):
            return out + self.fast_for(s, ctl, start, stop, a, st, depth, line)
        if moving_end:
            b_tmp = stop.code
        else:
            b_tmp = self.ctx.new_tmp("e")
            out.append((depth, f"{b_tmp} = {stop.code}", line))
        out.extend(self._flush(depth, line))
        out.append((depth, ctl.store.format(a), line))  # type: ignore[union-attr]
        cmp = "<=" if st > 0 else ">="
        from fakes.softplc.typesys import coerce as _coerce

        nxt = _coerce(Ex(f"{ctl.code} + {st}", ctl.type, exact=False), ctl.type, self.loc(s),
                      "FOR counter", self.pc.pous)  # fmt: skip
        incr = ctl.store.format(nxt)  # type: ignore[union-attr]
        out.append((depth, f"while {ctl.code} {cmp} {b_tmp}:", line))
        self.ctx.loops.append({"continue_lines": [incr]})
        try:
            out.extend(self.block(s.statements, depth + 1))
        finally:
            self.ctx.loops.pop()
        out.append((depth + 1, incr, line))
        return out

    def _fast_for_ok(self, s: Any, ctl: Ex) -> bool:
        """A FOR loop may keep its counter in a Python local when nothing but the loop itself
        can change the counter: a local or own member, not assigned in the body, never taken by
        reference anywhere, and (for a member) no call in the body that could reach ``self``."""
        var = ctl.decl
        if var is None or not is_intlike(var.type) or ctl.extra.get("ref_holder") is not None:
            return False
        is_local = bool(ctl.extra.get("local"))
        if (not is_local and not ctl.code.startswith("self.")) or "[" in ctl.code:
            return False
        key = var.name.lower()
        if ctl.code.count(".") > 1 or key in self.pc.referenced_names:
            return False
        assigned, names = scan_body(s.statements)
        if key in assigned:
            return False
        if is_local:
            return True
        owner = self.ctx.owner
        if owner is None or owner.interfaces or key in self.pc.qualified_assigned:
            return False
        if names & {"this", "super"}:
            return False
        return not any(
            owner.find_method(n) or owner.find_action(n) or owner.find_prop(n) for n in names
        )

    def fast_for(self, s: Any, ctl: Ex, start: Ex, stop: Ex, a: str, st: int, depth: int,
                 line: int) -> list[Line]:  # fmt: skip
        from fakes.softplc.typesys import coerce as _coerce

        out: list[Line] = []
        var = ctl.decl
        is_local = bool(ctl.extra.get("local"))
        unrolled = self.unrolled_for(s, ctl, start, stop, st, line, depth)
        if unrolled is not None:
            return unrolled
        loop_var = ctl.code if is_local else self.ctx.new_tmp("i")
        s_tmp, e_tmp = self.ctx.new_tmp("s"), self.ctx.new_tmp("e")
        out.append((depth, f"{s_tmp} = {a}", line))
        out.append((depth, f"{e_tmp} = {stop.code}", line))
        out.append((depth, ctl.store.format(s_tmp), line))  # type: ignore[union-attr]
        end = f"{e_tmp} + 1" if st > 0 else f"{e_tmp} - 1"
        out.append((depth, f"for {loop_var} in range({s_tmp}, {end}, {st}):", line))
        if not is_local:
            out.append((depth + 1, ctl.store.format(loop_var), line))  # type: ignore[union-attr]
        rng = value_range(var.type)
        if start.const is not NOCONST and stop.const is not NOCONST and rng is not None:
            lo, hi = sorted((int(start.const), int(stop.const)))
            lo, hi = max(lo, rng[0]), min(hi, rng[1])
        else:
            lo, hi = rng if rng is not None else (0, -1)
        saved = self.ctx.counters.get(id(var))
        self.ctx.counters[id(var)] = (loop_var, lo, hi)
        self.ctx.loops.append({})
        try:
            out.extend(self.block(s.statements, depth + 1))
        finally:
            self.ctx.loops.pop()
            if saved is None:
                del self.ctx.counters[id(var)]
            else:
                self.ctx.counters[id(var)] = saved
        # the counter ends one step past the last value, as TwinCAT leaves it
        ran = f"{s_tmp} <= {e_tmp}" if st > 0 else f"{s_tmp} >= {e_tmp}"
        final = _coerce(Ex(f"{loop_var} + {st}", var.type, exact=False), var.type,
                        self.loc(s), "FOR counter", self.pc.pous)  # fmt: skip
        out.append((depth, "else:", line))
        out.append((depth + 1, f"if {ran}:", line))
        out.append((depth + 2, ctl.store.format(final), line))  # type: ignore[union-attr]
        return out

    def unrolled_for(self, s: Any, ctl: Ex, start: Ex, stop: Ex, st: int, line: int,
                     depth: int) -> list[Line] | None:  # fmt: skip
        """A short FOR loop with constant bounds as straight-line code, or None.

        The body is generated once per counter value with the counter as a literal (Python
        folds ``arr[(2 - 1)]`` to ``arr[1]``); the counter variable is stored before each pass
        and ends one step past the last value, exactly as the loop leaves it. Only for loops
        ``fast_for`` may run (nothing else can change the counter) without EXIT or CONTINUE.
        """
        from fakes.softplc.typesys import coerce as _coerce

        var = ctl.decl
        rng = value_range(var.type) if var is not None else None
        if var is None or rng is None or start.const is NOCONST or stop.const is NOCONST:
            return None
        first, last = int(start.const), int(stop.const)
        values = list(range(first, last + (1 if st > 0 else -1), st))
        if len(values) > _UNROLL_MAX or not rng[0] <= first <= rng[1] or _has_exit(s.statements):
            return None
        if values and not rng[0] <= values[-1] <= rng[1]:
            return None
        store = ctl.store
        assert store is not None
        out: list[Line] = [(depth, store.format(repr(first)), line)]
        saved = self.ctx.counters.get(id(var))
        self.ctx.loops.append({})
        try:
            for i, k in enumerate(values):
                if i:
                    out.append((depth, store.format(repr(k)), line))
                self.ctx.counters[id(var)] = (repr(k), k, k)
                out.extend(self.block(s.statements, depth))
        finally:
            self.ctx.loops.pop()
            if saved is None:
                self.ctx.counters.pop(id(var), None)
            else:
                self.ctx.counters[id(var)] = saved
        if values:
            final = _coerce(Ex(f"{values[-1]} + {st}", var.type, exact=False), var.type,
                            self.loc(s), "FOR counter", self.pc.pous)  # fmt: skip
            out.append((depth, store.format(final), line))
        return out

    def while_stmt(self, s: Any, depth: int, line: int) -> list[Line]:
        out = self._flush(depth, line)
        c = self.cond(s.expression)
        if self.ctx.pre:
            pre = list(self.ctx.pre)
            self.ctx.pre.clear()
            out.append((depth, "while True:", line))
            out.extend(tabbed(depth + 1, p, line) for p in pre)
            out.append((depth + 1, f"if not {c.code}:", line))
            out.append((depth + 2, "break", line))
        else:
            out.append((depth, f"while {c.code}:", line))
        self.ctx.loops.append({})
        try:
            out.extend(self.block(s.statements, depth + 1))
        finally:
            self.ctx.loops.pop()
        return out

    def repeat_stmt(self, s: Any, depth: int, line: int) -> list[Line]:
        out = self._flush(depth, line)
        c = self.cond(s.expression)
        pre = list(self.ctx.pre)
        self.ctx.pre.clear()
        check = [*pre, f"if {c.code}:", "\tbreak"]
        out.append((depth, "while True:", line))
        self.ctx.loops.append({"continue_lines": check})
        try:
            out.extend(self.block(s.statements, depth + 1))
        finally:
            self.ctx.loops.pop()
        out.extend(tabbed(depth + 1, p, line) for p in check)
        return out


_UNROLL_MAX = 4  # passes of a constant FOR loop generated as straight-line code (3-vectors)


def _has_exit(node: Any) -> bool:
    """Whether an EXIT or CONTINUE occurs anywhere in the statements (nested loops included)."""
    if isinstance(node, list):
        return any(_has_exit(x) for x in node)
    if isinstance(node, (tf.ExitStatement, tf.ContinueStatement)):
        return True
    fields = getattr(node, "__dataclass_fields__", None)
    if fields is None:
        return False
    return any(_has_exit(getattr(node, f)) for f in fields if f != "meta")


__all__ = ["BOOL", "Line", "PouType", "StmtGen", "assign_template"]
