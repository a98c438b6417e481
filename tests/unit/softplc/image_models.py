"""Hand-built program models and instance objects for the layout and image tests."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

from fakes.softplc.model import (
    ELEMENTARY,
    ArrayType,
    DataType,
    GlobalList,
    PouKind,
    PouType,
    ProgramModel,
    StructType,
    VarDecl,
    VarSection,
)

E = ELEMENTARY


def v(name: str, t: DataType, **kw: Any) -> VarDecl:
    return VarDecl(name, t, **kw)


def struct(name: str, *members: VarDecl, pack: int | None = None, **kw: Any) -> StructType:
    return StructType(name, list(members), pack_mode=pack, **kw)


def fb(name: str, *vars_: VarDecl, **kw: Any) -> PouType:
    return PouType(name, PouKind.FUNCTION_BLOCK, list(vars_), **kw)


def model(
    types: list[DataType],
    globals_: list[GlobalList] | None = None,
    programs: list[PouType] | None = None,
) -> ProgramModel:
    return ProgramModel("Test", {t.name: t for t in types}, globals_ or [], programs or [], [])


def default_value(t: DataType) -> Any:
    """A zero value of ``t`` in the runtime's representation (objects for structs)."""
    from fakes.softplc.layout import resolve
    from fakes.softplc.model import ElementaryKind, ElementaryType, EnumType, StringType

    t = resolve(t)
    if isinstance(t, ElementaryType):
        if t.kind is ElementaryKind.BOOL:
            return False
        return 0.0 if t.kind is ElementaryKind.FLOAT else 0
    if isinstance(t, EnumType):
        return 0
    if isinstance(t, StringType):
        return ""
    if isinstance(t, ArrayType):
        return [default_value(t.element) for _ in range(t.count)]
    if isinstance(t, StructType):
        return SimpleNamespace(**{m.name: default_value(m.type) for m in _all_members(t)})
    if isinstance(t, PouType) and t.kind is not PouKind.INTERFACE:
        return SimpleNamespace(
            **{
                d.name: None if d.section is VarSection.IN_OUT else default_value(d.type)
                for d in t.vars
                if d.section not in (VarSection.TEMP, VarSection.STAT)
            }
        )
    return None


_TYPES: dict[str, StructType] = {}


def _all_members(t: StructType) -> list[VarDecl]:
    base = _TYPES.get(t.extends or "")
    return (_all_members(base) if base else []) + list(t.members)


def instances(m: ProgramModel) -> dict[str, object]:
    """Default-valued instance objects for every GVL and PROGRAM of ``m``."""
    for name, t in m.data_types.items():
        if isinstance(t, StructType):
            _TYPES[name] = t
    out: dict[str, object] = {}
    for g in m.globals:
        out[g.name] = SimpleNamespace(**{d.name: default_value(d.type) for d in g.vars})
    for p in m.programs:
        out[p.name] = default_value(p)
    return out


def arr(element: DataType, lo: int, hi: int) -> ArrayType:
    return ArrayType(element, [(lo, hi)])
