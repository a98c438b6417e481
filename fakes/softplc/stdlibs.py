"""The libraries the soft PLC provides: Tc2_Standard, Tc2_System (every project gets them),
Tc2_EtherCAT's DC-time functions and Tc3_Module's result codes (ST text in ``lib/``, Python
bodies here). Pure functions; the clock they read is the runtime's simulated time."""

from __future__ import annotations

import datetime as dt
from importlib import resources
from typing import Any

from fakes.softplc.library import Library, register_library

# DC time counts ns from 2000-01-01; the soft PLC starts at 2026-01-01 so that time stamps read
# like real ones (and stay the same from run to run)
DC_EPOCH = dt.datetime(2000, 1, 1)
DC_START_NS = int((dt.datetime(2026, 1, 1) - DC_EPOCH).total_seconds()) * 1_000_000_000


def _lib_text(name: str) -> str:
    return resources.files("fakes.softplc").joinpath("lib", name).read_text(encoding="utf-8")


def _task_index(rt: Any) -> int:
    return int(rt.current_task_index)


def dc_time_ns(rt: Any) -> int:
    """The DC time of the current task cycle (ns since 2000-01-01)."""
    return DC_START_NS + int(rt.time_ns)


def dctime64_to_string(ns: int) -> str:
    """TwinCAT's 'YYYY-MM-DD-hh:mm:ss.nnnnnnnnn'."""
    t = DC_EPOCH + dt.timedelta(seconds=ns // 1_000_000_000)
    return f"{t:%Y-%m-%d-%H:%M:%S}.{ns % 1_000_000_000:09d}"


def builtin_libraries() -> list[Library]:
    std = Library(
        "Tc2_Standard",
        sources=[("tc2_standard.st", _lib_text("tc2_standard.st"))],
        aliases=["Standard"],
    )
    system = Library("Tc2_System", sources=[("tc2_system.st", _lib_text("tc2_system.st"))])
    system.function("GETCURTASKINDEXEX", context=True)(_task_index)
    return [std, system]


def _ethercat() -> Library:
    lib = Library("Tc2_EtherCAT", sources=[("tc2_ethercat.st", _lib_text("tc2_ethercat.st"))])
    for name in ("F_GetCurDcTaskTime64", "F_GetCurDcTickTime64", "F_GetActualDcTime64"):
        lib.function(name, context=True)(dc_time_ns)
    lib.function("DCTIME64_TO_STRING")(dctime64_to_string)
    return lib


register_library(_ethercat, name="Tc2_EtherCAT")
register_library(Library("Tc3_Module", sources=[("tc3_module.st", _lib_text("tc3_module.st"))]))
