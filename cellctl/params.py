"""A parameter block (``ST_Params``) as a typed mapping, ``NAME=VALUE`` parsing, diff and table.

Pure: names, types, units, comments and defaults come from a ``PlcTypeTable`` (the ``plc/``
declarations via ``cellctl.declarations``, or the target's data-type upload), never from a copy
kept here. Values are Python numbers, ``bool``, ``str`` for STRINGs, and enum members by name;
``to_plc()`` gives the numbers a write to ``GVL_Ads.stParams`` needs. The checks the PLC applies
at commit live in ``cellctl.param_checks``; the contact-loop stability pre-check in
``cellctl.stability``.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

from cellctl.declarations import unit_of
from cellctl.errors import UserError
from drivers.plc_types import PlcMember, PlcStruct, PlcTypeTable

PARAMS_STRUCT = "ST_Params"
ParamValue = float | int | bool | str

_FLOATS = frozenset({"REAL", "LREAL"})
_INT_RANGES: dict[str, tuple[int, int]] = {
    "SINT": (-(1 << 7), (1 << 7) - 1), "USINT": (0, (1 << 8) - 1), "BYTE": (0, (1 << 8) - 1),
    "INT": (-(1 << 15), (1 << 15) - 1), "UINT": (0, (1 << 16) - 1), "WORD": (0, (1 << 16) - 1),
    "DINT": (-(1 << 31), (1 << 31) - 1), "UDINT": (0, (1 << 32) - 1), "DWORD": (0, (1 << 32) - 1),
    "LINT": (-(1 << 63), (1 << 63) - 1), "ULINT": (0, (1 << 64) - 1), "LWORD": (0, (1 << 64) - 1),
}  # fmt: skip
_STRING = re.compile(r"^STRING(?:\((\d+)\))?$")
_NUMBER_UNIT = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


class ParamError(UserError):
    """A parameter name or value that does not fit the PLC's declaration."""


def comment_text(member: PlcMember) -> str:
    """The declaration's comment without its trailing ``[unit]``."""
    return re.sub(r"\s*\[[^\[\]]+\]\s*$", "", member.comment)


def coerce(member: PlcMember, value: Any, types: PlcTypeTable, where: str = "") -> ParamValue:
    """``value`` as the Python value of this member's type, or a ParamError saying what fits."""
    t = member.type_name.upper()
    name = where or member.name
    unit = unit_of(member.comment)
    in_unit = f" [{unit}]" if unit and unit != "-" else ""
    if t in _FLOATS:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ParamError(f"{name}: must be a number ({t}){in_unit}, got {value!r}")
        if not math.isfinite(value):
            raise ParamError(f"{name}: must be a finite number{in_unit}, got {value!r}")
        return float(value)
    if t in _INT_RANGES:
        lo, hi = _INT_RANGES[t]
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            raise ParamError(
                f"{name}: must be a whole number {lo}..{hi} ({t}){in_unit}, got {value!r}"
            )
        return int(value)
    if t == "BOOL":
        if not isinstance(value, bool):
            raise ParamError(f"{name}: must be true or false (BOOL), got {value!r}")
        return value
    m = _STRING.match(t)
    if m:
        length = int(m.group(1) or 80)
        if not isinstance(value, str) or len(value) > length or not value.isascii():
            raise ParamError(f"{name}: must be ASCII text of at most {length} characters")
        return value
    if member.type_name in types.enums:
        enum = types.enum(member.type_name)
        member_name = value
        if isinstance(value, str) and value.startswith(enum.name + "."):
            member_name = value[len(enum.name) + 1 :]  # qualified, as ST writes it
        if isinstance(member_name, str) and member_name in enum.values:
            return member_name
        hint = _closest(member_name, enum.values) if isinstance(member_name, str) else ""
        raise ParamError(
            f"{name}: {enum.name} has no member {value!r}{hint} (members: {', '.join(enum.values)})"
        )
    raise ParamError(f"{name}: type {member.type_name} cannot be set from the supervisor")


class ParamBlock(Mapping[str, ParamValue]):
    """One whole ``ST_Params`` block: every member, in declaration order, typed."""

    def __init__(self, types: PlcTypeTable, values: Mapping[str, ParamValue]) -> None:
        self.types = types
        self.struct: PlcStruct = types.struct(PARAMS_STRUCT)
        missing = [m.name for m in self.struct.members if m.name not in values]
        if missing:
            raise ParamError(f"parameter block lacks {', '.join(missing)}")
        self._values = {m.name: values[m.name] for m in self.struct.members}

    # ---- construction ----------------------------------------------------------------------
    @classmethod
    def defaults(cls, types: PlcTypeTable) -> ParamBlock:
        """The block as the PLC declares it (ST_Params' initial values). Needs a table read
        from the ``plc/`` sources: a target's data-type upload carries no initial values."""
        values: dict[str, ParamValue] = {}
        for m in types.struct(PARAMS_STRUCT).members:
            values[m.name] = _declared_default(m, types)
        return cls(types, values)

    @classmethod
    def from_plc(cls, types: PlcTypeTable, raw: Mapping[str, Any]) -> ParamBlock:
        """A block read from the PLC (enums as numbers). What the PLC holds is shown as it is:
        an undeclared enum number stays a number, a NaN stays NaN (the checks flag both)."""
        values: dict[str, ParamValue] = {}
        for m in types.struct(PARAMS_STRUCT).members:
            if m.name not in raw:
                raise ParamError(f"the PLC's block lacks {m.name}")
            v = raw[m.name]
            if m.type_name in types.enums and not isinstance(v, str):
                name = types.enum(m.type_name).name_of(int(v))
                values[m.name] = name if name in types.enum(m.type_name).values else int(v)
            elif m.type_name.upper() in _FLOATS and isinstance(v, float):
                values[m.name] = v
            else:
                values[m.name] = coerce(m, v, types)
        return cls(types, values)

    def with_values(self, changes: Mapping[str, Any], where: str = "") -> ParamBlock:
        """A copy with ``changes`` (names checked, values coerced to the declared types)."""
        values = dict(self._values)
        for name, value in changes.items():
            member = self.member(name, where)
            values[name] = coerce(member, value, self.types, f"{where}{name}")
        return ParamBlock(self.types, values)

    # ---- access ----------------------------------------------------------------------------
    def __getitem__(self, name: str) -> ParamValue:
        return self._values[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __repr__(self) -> str:
        return f"ParamBlock({self._values!r})"

    def member(self, name: str, where: str = "") -> PlcMember:
        for m in self.struct.members:
            if m.name == name:
                return m
        prefix = f"{where}{name}: " if where else ""
        raise ParamError(
            f"{prefix}{PARAMS_STRUCT} has no field {name!r}{_closest(name, self._values)}"
        )

    def number(self, name: str) -> float:
        """A numeric field as float (for checks and models)."""
        v = self._values[name]
        if isinstance(v, str):
            raise ParamError(f"{name} is not numeric")
        return float(v)

    def unit(self, name: str) -> str:
        return unit_of(self.member(name).comment) or ""

    def to_plc(self) -> dict[str, int | float | bool | str]:
        """Values to write to the PLC: enum members as their declared numbers."""
        out: dict[str, int | float | bool | str] = {}
        for m in self.struct.members:
            v = self._values[m.name]
            if m.type_name in self.types.enums and isinstance(v, str):
                out[m.name] = self.types.enum(m.type_name).value_of(v)
            else:
                out[m.name] = v
        return out

    # ---- presentation ----------------------------------------------------------------------
    def rows(self) -> list[dict[str, Any]]:
        """name, value, unit, comment per field (what ``params show --json`` prints)."""
        return [
            {"name": m.name, "value": self._values[m.name],
             "unit": unit_of(m.comment) or "", "comment": comment_text(m)}
            for m in self.struct.members
        ]  # fmt: skip

    def table(self) -> str:
        """A printable table: name, value, unit, comment."""
        rows = [(r["name"], format_value(r["value"]), r["unit"], r["comment"]) for r in self.rows()]
        return _columns([("name", "value", "unit", "comment"), *rows])


@dataclass(frozen=True)
class ParamChange:
    name: str
    old: ParamValue
    new: ParamValue
    unit: str


def diff_blocks(old: ParamBlock, new: ParamBlock) -> list[ParamChange]:
    """The fields whose values differ, in declaration order."""
    return [
        ParamChange(name, old[name], new[name], new.unit(name))
        for name in new
        if old[name] != new[name] or type(old[name]) is not type(new[name])
    ]


def format_diff(changes: Iterable[ParamChange]) -> str:
    rows = [(c.name, format_value(c.old), format_value(c.new), c.unit) for c in changes]
    return _columns([("name", "from", "to", "unit"), *rows]) if rows else "no differences"


def parse_assignments(texts: Iterable[str], block: ParamBlock) -> dict[str, ParamValue]:
    """``NAME=VALUE`` texts as typed values. A number may carry its declared unit
    (``fForceDesired=12N``, ``fDelta=-0.02 m/s``); any other unit is refused, never converted."""
    out: dict[str, ParamValue] = {}
    for text in texts:
        name, sep, raw = text.partition("=")
        name, raw = name.strip(), raw.strip()
        if not sep or not name or not raw:
            raise ParamError(f"{text!r}: write NAME=VALUE, e.g. fForceDesired=12")
        member = block.member(name)
        out[name] = coerce(member, _literal(member, raw, block.types), block.types)
    return out


def _literal(member: PlcMember, raw: str, types: PlcTypeTable) -> Any:
    t = member.type_name.upper()
    if member.type_name in types.enums or _STRING.match(t):
        return raw.strip("'\"") if _STRING.match(t) else raw
    if t == "BOOL":
        low = raw.lower()
        if low in ("true", "1"):
            return True
        if low in ("false", "0"):
            return False
        raise ParamError(f"{member.name}: must be TRUE or FALSE, got {raw!r}")
    m = _NUMBER_UNIT.match(raw)
    if not m:
        raise ParamError(f"{member.name}: {raw!r} is not a number")
    number, unit = m.group(1), m.group(2)
    declared = unit_of(member.comment) or ""
    declared = "" if declared == "-" else declared
    if unit and unit.replace(" ", "") != declared.replace(" ", ""):
        if declared:
            allowed = f"is in {declared} (write {number} or {number}{declared})"
        else:
            allowed = f"takes no unit (write {number})"
        raise ParamError(f"{member.name}: unit {unit!r} is not accepted; {member.name} {allowed}")
    if t in _INT_RANGES:
        if not re.fullmatch(r"[-+]?\d+", number):
            raise ParamError(f"{member.name}: must be a whole number, got {number!r}")
        return int(number)
    return float(number)


def _declared_default(m: PlcMember, types: PlcTypeTable) -> ParamValue:
    t = m.type_name.upper()
    text = m.default
    if m.type_name in types.enums:
        enum = types.enum(m.type_name)
        if text is None:  # no initial value: the member with value 0, as the PLC starts
            return enum.name_of(0)
        return str(coerce(m, text, types, f"{PARAMS_STRUCT}.{m.name} default"))
    if text is None:
        return False if t == "BOOL" else ("" if _STRING.match(t) else 0.0 if t in _FLOATS else 0)
    return coerce(m, _literal(m, text, types), types, f"{PARAMS_STRUCT}.{m.name} default")


def format_value(v: ParamValue) -> str:
    if isinstance(v, float):
        return format(v, ".10g")
    return str(v).upper() if isinstance(v, bool) else str(v)


def _columns(rows: list[tuple[str, ...]]) -> str:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]) - 1)]
    lines = ["  ".join([*(c.ljust(w) for c, w in zip(r, widths, strict=False)), r[-1]]).rstrip()
             for r in rows]  # fmt: skip
    return "\n".join(lines)


def _closest(name: str, choices: Iterable[str]) -> str:
    match = difflib.get_close_matches(name, list(choices), n=1, cutoff=0.6)
    if not match:
        low = {c.lower(): c for c in choices}
        match = [low[name.lower()]] if name.lower() in low else []
    return f" (did you mean {match[0]!r}?)" if match else ""


__all__ = [
    "PARAMS_STRUCT",
    "ParamBlock",
    "ParamChange",
    "ParamError",
    "ParamValue",
    "coerce",
    "comment_text",
    "diff_blocks",
    "format_diff",
    "format_value",
    "parse_assignments",
]
