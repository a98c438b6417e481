"""The libraries the soft PLC provides: Tc2_Standard, Tc2_System (every project gets them),
Tc2_Utilities' common string/number/time functions, Tc2_MC2's axis types with MC_Power,
MC_Reset and the simple motion blocks on a simulated axis, Tc2_EtherCAT's DC-time functions and
Tc3_Module's result codes (ST text in ``lib/``, Python bodies here). No I/O: the clock they read
is the runtime's simulated time, and ADSLOGSTR's messages stay in the runtime's library state."""

from __future__ import annotations

import datetime as dt
import math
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


FILETIME_START_100NS = (
    int((dt.datetime(2026, 1, 1) - dt.datetime(1601, 1, 1)).total_seconds()) * 10_000_000
)


def _cpu_counter(rt: Any, inst: Any) -> None:
    ticks = int(rt.time_ns) // 100
    inst.cpuCntLoDW, inst.cpuCntHiDW = ticks & 0xFFFFFFFF, (ticks >> 32) & 0xFFFFFFFF


def _system_time_100ns(rt: Any) -> int:
    return FILETIME_START_100NS + int(rt.time_ns) // 100


def _system_time(rt: Any, inst: Any) -> None:
    t = _system_time_100ns(rt)
    inst.timeLoDW, inst.timeHiDW = t & 0xFFFFFFFF, (t >> 32) & 0xFFFFFFFF


def _adslog(rt: Any, mask: int, fmt: str, arg: Any, conv: str) -> int:
    """TwinCAT replaces the first %s / %d / %f of the format with the argument."""
    text = fmt
    for spec in ("%s", "%d", "%f"):
        if spec in text:
            shown = f"{arg:f}" if conv == "f" else str(arg)
            text = text.replace(spec, shown, 1)
            break
    rt.library_state("Tc2_System").setdefault("log", []).append((int(mask), text))
    return 0


def _system() -> Library:
    lib = Library("Tc2_System", sources=[("tc2_system.st", _lib_text("tc2_system.st"))])
    lib.function("GETCURTASKINDEXEX", context=True)(_task_index)
    lib.function_block("GETCPUCOUNTER", context=True)(_cpu_counter)
    lib.function_block("GETSYSTEMTIME", context=True)(_system_time)
    lib.function("F_GetSystemTime", context=True)(_system_time_100ns)
    lib.function("ADSLOGSTR", context=True)(lambda rt, m, f, a: _adslog(rt, m, f, a, "s"))
    lib.function("ADSLOGDINT", context=True)(lambda rt, m, f, a: _adslog(rt, m, f, a, "d"))
    lib.function("ADSLOGLREAL", context=True)(lambda rt, m, f, a: _adslog(rt, m, f, a, "f"))
    return lib


def _radix(value: int, base: int, digits: int, lower: bool = False) -> str:
    text = {16: f"{value:X}", 10: f"{value:d}", 2: f"{value:b}"}[base]
    text = text.rjust(max(0, min(digits, 255)), "0")
    return text.lower() if lower else text


def _fmtstr(value: float, precision: int, round_: bool) -> str:
    """LREAL_TO_FMTSTR: ``precision`` decimals, rounded or cut off."""
    p = max(0, min(int(precision), 15))
    if not round_:
        scale = 10**p
        value = math.trunc(value * scale) / scale
    return f"{value:.{p}f}"


def _timestruct_text(t: Any) -> str:
    return (
        f"{t.wYear:04d}-{t.wMonth:02d}-{t.wDay:02d}-{t.wHour:02d}:{t.wMinute:02d}:"
        f"{t.wSecond:02d}.{t.wMilliseconds:03d}"
    )


def _utilities() -> Library:
    lib = Library("Tc2_Utilities", sources=[("tc2_utilities.st", _lib_text("tc2_utilities.st"))])
    lib.function("F_ToLCase")(lambda s: s.lower())
    lib.function("F_ToUCase")(lambda s: s.upper())
    lib.function("F_LTrim")(lambda s: s.lstrip(" "))
    lib.function("F_RTrim")(lambda s: s.rstrip(" "))
    for name in ("BYTE_TO_HEXSTR", "WORD_TO_HEXSTR", "DWORD_TO_HEXSTR"):
        lib.function(name)(lambda v, n, lo: _radix(v, 16, n, lo))
    lib.function("DWORD_TO_DECSTR")(lambda v, n: _radix(v, 10, n))
    lib.function("DWORD_TO_BINSTR")(lambda v, n: _radix(v, 2, n))
    lib.function("LREAL_TO_FMTSTR")(_fmtstr)
    lib.function("SYSTEMTIME_TO_STRING")(_timestruct_text)
    return lib


def builtin_libraries() -> list[Library]:
    std = Library(
        "Tc2_Standard",
        sources=[("tc2_standard.st", _lib_text("tc2_standard.st"))],
        aliases=["Standard"],
    )
    return [std, _system()]


def _ethercat() -> Library:
    lib = Library("Tc2_EtherCAT", sources=[("tc2_ethercat.st", _lib_text("tc2_ethercat.st"))])
    for name in ("F_GetCurDcTaskTime64", "F_GetCurDcTickTime64", "F_GetActualDcTime64"):
        lib.function(name, context=True)(dc_time_ns)
    lib.function("DCTIME64_TO_STRING")(dctime64_to_string)
    return lib


register_library(_ethercat, name="Tc2_EtherCAT")
register_library(_utilities, name="Tc2_Utilities")
register_library(
    Library(
        "Tc2_MC2",
        sources=[(f, _lib_text(f)) for f in ("tc2_mc2.st", "tc2_mc2_motion.st")],
    )
)
register_library(Library("Tc3_Module", sources=[("tc3_module.st", _lib_text("tc3_module.st"))]))
