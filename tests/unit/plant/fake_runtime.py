"""A stand-in for the soft PLC runtime: the cell's process image and a Python 'PLC program'.

It offers what the I/O map and the cell use of ``fakes.softplc.Runtime`` (``accessor``, ``run``,
``read``, ``write``, ``model`` with the GVL_IO declarations, ``cycle_count``, ``time_ns``), so the
plumbing can be tested without compiling Structured Text. The program does what the ST fixture
project under tests/fixtures/cell/ does: bring the three CiA 402 drives to "operation enabled",
then lower z at 20 mm/s until the tared normal force exceeds 5 N.
"""

from __future__ import annotations

from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

from fakes.softplc import model as m

E = m.ELEMENTARY


def _struct(name: str, members: list[tuple[str, str]]) -> m.StructType:
    return m.StructType(name, [m.VarDecl(n, E[t]) for n, t in members], pack_mode=1)


ST_FT_INPUT = _struct(
    "ST_FtInput",
    [(n, "DINT") for n in ("nFx", "nFy", "nFz", "nTx", "nTy", "nTz")]
    + [("nStatus", "UDINT"), ("nSampleCounter", "UDINT")],
)
ST_CIA402_IN = _struct(
    "ST_Cia402In",
    [
        ("nStatusword", "UINT"),
        ("nModeDisplay", "SINT"),
        ("nPosition", "DINT"),
        ("nVelocity", "DINT"),
        ("nErrorCode", "UINT"),
    ],
)
ST_CIA402_OUT = _struct(
    "ST_Cia402Out",
    [("nControlword", "UINT"), ("nModeOfOperation", "SINT"), ("nTargetVelocity", "DINT")],
)


def cell_model(cycle_time_us: int = 1000) -> m.ProgramModel:
    gvl = m.GlobalList(
        "GVL_IO",
        [
            m.VarDecl("stFtIn", ST_FT_INPUT, m.VarSection.GLOBAL, location="%I*"),
            m.VarDecl(
                "aAxisIn", m.ArrayType(ST_CIA402_IN, [(1, 3)]), m.VarSection.GLOBAL, location="%I*"
            ),
            m.VarDecl(
                "aAxisOut",
                m.ArrayType(ST_CIA402_OUT, [(1, 3)]),
                m.VarSection.GLOBAL,
                location="%Q*",
            ),
            m.VarDecl("bEStopOk", E["BOOL"], m.VarSection.GLOBAL, location="%I*"),
            m.VarDecl("nNotLinked", E["DINT"], m.VarSection.GLOBAL),
        ],
        qualified_only=True,
    )
    types: dict[str, m.DataType] = {t.name: t for t in (ST_FT_INPUT, ST_CIA402_IN, ST_CIA402_OUT)}
    return m.ProgramModel(
        "Fixture", types, [gvl], [], [m.TaskConfig("PlcTask", cycle_time_us, 20, ["MAIN"])]
    )


def _instance(st: m.StructType) -> SimpleNamespace:
    return SimpleNamespace(**{d.name: (False if d.type is E["BOOL"] else 0) for d in st.members})


class FakeRuntime:
    """Process image as Python objects, like the soft PLC's instances, and a fixed program."""

    target_velocity = -200_000  # -20 mm/s [increments/s]

    def __init__(self, cycle_time_us: int = 1000) -> None:
        self.model = cell_model(cycle_time_us)
        self.cycle_us = cycle_time_us
        io = SimpleNamespace(
            stFtIn=_instance(ST_FT_INPUT),
            aAxisIn=[_instance(ST_CIA402_IN) for _ in range(3)],
            aAxisOut=[_instance(ST_CIA402_OUT) for _ in range(3)],
            bEStopOk=False,
            nNotLinked=0,
        )
        self.main = SimpleNamespace(nCycle=0, fFz=0.0, fTare=0.0, bContact=False, bAllEnabled=False)
        self.instances = {"GVL_IO": io, "MAIN": self.main}
        self.cycle_count = 0
        self.time_ns = 0

    # ---- name access (a subset of the runtime's path syntax: a.b[i].c) -----------------------
    def _holder(self, name: str) -> tuple[Any, Any]:
        parts = name.replace("[", ".[").split(".")
        obj: Any = self.instances[parts[0]]
        steps = parts[1:]
        for i, part in enumerate(steps):
            key: Any = int(part[1:-1]) - 1 if part.startswith("[") else part
            if i == len(steps) - 1:
                return obj, key
            obj = obj[key] if isinstance(key, int) else getattr(obj, key)
        raise KeyError(name)

    def accessor(self, name: str) -> tuple[Callable[[], Any], Callable[[Any], None]]:
        try:
            holder, key = self._holder(name)
            if isinstance(key, int):
                if key < 0:
                    raise IndexError(key)
                _ = holder[key]  # validates the index now, not in the first cycle
                return (lambda: holder[key]), (lambda v: holder.__setitem__(key, v))
            getattr(holder, key)
        except (AttributeError, IndexError) as exc:
            raise KeyError(name) from exc
        return (lambda: getattr(holder, key)), (lambda v: setattr(holder, key, v))

    def read(self, name: str) -> Any:
        return self.accessor(name)[0]()

    def write(self, name: str, value: Any) -> None:
        self.accessor(name)[1](value)

    # ---- the program ----------------------------------------------------------------------
    def run(self, cycles: int = 1) -> None:
        for _ in range(cycles):
            self._cycle()
            self.cycle_count += 1
            self.time_ns += self.cycle_us * 1000

    def _cycle(self) -> None:
        io = self.instances["GVL_IO"]
        main = self.main
        main.nCycle += 1
        all_enabled = True
        for axis_in, axis_out in zip(io.aAxisIn, io.aAxisOut, strict=True):
            sw = axis_in.nStatusword
            axis_out.nModeOfOperation = 9
            if sw & 0x4F == 0x08:
                axis_out.nControlword = 0 if axis_out.nControlword == 0x80 else 0x80
            elif sw & 0x4F == 0x40:
                axis_out.nControlword = 0x06
            elif sw & 0x6F == 0x21:
                axis_out.nControlword = 0x07
            elif sw & 0x6F == 0x23:
                axis_out.nControlword = 0x0F
            if sw & 0x6F != 0x27:
                all_enabled = False
            axis_out.nTargetVelocity = 0
        raw = io.stFtIn.nFz / 1e6
        if main.nCycle == 5:
            main.fTare = raw
        main.fFz = raw - main.fTare
        if main.fFz > 5.0:
            main.bContact = True
        main.bAllEnabled = all_enabled
        if all_enabled and not main.bContact and io.bEStopOk:
            io.aAxisOut[2].nTargetVelocity = self.target_velocity
