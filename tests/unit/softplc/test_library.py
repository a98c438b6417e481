"""The library mechanism: ST declarations with Python implementations, resolved by reference."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from fakes.softplc import Library, PlcLoadError, load_project
from tests.unit.softplc.stproj import Pou, write_project

LIB_ST = """FUNCTION F_Twice : DINT
VAR_INPUT
    nIn : DINT;
END_VAR
END_FUNCTION

FUNCTION F_Split : BOOL
VAR_INPUT
    nIn : DINT;
END_VAR
VAR_OUTPUT
    nHi : DINT;
    nLo : DINT;
END_VAR
END_FUNCTION

FUNCTION_BLOCK FB_Stamp
VAR_INPUT
    bTrigger : BOOL;
END_VAR
VAR_OUTPUT
    nStampNs : ULINT;
    nCount : UDINT;
END_VAR
END_FUNCTION_BLOCK

FUNCTION_BLOCK FB_StHalf
VAR_INPUT
    fIn : LREAL;
END_VAR
VAR_OUTPUT
    fOut : LREAL;
END_VAR
fOut := fIn / 2.0;
END_FUNCTION_BLOCK
"""


def make_lib() -> Library:
    lib = Library("My_Lib", sources=[("my_lib.st", LIB_ST)])

    @lib.function("F_Twice")
    def _twice(n: int) -> int:
        return 2 * n  # the compiler wraps the result to DINT

    @lib.function("F_Split")
    def _split(n: int) -> tuple[bool, int, int]:
        return True, n // 1000, n % 1000

    @lib.function_block("FB_Stamp", context=True)
    def _stamp(rt: Any, inst: Any) -> None:
        if inst.bTrigger:
            inst.nStampNs = rt.time_ns
            inst.nCount += 1
            rt.library_state("My_Lib")["calls"] = inst.nCount

    return lib


MAIN = Pou(
    """PROGRAM MAIN
VAR
    n : DINT;
    nWrap : DINT;
    bOk : BOOL;
    nHi, nLo : DINT;
    fb : FB_Stamp;
    fbHalf : FB_StHalf;
END_VAR""",
    """n := F_Twice(21);
nWrap := F_Twice(2147483647);
bOk := F_Split(12345, nHi => nHi, nLo => nLo);
fb(bTrigger := TRUE);
fbHalf(fIn := 3.0);""",
)


def test_library_functions_and_fbs_in_python_and_st(tmp_path: Path) -> None:
    proj = write_project(tmp_path, MAIN, libraries=["Tc2_Standard", "My_Lib"])
    rt = load_project(proj, libraries=[make_lib()])
    rt.run(3)
    assert rt.read("MAIN.n") == 42
    assert rt.read("MAIN.nWrap") == -2
    assert (rt.read("MAIN.bOk"), rt.read("MAIN.nHi"), rt.read("MAIN.nLo")) == (True, 12, 345)
    assert rt.read("MAIN.fb.nCount") == 3
    assert rt.read("MAIN.fb.nStampNs") == 2_000_000  # the time at the start of the third cycle
    assert rt.library_state("My_Lib")["calls"] == 3
    assert rt.read("MAIN.fbHalf.fOut") == 1.5


def test_library_names_are_unknown_without_the_library(tmp_path: Path) -> None:
    proj = write_project(tmp_path, MAIN, libraries=["Tc2_Standard", "My_Lib"])
    with pytest.raises(PlcLoadError, match=r"MAIN\.TcPOU:10: unknown type FB_Stamp.*lacks My_Lib"):
        load_project(proj)


def test_fb_init_is_called_once_at_initialisation(tmp_path: Path) -> None:
    fb = Pou("FUNCTION_BLOCK FB_Inited\nVAR\n    nInit : INT := 5;\nEND_VAR", "",
             methods=[("METHOD FB_init : BOOL\nVAR_INPUT\n    bInitRetains : BOOL;\n"
                       "    bInCopyCode : BOOL;\nEND_VAR", "nInit := nInit * 10;")])  # fmt: skip
    main = Pou("PROGRAM MAIN\nVAR\n    fb : FB_Inited;\nEND_VAR", "fb();")
    rt = load_project(write_project(tmp_path, main, fb))
    rt.run(2)
    assert rt.read("MAIN.fb.nInit") == 50
