"""The rest of TcUnit's API: AssertArrayEquals_* (1-D, and 2-D/3-D for REAL and LREAL),
WRITE_PROTECTED_* and GVL_Param_TcUnit, as ST declarations generated from TcUnit's type lists,
with the array assertions' bodies in Python (``install``).

Semantics kept from TcUnit's documentation: arrays are equal when they have the same number of
elements per dimension (the bounds may differ) and equal elements in order (REAL/LREAL within
``Delta``); a failure reports the sizes, or the first differing element by its index in each
array, as ``EXP: ARRAY[i] = x, ACT: ARRAY[j] = y``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from fakes.softplc.library import Library

ARRAY_TYPES = (
    "BOOL", "BYTE", "DINT", "DWORD", "INT", "LINT", "LREAL", "LWORD", "REAL", "SINT", "UDINT",
    "UINT", "ULINT", "USINT", "WORD",
)  # fmt: skip
FLOAT_TYPES = ("LREAL", "REAL")
WRITE_PROTECTED_TYPES = (
    "BOOL", "BYTE", "DATE", "DATE_AND_TIME", "DINT", "DWORD", "INT", "LINT", "LREAL", "LWORD",
    "REAL", "SINT", "STRING", "TIME", "TIME_OF_DAY", "UDINT", "UINT", "ULINT", "USINT", "WORD",
)  # fmt: skip

Record = Callable[[Any, Any, bool, str, str], None]  # (rt, suite instance, ok, detail, message)


def _method(name: str, t: str, ndims: int) -> str:
    stars = ", ".join("*" * ndims)
    delta = f"    Delta : {t};\n" if t in FLOAT_TYPES else ""
    return (
        f"METHOD {name}\nVAR_IN_OUT\n    Expecteds : ARRAY[{stars}] OF {t};\n"
        f"    Actuals : ARRAY[{stars}] OF {t};\nEND_VAR\nVAR_INPUT\n{delta}"
        "    Message : T_MaxString;\nEND_VAR\nEND_METHOD\n"
    )


def st_text() -> str:
    """The ST declarations: methods that follow FUNCTION_BLOCK FB_TestSuite, then functions."""
    parts = [_method(f"AssertArrayEquals_{t}", t, 1) for t in ARRAY_TYPES]
    for t in FLOAT_TYPES:
        parts += [_method(f"AssertArray{n}dEquals_{t}", t, n) for n in (2, 3)]
    return "\n".join(parts)


def st_functions() -> str:
    parts = [
        f"FUNCTION WRITE_PROTECTED_{t}\nVAR_INPUT\n    Ptr : POINTER TO {t};\n    Value : {t};\n"
        "END_VAR\nPtr^ := Value;\nEND_FUNCTION\n"
        for t in WRITE_PROTECTED_TYPES
    ]
    return "\n".join(parts)


def st_parameters() -> str:
    """GVL_Param_TcUnit (the list takes its name from the file name)."""
    return (
        "{attribute 'qualified_only'}\nVAR_GLOBAL CONSTANT\n"
        "    MaxNumberOfTestSuites : UINT := 1000;\n"
        "    MaxNumberOfTestsForEachTestSuite : UINT := 100;\n"
        "    MaxNumberOfAssertsForEachTestSuite : UINT := 1000;\n"
        "    LogExtendedResults : BOOL := TRUE;\n    xUnitEnablePublish : BOOL := FALSE;\n"
        "    xUnitBufferSize : UDINT := 65535;\n"
        "    xUnitFilePath : T_MaxString := '%TC_BOOTPRJPATH%tcunit_xunit_testresults.xml';\n"
        "    AdsLogMessageFifoRingBufferSize : UINT := 2000;\n"
        "    TimeBetweenTestSuitesExecution : TIME := T#0MS;\nEND_VAR\n"
    )


def _show(v: Any) -> str:
    if isinstance(v, bool):
        return "TRUE" if v else "FALSE"
    return repr(v)


def _index_of(arr: Any, flat: int) -> str:
    """The ST index of the flat position ``flat`` in an _OpenArray, e.g. ``2`` or ``1,3``."""
    idx = []
    for lo, hi in reversed(arr.dims):
        n = hi - lo + 1
        idx.append(lo + flat % n)
        flat //= n
    return ",".join(str(i) for i in reversed(idx))


def compare(exp: Any, act: Any, delta: float | None) -> tuple[bool, str, bool]:
    """(equal, detail, sizes differ) for two _OpenArray arguments."""
    sizes_e = [hi - lo + 1 for lo, hi in exp.dims]
    sizes_a = [hi - lo + 1 for lo, hi in act.dims]
    if sizes_e != sizes_a:
        se, sa = ("x".join(map(str, s)) for s in (sizes_e, sizes_a))
        return False, f"EXP: SIZE = {se}, ACT: SIZE = {sa}", True
    for i, (x, y) in enumerate(zip(exp.seq, act.seq, strict=True)):
        if delta is None:
            same = x == y
        else:
            same = not (math.isnan(x) or math.isnan(y)) and abs(x - y) <= delta
        if not same:
            return (
                False,
                (
                    f"EXP: ARRAY[{_index_of(exp, i)}] = {_show(x)}, "
                    f"ACT: ARRAY[{_index_of(act, i)}] = {_show(y)}"
                ),
                False,
            )
    return True, "", False


def install(lib: Library, record: Record) -> None:
    """Add the declarations and the Python bodies of the array assertions to ``lib`` (whose
    first source declares FUNCTION_BLOCK FB_TestSuite: the methods must follow it)."""
    file, text = lib.sources[0]
    head, sep, rest = text.partition("END_FUNCTION_BLOCK\n")
    if not sep:
        raise ValueError(f"{file} declares no FUNCTION_BLOCK for the array assertions")
    lib.sources[0] = (file, head + sep + "\n" + st_text() + "\n" + rest)
    lib.sources.append(("tcunit_functions.st", st_functions()))
    lib.sources.append(("GVL_Param_TcUnit.st", st_parameters()))

    def exact(rt: Any, inst: Any, msg: str, exp: Any, act: Any) -> tuple[None, Any, Any]:
        ok, detail, sized = compare(exp, act, None)
        record(rt, inst, ok, detail, msg + (", size of arrays not matching." if sized else ""))
        return None, exp, act

    def within(
        rt: Any, inst: Any, delta: float, msg: str, exp: Any, act: Any
    ) -> tuple[None, Any, Any]:
        ok, detail, sized = compare(exp, act, delta)
        record(rt, inst, ok, detail, msg + (", size of arrays not matching." if sized else ""))
        return None, exp, act

    for t in ARRAY_TYPES:
        body = within if t in FLOAT_TYPES else exact
        lib.function(f"FB_TestSuite.AssertArrayEquals_{t}", context=True)(body)
    for t in FLOAT_TYPES:
        for n in (2, 3):
            lib.function(f"FB_TestSuite.AssertArray{n}dEquals_{t}", context=True)(within)
