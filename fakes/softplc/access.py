"""Access to live values by full path (``GVL.var``, ``MAIN.fb.out``, ``MAIN.aBuf[-2]``)."""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from operator import attrgetter
from typing import Any

from fakes.softplc.f32 import round_f32
from fakes.softplc.model import (
    ArrayType,
    ElementaryKind,
    ElementaryType,
    EnumType,
    PouType,
    ProgramModel,
    StringType,
    StructType,
    VarDecl,
    VarSection,
)
from fakes.softplc.typesys import unalias, value_range

_PART = re.compile(r"\s*([A-Za-z_][A-Za-z0-9_]*)((?:\s*\[[^\]]*\])*)\s*")

Getter = Callable[[], Any]
Setter = Callable[[Any], None]


def _members(t: Any, model: ProgramModel) -> list[Any]:
    t = unalias(t)
    if isinstance(t, StructType):
        out: list[Any] = []
        if t.extends:
            base = model.data_types.get(t.extends) or next(
                (v for k, v in model.data_types.items() if k.lower() == t.extends.lower()), None
            )
            if base is not None:
                out.extend(_members(base, model))
        return out + list(t.members)
    if isinstance(t, PouType):
        out = []
        if t.extends:
            base = next(
                (v for k, v in model.data_types.items() if k.lower() == t.extends.lower()), None
            )
            if base is not None:
                out.extend(_members(base, model))
        return out + [v for v in t.vars if v.section not in (VarSection.TEMP, VarSection.STAT)]
    return []


def snapshot(v: Any, t: Any, model: ProgramModel) -> Any:
    """A plain-Python copy: dicts for structs/FBs, lists for arrays."""
    t = unalias(t)
    if isinstance(t, ArrayType):
        return [snapshot(x, t.element, model) for x in v]
    if isinstance(t, (StructType, PouType)):
        if v is None:
            return None
        return {m.name: snapshot(getattr(v, m.name), m.type, model) for m in _members(t, model)}
    if isinstance(v, (bool, int, float, str)) or v is None:
        return v
    return repr(v)


Snapshot = Callable[[Any], Any]


def _plain(v: Any) -> Any:
    return v if isinstance(v, (bool, int, float, str)) or v is None else repr(v)


_PLAIN_TYPES = frozenset((bool, int, float, str, type(None)))


def _flat_snapshot(names: list[str]) -> Snapshot:
    """``snapshot`` of a struct of scalars (a sample record read every cycle): the members in
    one C-level pass, ``_plain`` only when one of them is not a plain value."""
    get = attrgetter(*names) if len(names) > 1 else (lambda v: (getattr(v, names[0]),))
    plain_type = _PLAIN_TYPES.__contains__

    def fn(v: Any) -> Any:
        if v is None:
            return None
        values = get(v)
        if all(map(plain_type, map(type, values))):
            return dict(zip(names, values, strict=True))
        return dict(zip(names, map(_plain, values), strict=True))

    return fn


def snapshot_fn(t: Any, model: ProgramModel, cache: dict[int, Snapshot]) -> Snapshot:
    """``snapshot`` for values of type ``t`` compiled once (the type's members are resolved
    here, not per call); ``cache`` keeps one function per type object of the model."""
    t = unalias(t)
    hit = cache.get(id(t))
    if hit is not None:
        return hit
    fn: Snapshot
    if isinstance(t, ArrayType):
        elem = snapshot_fn(t.element, model, cache)
        scalar = elem is _plain

        def fn(v: Any) -> Any:
            return [_plain(x) for x in v] if scalar else [elem(x) for x in v]

    elif isinstance(t, (StructType, PouType)):
        parts = [(m.name, snapshot_fn(m.type, model, cache)) for m in _members(t, model)]
        if parts and all(part is _plain for _, part in parts):
            fn = _flat_snapshot([name for name, _ in parts])
        else:

            def fn(v: Any) -> Any:
                if v is None:
                    return None
                return {name: part(getattr(v, name)) for name, part in parts}

    else:
        fn = _plain
    cache[id(t)] = fn
    return fn


def check_value(value: Any, t: Any, path: str) -> Any:
    """``value`` converted to the representation of ``t``, or TypeError/ValueError."""
    t = unalias(t)
    if isinstance(t, ElementaryType):
        if t.name == "BOOL":
            if not isinstance(value, bool):
                raise TypeError(f"{path}: BOOL needs True/False, not {value!r}")
            return value
        if t.kind is ElementaryKind.FLOAT:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise TypeError(f"{path}: {t.name} needs a number, not {value!r}")
            return round_f32(float(value)) if t.name == "REAL" else float(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise TypeError(f"{path}: {t.name} needs an int, not {value!r}")
        lo, hi = value_range(t) or (0, 0)
        if not lo <= value <= hi:
            raise ValueError(f"{path}: {value} is outside {t.name} ({lo}..{hi})")
        return value
    if isinstance(t, EnumType):
        if isinstance(value, str):
            for k, v in t.values.items():
                if k.lower() == value.lower():
                    return v
            raise ValueError(f"{path}: {value!r} is not a value of {t.name}")
        return check_value(value, t.base, path)
    if isinstance(t, StringType):
        if not isinstance(value, str):
            raise TypeError(f"{path}: STRING needs a str")
        if len(value) > t.length:
            raise ValueError(f"{path}: {len(value)} characters exceed STRING({t.length})")
        return value
    raise TypeError(f"{path}: cannot write a {getattr(t, 'name', t)} as a whole here")


@dataclass(frozen=True)
class Located:
    """Where a full path leads: its GVL/PROGRAM, the top-level declaration, and the steps below.

    ``steps`` are ``("attr", declared name)`` or ``("idx", flat index)``, applied in order to the
    root instance (arrays are flat row-major lists, see model.py).
    """

    root: str  # declared name of the GVL or PROGRAM
    decl: VarDecl  # the top-level variable the path starts with
    steps: tuple[tuple[str, Any], ...]
    type: Any  # the type the path ends at

    @property
    def python_path(self) -> str:
        """The steps as Python attribute/index syntax below the root instance."""
        return "".join(f".{v}" if k == "attr" else f"[{v}]" for k, v in self.steps)


Roots = dict[str, tuple[str, dict[str, VarDecl]]]


def roots_of(model: ProgramModel) -> Roots:
    """Every GVL and PROGRAM by lower-case name: (declared name, variables by lower-case name)."""

    def by_name(decls: list[VarDecl]) -> dict[str, VarDecl]:
        out: dict[str, VarDecl] = {}
        for v in decls:
            out.setdefault(v.name.lower(), v)
        return out

    roots: Roots = {p.name.lower(): (p.name, by_name(_members(p, model))) for p in model.programs}
    for g in model.globals:
        roots.setdefault(g.name.lower(), (g.name, by_name(list(g.vars))))
    return roots


def locate(model: ProgramModel, path: str, roots: Roots | None = None) -> Located:
    """Resolve ``GVL.var.member[i]`` against the program model; raises KeyError saying why."""
    parts = path.split(".")
    head = parts[0].strip().lower()
    root = (roots if roots is not None else roots_of(model)).get(head)
    if root is None or len(parts) < 2:
        raise KeyError(f"{path}: no GVL or PROGRAM {parts[0]!r}")
    root_name, top_vars = root
    members: list[VarDecl] = []
    steps: list[tuple[str, Any]] = []
    t: Any = None
    top: VarDecl | None = None
    for n, part in enumerate(parts[1:]):
        m = _PART.fullmatch(part)
        if m is None:
            raise KeyError(f"{path}: cannot parse {part!r}")
        name, subs = m.group(1), m.group(2)
        if n > 0:
            members = _members(t, model)
            if not members:
                raise KeyError(f"{path}: {name} is not below a struct or FB")
            decl = next((v for v in members if v.name.lower() == name.lower()), None)
        else:
            decl = top_vars.get(name.lower())
        if decl is None:
            if n == 0:
                raise KeyError(f"{path}: no member {name}: {root_name} has no variable {name!r}")
            raise KeyError(f"{path}: no member {name!r}")
        top = top or decl
        steps.append(("attr", decl.name))
        t = decl.type
        for sub in re.findall(r"\[([^\]]*)\]", subs):
            at = unalias(t)
            if not isinstance(at, ArrayType):
                raise KeyError(f"{path}: [{sub}]: indexing a non-array")
            try:
                idx = [int(x) for x in sub.split(",")]
            except ValueError:
                raise KeyError(f"{path}: indexes must be integers, got [{sub}]") from None
            if len(idx) != len(at.dims):
                raise KeyError(f"{path}: needs {len(at.dims)} index(es), got {len(idx)}")
            flat = 0
            for i, (lo, hi) in zip(idx, at.dims, strict=True):
                if not lo <= i <= hi:
                    raise KeyError(f"{path}: index {i} outside {lo}..{hi}")
                flat = flat * (hi - lo + 1) + (i - lo)
            steps.append(("idx", flat))
            t = at.element
    assert top is not None  # len(parts) >= 2 guarantees one step
    return Located(root_name, top, tuple(steps), t)


_LAST_SUBSCRIPT = re.compile(r"(.*[^\s\]]\s*(?:\[[^\]]*\]\s*)*)\[([^\]]*)\]\s*")


def _flat_index(sub: str, at: ArrayType) -> int | None:
    """The row-major flat index of ``[sub]`` in ``at``, or None when it is not a valid index
    (``locate`` then says what is wrong)."""
    try:
        idx = [int(x) for x in sub.split(",")]
    except ValueError:
        return None
    if len(idx) != len(at.dims):
        return None
    flat = 0
    for i, (lo, hi) in zip(idx, at.dims, strict=True):
        if not lo <= i <= hi:
            return None
        flat = flat * (hi - lo + 1) + (i - lo)
    return flat


class Accessors:
    def __init__(self, model: ProgramModel, instances: dict[str, Any]) -> None:
        self.model = model
        self.instances = instances
        self.cache: dict[str, tuple[Getter, Setter, Any]] = {}
        self.roots = roots_of(model)
        self._arrays: dict[str, Located] = {}  # array paths whose elements were resolved

    def _locate(self, path: str) -> Located:
        """``locate``, with the array's part done once for all its elements: a reader walking
        a ring buffer element by element names a new path every cycle."""
        m = _LAST_SUBSCRIPT.fullmatch(path)
        if m is not None:
            base = self._arrays.get(m.group(1))
            if base is None:
                base = locate(self.model, m.group(1), self.roots)
                self._arrays[m.group(1)] = base
            at = unalias(base.type)
            flat = _flat_index(m.group(2), at) if isinstance(at, ArrayType) else None
            if flat is not None:
                return Located(base.root, base.decl, (*base.steps, ("idx", flat)), at.element)
        return locate(self.model, path, self.roots)  # also every error, worded as locate says

    def value(self, path: str) -> tuple[Any, Any]:
        """(live value, type) at ``path``; an array element is taken from its array, without
        compiling (and keeping) accessors for each element a ring reader walks through."""
        hit = self.cache.get(path)
        if hit is not None:
            return hit[0](), hit[2]
        m = _LAST_SUBSCRIPT.fullmatch(path)
        if m is not None:
            base = self.cache.get(m.group(1))
            if base is None:
                try:
                    base = self.resolve(m.group(1))
                except KeyError:  # the whole path's resolution below says what is wrong
                    base = None
            at = unalias(base[2]) if base is not None else None
            if base is not None and isinstance(at, ArrayType):
                flat = _flat_index(m.group(2), at)
                if flat is not None:
                    return base[0]()[flat], at.element
        getter, _setter, t = self.resolve(path)
        return getter(), t

    def resolve(self, path: str) -> tuple[Getter, Setter, Any]:
        hit = self.cache.get(path)
        if hit is not None:
            return hit
        try:
            where = self._locate(path)
        except KeyError:
            where = locate(self.model, path, self.roots)  # the error as the whole path has it
        getter, setter = _compile_steps(
            self.instances[where.root], list(where.steps), where.type, path, self.model
        )
        self.cache[path] = (getter, setter, where.type)
        return getter, setter, where.type


def _compile_steps(
    root: Any, steps: list[tuple[str, Any]], t: Any, path: str, model: ProgramModel
) -> tuple[Getter, Setter]:
    # Every step goes through a struct, FB or array member (paths cannot pass references), and
    # those objects keep their identity for the runtime's life (assignments and reset() copy in
    # place), so the parent is bound once.
    *head, last = steps
    parent = root
    for kind, key in head:
        parent = getattr(parent, key) if kind == "attr" else parent[key]
    kind, key = last
    tt = unalias(t)
    getter: Getter
    getter = partial(getattr, parent, key) if kind == "attr" else partial(parent.__getitem__, key)
    if isinstance(tt, (StructType, PouType, ArrayType)):

        def set_aggregate(value: Any) -> None:
            _assign_aggregate(getter(), tt, value, path, model)

        return getter, set_aggregate
    check = checker(tt, path)
    store: Callable[[Any], None]
    store = partial(setattr, parent, key) if kind == "attr" else partial(parent.__setitem__, key)

    def setter(value: Any) -> None:
        store(check(value))

    return getter, setter


def checker(t: Any, path: str) -> Callable[[Any], Any]:
    """A fast converter/validator for one scalar type (what ``check_value`` does, specialised)."""
    t = unalias(t)
    if isinstance(t, ElementaryType) and t.kind in (
        ElementaryKind.SIGNED,
        ElementaryKind.UNSIGNED,
        ElementaryKind.DURATION,
        ElementaryKind.DATE,
    ):
        lo, hi = value_range(t) or (0, 0)

        def check_int(v: Any) -> Any:
            if type(v) is int and lo <= v <= hi:
                return v
            return check_value(v, t, path)  # raises the precise error (or accepts an int subclass)

        return check_int
    if isinstance(t, ElementaryType) and t.kind is ElementaryKind.FLOAT and t.name == "LREAL":

        def check_lreal(v: Any) -> Any:
            if type(v) is float:
                return v
            return check_value(v, t, path)

        return check_lreal
    return partial(_check_generic, t, path)


def _check_generic(t: Any, path: str, v: Any) -> Any:
    return check_value(v, t, path)


def _assign_aggregate(target: Any, t: Any, value: Any, path: str, model: ProgramModel) -> None:
    t = unalias(t)
    if isinstance(t, ArrayType):
        if not isinstance(value, (list, tuple)) or len(value) != t.count:
            raise ValueError(f"{path}: needs a list of {t.count} elements")
        et = unalias(t.element)
        if isinstance(et, (StructType, ArrayType, PouType)):
            for i, v in enumerate(value):
                _assign_aggregate(target[i], et, v, f"{path}[{i}]", model)
        else:
            target[:] = [check_value(v, et, f"{path}[{i}]") for i, v in enumerate(value)]
        return
    if not isinstance(value, dict):
        raise TypeError(f"{path}: a {t.name} needs a dict of members")
    members = {m.name.lower(): m for m in _members(t, model)}
    for k, v in value.items():
        m = members.get(k.lower())
        if m is None:
            raise KeyError(f"{path}: no member {k}")
        mt = unalias(m.type)
        if isinstance(mt, (StructType, ArrayType, PouType)):
            _assign_aggregate(getattr(target, m.name), mt, v, f"{path}.{m.name}", model)
        else:
            setattr(target, m.name, check_value(v, mt, f"{path}.{m.name}"))
