"""The I/O map: links between plant signals and the PLC program's process image, as TwinCAT links.

On the real cell TwinCAT links each ``AT %I*`` / ``AT %Q*`` variable to a channel of an EtherCAT
drive or of the sensor's input assembly. Here a YAML file (``config/io/*.yaml``) lists the same
links, ``{plant: axis1.statusword, plc: 'GVL_IO.aAxisIn[1].nStatusword'}``, and the direction
follows from the plant signal: drive feedback, sensor values and the E-stop chain go to the PLC
(``%I*`` variables), drive commands come from it (``%Q*`` variables).

Binding resolves every link once. With the runtime's program model, it checks what TwinCAT
checks when linking (the variable is in the process image, in the channel's direction, with the
channel's size) and resolves the variable to its place in the runtime's ``instances`` (declared
names, flat array indexes, as ``fakes.softplc.model`` documents the values), so a cycle's copy
is one generated function of plain attribute assignments. Without a model it goes through
``Runtime.accessor(name)`` (getter/setter closures) instead.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from fakes.config import ConfigError, read_yaml
from fakes.plant import Plant
from fakes.softplc import model as m
from fakes.softplc.access import locate
from fakes.softplc.typesys import unalias

# Plant signal name -> IEC type of the channel (what a linked variable's size must match).
_FT_CHANNELS = {
    "fx": "DINT",
    "fy": "DINT",
    "fz": "DINT",
    "tx": "DINT",
    "ty": "DINT",
    "tz": "DINT",
    "status": "UDINT",
    "sample_counter": "UDINT",
}
_AXIS_IN = {  # drive TxPDO -> PLC %I*
    "statusword": "UINT",
    "mode_display": "SINT",
    "position": "DINT",
    "velocity": "DINT",
    "error_code": "UINT",
}
_AXIS_OUT = {  # PLC %Q* -> drive RxPDO
    "controlword": "UINT",
    "mode_of_operation": "SINT",
    "target_velocity": "DINT",
}
_AXIS_RE = re.compile(r"^axis([1-9][0-9]*)\.([a-z_]+)$")


class IoMapError(ConfigError):
    """An I/O link is invalid (unknown signal or variable, wrong direction, size mismatch)."""


class AccessorRuntime(Protocol):
    """What the I/O map needs of the soft PLC runtime."""

    def accessor(self, name: str) -> tuple[Callable[[], Any], Callable[[Any], None]]: ...


@dataclass(frozen=True)
class Link:
    plant: str  # plant signal, e.g. "axis3.target_velocity"
    plc: str  # PLC variable path, e.g. "GVL_IO.aAxisOut[3].nTargetVelocity"
    where: str  # "file: links[7]" for error messages


@dataclass(frozen=True)
class Channel:
    """A resolved plant signal: the record holding it and the attribute name."""

    record: object
    attribute: str
    iec_type: str
    to_plc: bool


def plant_channel(plant: Plant, signal: str) -> Channel:
    """Resolve a plant signal name to its record and attribute; ValueError if unknown."""
    if signal == "estop_ok":
        return Channel(plant.outputs, "estop_ok", "BOOL", True)
    if signal.startswith("ft."):
        name = signal[3:]
        if name in _FT_CHANNELS:
            return Channel(plant.outputs.ft, name, _FT_CHANNELS[name], True)
    match = _AXIS_RE.match(signal)
    if match:
        axis, name = int(match.group(1)), match.group(2)
        if 1 <= axis <= len(plant.drives):
            if name in _AXIS_IN:
                return Channel(plant.outputs.axes[axis - 1], name, _AXIS_IN[name], True)
            if name in _AXIS_OUT:
                return Channel(plant.inputs.axes[axis - 1], name, _AXIS_OUT[name], False)
    n = len(plant.drives)
    raise ValueError(
        f"unknown plant signal {signal!r}; signals: estop_ok, "
        f"ft.<{'|'.join(_FT_CHANNELS)}>, axis<1..{n}>.<{'|'.join(_AXIS_IN)}> (to the PLC), "
        f"axis<1..{n}>.<{'|'.join(_AXIS_OUT)}> (from the PLC)"
    )


class IoMap:
    """A list of links, loaded from YAML or a mapping; ``bind`` makes it executable."""

    def __init__(self, links: list[Link], source: str = "<io map>") -> None:
        self.links = links
        self.source = source

    @classmethod
    def from_file(cls, path: str | Path) -> IoMap:
        return cls.from_mapping(read_yaml(Path(path)), str(path))

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], source: str = "<io map>") -> IoMap:
        unknown = set(data) - {"links"}
        if unknown:
            raise IoMapError(f"{source}: {sorted(unknown)[0]}: unknown key; allowed: links")
        raw = data.get("links")
        if not isinstance(raw, list):
            raise IoMapError(f"{source}: links: expected a list of {{plant, plc}} mappings")
        links = []
        for i, item in enumerate(raw):
            where = f"{source}: links[{i}]"
            if not isinstance(item, Mapping) or set(item) != {"plant", "plc"}:
                raise IoMapError(f"{where}: expected a mapping with exactly 'plant' and 'plc'")
            if not all(isinstance(item[k], str) for k in ("plant", "plc")):
                raise IoMapError(f"{where}: 'plant' and 'plc' must be strings")
            links.append(Link(item["plant"], item["plc"], where))
        return cls(links, source)

    def bind(self, runtime: AccessorRuntime, plant: Plant, direct: bool = True) -> BoundIoMap:
        """Resolve every link against a runtime and a plant; raises IoMapError on a bad link.

        With a program model, each variable is checked as TwinCAT checks a link. With the
        model and the runtime's ``instances`` (and ``direct``), the copy reads and writes the
        instance attributes themselves, as the PLC code does: the plant's values are in range by
        construction, so the range check of ``Runtime.accessor``'s setter is not needed each
        cycle. Otherwise the copy goes through ``Runtime.accessor``.
        """
        model: m.ProgramModel | None = getattr(runtime, "model", None)
        instances = getattr(runtime, "instances", None)
        to_plc: list[_Entry] = []
        to_plant: list[_Entry] = []
        seen_vars: dict[str, str] = {}
        driven: dict[str, str] = {}
        for link in self.links:
            try:
                channel = plant_channel(plant, link.plant)
            except ValueError as exc:
                raise IoMapError(f"{link.where}: {exc}") from None
            key = link.plc.lower()  # ST names are case-insensitive
            if key in seen_vars:
                raise IoMapError(f"{link.where}: {link.plc} is already linked ({seen_vars[key]})")
            seen_vars[key] = link.where
            if not channel.to_plc:
                if link.plant in driven:
                    raise IoMapError(
                        f"{link.where}: {link.plant} is already driven ({driven[link.plant]})"
                    )
                driven[link.plant] = link.where
            entry: _Entry | None = None
            if model is not None:
                root_name, py_path = _check_variable(model, link, channel)
                if direct and isinstance(instances, Mapping) and root_name in instances:
                    entry = _Entry(instances[root_name], py_path, channel)
            if entry is None:
                try:
                    getter, setter = runtime.accessor(link.plc)
                except (KeyError, ValueError, TypeError) as exc:
                    raise IoMapError(f"{link.where}: no PLC variable {link.plc!r}: {exc}") from None
                entry = _Entry(setter if channel.to_plc else getter, None, channel)
            (to_plc if channel.to_plc else to_plant).append(entry)
        return BoundIoMap(to_plc, to_plant)


@dataclass(frozen=True)
class _Entry:
    """One bound link: an accessor (``py_path`` None) or a root instance and a Python path."""

    target: Any  # accessor setter/getter, or the GVL/PROGRAM instance
    py_path: str | None  # e.g. ".aAxisIn[0].nStatusword" below the instance
    channel: Channel

    def to_plc_line(self, i: int) -> str:
        value = f"r{i}.{self.channel.attribute}"
        return f"a{i}({value})" if self.py_path is None else f"a{i}{self.py_path} = {value}"

    def to_plant_line(self, i: int) -> str:
        source = f"a{i}()" if self.py_path is None else f"a{i}{self.py_path}"
        return f"r{i}.{self.channel.attribute} = {source}"


class BoundIoMap:
    """The links of one runtime and one plant, ready to copy each cycle.

    The two copy functions are generated once as straight-line code (one statement per link,
    records, instances and accessors bound as defaults). Attribute names and paths come from the
    fixed channel tables above and from the program model's declarations (identifiers and
    integer indexes only), never as text from the YAML.
    """

    def __init__(self, to_plc: list[_Entry], to_plant: list[_Entry]) -> None:
        self._to_plc = to_plc
        self._to_plant = to_plant
        self.direct_count = sum(e.py_path is not None for e in to_plc + to_plant)
        self.plant_to_plc: Callable[[], None] = _compile(
            "plant_to_plc", [e.to_plc_line(i) for i, e in enumerate(to_plc)], to_plc
        )
        self.plc_to_plant: Callable[[], None] = _compile(
            "plc_to_plant", [e.to_plant_line(i) for i, e in enumerate(to_plant)], to_plant
        )

    @property
    def link_count(self) -> int:
        return len(self._to_plc) + len(self._to_plant)


def _compile(name: str, lines: list[str], entries: list[_Entry]) -> Callable[[], None]:
    """Generate ``def name(a0=..., r0=..., ...): <lines>`` with the links bound as defaults."""
    params = ", ".join(
        f"a{i}=_e[{i}].target, r{i}=_e[{i}].channel.record" for i in range(len(entries))
    )
    body = "\n".join(f"    {line}" for line in lines) or "    pass"
    source = f"def {name}({params}):\n{body}\n"
    namespace: dict[str, Any] = {"_e": entries}
    exec(compile(source, f"<io map {name}>", "exec"), namespace)
    fn: Callable[[], None] = namespace[name]
    return fn


def _check_variable(model: m.ProgramModel, link: Link, channel: Channel) -> tuple[str, str]:
    """Check that the variable exists in the process image, in the channel's direction, at its
    size; return the declared name of its GVL/PROGRAM and its Python path below that instance.
    """
    try:
        where = locate(model, link.plc)
    except KeyError as exc:
        raise IoMapError(f"{link.where}: {exc.args[0]}") from None
    decl = where.decl
    want = "%I" if channel.to_plc else "%Q"
    if not (decl.location or "").upper().startswith(want):
        kind = "an input (AT %I*)" if channel.to_plc else "an output (AT %Q*)"
        raise IoMapError(
            f"{link.where}: {where.root}.{decl.name} must be {kind} to link {link.plant}, "
            f"it is {'AT ' + decl.location if decl.location else 'not in the process image'}"
        )
    t = unalias(where.type)
    size = _size(t)
    expected = m.ELEMENTARY[channel.iec_type].size
    if size < 0:
        raise IoMapError(
            f"{link.where}: {link.plc} is {m.type_name(t)}: a channel links to one "
            f"{channel.iec_type} member, not to a whole structure or array"
        )
    if size != expected:
        raise IoMapError(
            f"{link.where}: {link.plc} is {m.type_name(t)} ({size} bytes); "
            f"{link.plant} is {channel.iec_type} ({expected} bytes)"
        )
    return where.root, where.python_path


def _size(t: m.DataType) -> int:
    if isinstance(t, m.ElementaryType):
        return t.size
    if isinstance(t, m.EnumType):
        return t.base.size
    return -1  # a struct or array cannot link to a single channel
