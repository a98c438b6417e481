"""Which library declares a name the project uses but nothing declares: for load errors like
``unknown name F_ToLCase; missing library Tc2_Utilities?``.

Two sources: the ST text of the libraries the soft PLC provides (a project may simply not
reference them), and a list of well-known names of Beckhoff libraries the soft PLC does not
provide. Reads only the library texts in ``lib/`` through the library registry.
"""

from __future__ import annotations

import re
from functools import cache

from fakes.softplc.library import registered_names, resolve_library

_DECLARED = re.compile(
    r"^\s*(?:FUNCTION_BLOCK|FUNCTION|PROGRAM|INTERFACE|TYPE)\s+([A-Za-z_][A-Za-z0-9_]*)"
    r"|^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:AT\s+%\S+\s*)?:",
    re.MULTILINE,
)

# Names of libraries the soft PLC has no subset of (or whose subset leaves these out)
_ELSEWHERE: dict[str, tuple[str, ...]] = {
    "Tc2_MC2": (
        "MC_Stop", "MC_Halt", "MC_Home", "MC_MoveAbsolute",
        "MC_MoveRelative", "MC_MoveAdditive", "MC_MoveVelocity", "MC_MoveModulo", "MC_Jog",
        "MC_ReadStatus", "MC_ReadActualPosition", "MC_ReadActualVelocity", "MC_ReadAxisError",
        "MC_SetPosition", "MC_GearIn", "MC_GearOut", "E_HomingMode",
    ),
    "Tc2_System": (
        "FB_FileOpen", "FB_FileClose", "FB_FileRead", "FB_FileWrite", "FB_FileGets",
        "FB_FilePuts", "FB_FileDelete", "NT_GetTime", "ADSREAD", "ADSWRITE", "ADSRDWRT",
        "FW_NoOfByte", "PVOID",
    ),
    "Tc2_Utilities": (
        "FB_FormatString", "FB_LocalSystemTime", "NT_StartProcess", "FB_GetLocalAmsNetId",
        "FB_MemRingBuffer", "F_FormatArgToStr", "FILETIME_TO_SYSTEMTIME", "FB_CSVMemBufferReader",
    ),
    "Tc2_EtherCAT": (
        "FB_EcCoeSdoRead", "FB_EcCoeSdoWrite", "FB_EcGetSlaveState", "FB_EcGetAllSlaveAddr",
    ),
    "Tc3_JsonXml": ("FB_JsonSaxWriter", "FB_JsonSaxReader", "FB_JsonDomParser", "FB_XmlDomParser"),
    "Tc3_EventLogger": ("FB_TcMessage", "FB_TcAlarm", "FB_ListenerBase2", "I_TcEventBase"),
    "Tc2_TcpIp": ("FB_SocketConnect", "FB_SocketClose", "FB_SocketSend", "FB_SocketReceive"),
    "Tc2_SerialCom": ("SerialLineControl", "ComBuffer", "SendString", "ReceiveString"),
}  # fmt: skip


@cache
def _provided() -> dict[str, str]:
    """Lower-case name -> the provided library whose ST text declares it."""
    out: dict[str, str] = {}
    for key in registered_names():
        lib = resolve_library(key)
        if lib is None:
            continue
        for _file, text in lib.sources:
            for m in _DECLARED.finditer(text):
                out.setdefault((m.group(1) or m.group(2)).lower(), lib.name)
    return out


@cache
def _elsewhere() -> dict[str, str]:
    return {n.lower(): lib for lib, names in _ELSEWHERE.items() for n in names}


def missing_library_hint(name: str) -> str | None:
    """``missing library X? ...`` for a name only a library declares, else None."""
    key = name.split(".")[-1].lower()
    lib = _provided().get(key)
    if lib is not None:
        return f'missing library {lib}? add <PlaceholderReference Include="{lib}"> to the .plcproj'
    lib = _elsewhere().get(key)
    if lib is not None:
        if resolve_library(lib) is not None:
            return f"{name} is part of {lib}; the soft PLC's subset of {lib} does not provide it"
        return f"missing library {lib}? the soft PLC has no {lib}"
    return None
