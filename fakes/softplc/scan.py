"""Syntactic scans of statement lists: which names are assigned, used, or taken by reference.

The code generator uses them to prove that a FOR counter or end value cannot change behind the
loop's back before it keeps them in Python locals.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import blark.transform as tf


def _walk(node: Any) -> Iterator[Any]:
    if isinstance(node, list):
        for x in node:
            yield from _walk(x)
        return
    if hasattr(node, "__dataclass_fields__"):
        yield node
        for name in node.__dataclass_fields__:
            if name != "meta":
                yield from _walk(getattr(node, name))


def _root_name(v: Any) -> str | None:
    if isinstance(v, tf.SimpleVariable):
        return str(v.name).lower()
    if isinstance(v, tf.MultiElementVariable):
        last = v.elements[-1] if v.elements else None
        if isinstance(last, tf.FieldSelector) and isinstance(last.field, tf.SimpleVariable):
            return str(last.field.name).lower()
        return str(v.name.name).lower()
    return None


def scan_body(stl: Any) -> tuple[set[str], set[str]]:
    """(lower-case names assigned anywhere in the statements, every lower-case name used)."""
    assigned: set[str] = set()
    names: set[str] = set()
    for n in _walk(stl):
        if isinstance(n, tf.SimpleVariable):
            names.add(str(n.name).lower())
        elif isinstance(n, tf.AssignmentStatement):
            for v in n.variables:
                r = _root_name(v)
                if r:
                    assigned.add(r)
                if isinstance(v, tf.MultiElementVariable):
                    assigned.add(str(v.name.name).lower())
        elif isinstance(n, tf.ForStatement):
            r = _root_name(n.control)
            if r:
                assigned.add(r)
        elif isinstance(n, (tf.SetStatement, tf.ResetStatement, tf.ReferenceAssignmentStatement)):
            r = _root_name(n.variable)
            if r:
                assigned.add(r)
        elif isinstance(n, tf.FunctionCall) and not _is_builtin_call(n):
            for p in n.parameters:  # outputs, and inputs that may bind a VAR_IN_OUT
                r = _root_name(p.value) if p.value is not None else None
                if r:
                    assigned.add(r)
    return assigned, names


def _is_builtin_call(n: Any) -> bool:
    from fakes.softplc.builtins import BUILTINS, conversion

    if not isinstance(n.name, tf.SimpleVariable):
        return False
    key = str(n.name.name).upper()
    return key in BUILTINS or conversion(key) is not None


def qualified_assignments(bodies: list[Any]) -> set[str]:
    """Lower-case member names assigned through a qualified path anywhere (``MAIN.i := 1``)."""
    out: set[str] = set()
    for body in bodies:
        for n in _walk(body):
            targets: list[Any] = []
            if isinstance(n, tf.AssignmentStatement):
                targets = list(n.variables)
            elif isinstance(n, (tf.OutputParameterAssignment, tf.InputParameterAssignment)):
                targets = [n.value]
            for v in targets:
                if isinstance(v, tf.MultiElementVariable):
                    r = _root_name(v)
                    if r:
                        out.add(r)
    return out


def referenced_names(bodies: list[Any]) -> set[str]:
    """Lower-case names of variables ever taken by ADR/REF/REF= (conservative, by name)."""
    out: set[str] = set()
    for body in bodies:
        for n in _walk(body):
            if isinstance(n, tf.ReferenceAssignmentStatement):
                r = _root_name(n.expression)
                if r:
                    out.add(r)
            elif (
                isinstance(n, tf.FunctionCall)
                and isinstance(n.name, tf.SimpleVariable)
                and str(n.name.name).upper() in ("ADR", "REF", "ADR2")
            ):
                for p in n.parameters:
                    r = _root_name(getattr(p, "value", None))
                    if r:
                        out.add(r)
    return out
