"""What a PLC program declares, as a client needs it: enums, structs with their byte layout.

Pure data, no I/O. ``drivers.ads_session`` fills a ``PlcTypeTable`` from the target's data-type
upload (ADS 0xF00E); ``cellctl.declarations`` fills one from the ``plc/`` sources. Either way the
supervisor takes names, types, layouts and enum values from here, never from a hand-kept copy.
Type names are as TwinCAT spells them (``LREAL``, ``UDINT``, ``BOOL``, ``STRING(31)``,
``E_CellState``, ``ST_Sample``); offsets and sizes are in bytes.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class PlcEnum:
    """An enumeration: its base type (``INT`` unless declared otherwise) and member values."""

    name: str
    base_type: str
    values: dict[str, int]
    comments: dict[str, str] = field(default_factory=dict)  # member -> its declared comment

    def value_of(self, member: str) -> int:
        try:
            return self.values[member]
        except KeyError:
            raise KeyError(
                f"{self.name}.{member} is not declared (members: {', '.join(self.values)})"
            ) from None

    def name_of(self, value: int) -> str:
        """The member with this value, or the number itself when none has it."""
        for member, v in self.values.items():
            if v == value:
                return member
        return str(value)


@dataclass(frozen=True)
class PlcMember:
    """One member of a struct: where it lies and what it is."""

    name: str
    type_name: str
    offset: int
    size: int
    comment: str = ""  # the declaration's comment, e.g. "desired contact force F_d [N]"
    default: str | None = None  # the declared initial value as written in ST, if any


@dataclass(frozen=True)
class PlcStruct:
    """A struct (DUT) with its members in declaration order."""

    name: str
    size: int
    members: tuple[PlcMember, ...]

    def member(self, name: str) -> PlcMember:
        for m in self.members:
            if m.name == name:
                return m
        raise KeyError(f"{self.name} has no member {name!r}")


@dataclass
class PlcTypeTable:
    """The enums and structs of one PLC program, by name."""

    enums: dict[str, PlcEnum] = field(default_factory=dict)
    structs: dict[str, PlcStruct] = field(default_factory=dict)

    def enum(self, name: str) -> PlcEnum:
        try:
            return self.enums[name]
        except KeyError:
            raise KeyError(f"the PLC program declares no enum {name!r}") from None

    def struct(self, name: str) -> PlcStruct:
        try:
            return self.structs[name]
        except KeyError:
            raise KeyError(f"the PLC program declares no struct {name!r}") from None
