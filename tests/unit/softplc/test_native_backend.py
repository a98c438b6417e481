"""The native (Cython-compiled) backend gives the Python backend's results, faults and access.

One ST project covers the edge cases (REAL rounding, NaN/inf, division by zero, integer wrap,
REAL_TO_<int> rounding, typed STRUCT/FB members and references, array bounds, invalid
references); it is compiled natively once (cached by content) and run on both backends.
"""

from __future__ import annotations

import logging
import math
import struct
from pathlib import Path
from typing import Any

import pytest

from fakes.softplc import PlcLoadError, PlcRuntimeError, Runtime, load_project
from fakes.softplc import native as native_mod
from fakes.softplc.runtime import select_backend
from tests.unit.softplc.stproj import Dut, Pou, write_project

PAIR = Dut("""TYPE ST_Pair :
STRUCT
    fA : LREAL;
    rB : REAL;
    bOk : BOOL;
    aV : ARRAY[1..3] OF LREAL;
END_STRUCT
END_TYPE""")

ACC = Pou(
    """FUNCTION_BLOCK FB_Acc
VAR_INPUT
    fIn : LREAL;
END_VAR
VAR_IN_OUT
    stPair : ST_Pair;
END_VAR
VAR_OUTPUT
    fSum : LREAL;
    nCalls : INT;
END_VAR""",
    """fSum := fSum + fIn;
nCalls := nCalls + 1;
stPair.fA := fSum;
stPair.aV[2] := stPair.aV[2] + fIn;
stPair.bOk := fSum > 3.0;""",
)

MAIN_DECL = """PROGRAM MAIN
VAR
    nFault : INT;
    nIdx : INT := 1;
    aArr : ARRAY[1..3] OF LREAL := [1.5, 2.5, 3.5];
    rA : REAL := 0.1;
    rB : REAL;
    rBig : REAL;
    fZero : LREAL;
    fPosInf : LREAL;
    fNegInf : LREAL;
    fNan : LREAL;
    bNanEq : BOOL;
    nInt : INT := 32767;
    nUdint : UDINT := 16#FFFFFFFF;
    nRound1 : DINT;
    nRound2 : DINT;
    nRound3 : DINT;
    fSqrtNeg : LREAL;
    fDot : LREAL;
    nZero : INT;
    nQ : INT;
    stPair : ST_Pair;
    fbAcc : FB_Acc;
    refPair : REFERENCE TO ST_Pair;
    refUnset : REFERENCE TO ST_Pair;
    sText : STRING;
END_VAR"""

MAIN_IMPL = """rB := rA + 0.2;
rBig := LREAL_TO_REAL(1.0E39 + fZero);
fPosInf := 1.0 / fZero;
fNegInf := -1.0 / fZero;
fNan := fZero / fZero;
bNanEq := fNan = fNan;
nInt := nInt + 1;
nUdint := nUdint + 2;
nRound1 := LREAL_TO_DINT(-2.5 + fZero);
nRound2 := LREAL_TO_DINT(2.5 + fZero);
nRound3 := REAL_TO_DINT(rB * 10.0);
fSqrtNeg := SQRT(-1.0 + fZero);
fDot := aArr[1] * aArr[2] + aArr[nIdx + 2];
fbAcc(fIn := aArr[nIdx], stPair := stPair);
refPair REF= stPair;
refPair.rB := refPair.rB + rA;
sText := LREAL_TO_STRING(fbAcc.fSum);
CASE nFault OF
1: aArr[nIdx + 10] := 0.0;
2: nQ := nInt / nZero;
3: fDot := refUnset.fA;
4: nRound3 := LREAL_TO_DINT(fNan);
END_CASE"""

FAULT_LINES = {1: "aArr[nIdx + 10]", 2: "nQ := nInt / nZero", 3: "refUnset.fA", 4: "(fNan)"}


def f32(v: float) -> float:
    return float(struct.unpack("<f", struct.pack("<f", v))[0])


@pytest.fixture(scope="module")
def project(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_project(tmp_path_factory.mktemp("native"), Pou(MAIN_DECL, MAIN_IMPL), PAIR, ACC)


@pytest.fixture(scope="module")
def runtimes(project: Path) -> dict[str, Runtime]:
    out = {b: load_project(project, backend=b) for b in ("python", "native")}
    assert out["native"].backend == "native", "the native backend did not build (see the log)"
    return out


NAMES = [
    "rB", "rBig", "fPosInf", "fNegInf", "fNan", "bNanEq", "nInt", "nUdint", "nRound1", "nRound2",
    "nRound3", "fSqrtNeg", "fDot", "nQ", "stPair", "fbAcc.fSum", "fbAcc.nCalls", "sText", "aArr",
]  # fmt: skip


def _values(rt: Runtime) -> list[str]:
    return [repr(rt.read(f"MAIN.{n}")) for n in NAMES]  # repr: NaN compares, types show


def test_both_backends_compute_the_same_values(runtimes: dict[str, Runtime]) -> None:
    for rt in runtimes.values():
        rt.reset()
        rt.run(3)
    py, nat = runtimes["python"], runtimes["native"]
    assert _values(nat) == _values(py)
    task = "TwinCAT_SystemInfoVarList._TaskInfo[1]"
    assert nat.read(task) == py.read(task) and nat.read(f"{task}.CycleCount") == 3
    assert (nat.cycle_count, nat.time_ns) == (py.cycle_count, py.time_ns) == (3, 3_000_000)
    # and those are the IEC / TwinCAT results, not merely equal
    assert py.read("MAIN.rB") == f32(f32(0.1) + 0.2)
    assert py.read("MAIN.rBig") == math.inf
    assert py.read("MAIN.fPosInf") == math.inf and py.read("MAIN.fNegInf") == -math.inf
    assert math.isnan(py.read("MAIN.fNan")) and py.read("MAIN.bNanEq") is False
    assert math.isnan(py.read("MAIN.fSqrtNeg"))
    assert (py.read("MAIN.nInt"), py.read("MAIN.nUdint")) == (-32766, 5)
    assert (py.read("MAIN.nRound1"), py.read("MAIN.nRound2")) == (-3, 3)
    assert py.read("MAIN.fbAcc.nCalls") == 3 and py.read("MAIN.sText") == "4.5"
    assert py.read("MAIN.stPair") == nat.read("MAIN.stPair")
    assert nat.read("MAIN.stPair")["aV"] == [0.0, 4.5, 0.0]
    assert nat.read("MAIN.stPair")["bOk"] is True
    assert type(nat.read("MAIN.nInt")) is int and type(nat.read("MAIN.fDot")) is float


@pytest.mark.parametrize("fault", sorted(FAULT_LINES))
def test_faults_carry_the_same_st_line(
    project: Path, runtimes: dict[str, Runtime], fault: int
) -> None:
    errors: dict[str, PlcRuntimeError] = {}
    for backend, rt in runtimes.items():
        rt.reset()
        rt.run(2)
        rt.write("MAIN.nFault", fault)
        with pytest.raises(PlcRuntimeError) as info:
            rt.run(5)
        errors[backend] = info.value
    py, nat = errors["python"], errors["native"]
    # the faulting cycle did not complete, on either backend
    assert [rt.cycle_count for rt in runtimes.values()] == [2, 2]
    assert py.location is not None and nat.location == py.location
    assert str(nat) == str(py)
    assert py.location.file == "MAIN.TcPOU"
    st_lines = (project.parent / "POUs" / "MAIN.TcPOU").read_text().splitlines()
    assert FAULT_LINES[fault] in st_lines[py.location.line - 1]  # the faulting statement's line


def test_external_access_reads_and_writes_the_native_instances(
    runtimes: dict[str, Runtime],
) -> None:
    images: dict[str, bytes] = {}
    for backend, rt in runtimes.items():
        rt.reset()
        rt.write("MAIN.aArr[2]", 10.0)
        rt.write("MAIN.stPair.fA", 0.25)
        rt.write("MAIN.rA", 0.5)
        get, set_ = rt.accessor("MAIN.fbAcc.fIn")
        set_(2.0)
        assert get() == 2.0
        rt.run(1)
        sym = rt.image.lookup("MAIN.stPair")
        images[backend] = rt.image.read_bytes(sym.index_group, sym.index_offset, sym.size)
        # a write through the memory image lands in the typed member
        rb = rt.image.lookup("MAIN.stPair.rB")
        rt.image.write_bytes(rb.index_group, rb.index_offset, struct.pack("<f", 1.25))
        assert rt.read("MAIN.stPair.rB") == 1.25
    assert images["native"] == images["python"]
    nat = runtimes["native"]
    assert nat.read("MAIN.fDot") == 1.5 * 10.0 + 3.5
    with pytest.raises((PlcLoadError, TypeError, ValueError)):
        nat.write("MAIN.stPair.fA", "text")


def test_a_second_native_load_gets_its_own_instances(
    project: Path, runtimes: dict[str, Runtime]
) -> None:
    first = runtimes["native"]
    first.reset()
    first.run(2)
    second = load_project(project, backend="native")
    assert second.backend == "native"
    assert second.read("MAIN.fbAcc.nCalls") == 0  # not the first one's module globals
    second.run(1)
    assert (first.read("MAIN.fbAcc.nCalls"), second.read("MAIN.fbAcc.nCalls")) == (2, 1)


def test_without_cython_the_python_backend_runs_with_one_log_line(
    project: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    import builtins

    real_import = builtins.__import__

    def no_cython(name: str, *args: Any, **kwargs: Any) -> Any:
        if name.split(".")[0] == "Cython":
            raise ImportError("No module named 'Cython'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_cython)
    with caplog.at_level(logging.WARNING, logger="fakes.softplc"):
        rt = load_project(project, backend="native")
    assert rt.backend == "python"
    lines = [r.getMessage() for r in caplog.records if r.name == "fakes.softplc"]
    assert len(lines) == 1 and "Cython is not installed" in lines[0]
    rt.run(1)
    assert rt.read("MAIN.fbAcc.nCalls") == 1


def test_a_failed_build_falls_back_with_one_log_line(
    project: Path,
    monkeypatch: pytest.MonkeyPatch,
    caplog: pytest.LogCaptureFixture,
    tmp_path: Path,
) -> None:
    monkeypatch.setenv("SOFTPLC_CACHE_DIR", str(tmp_path / "cache"))  # nothing cached: a build
    monkeypatch.setattr(native_mod, "CFLAGS", ("-O1", "--no-such-gcc-option"))
    with caplog.at_level(logging.WARNING, logger="fakes.softplc"):
        rt = load_project(project, backend="native")
    assert rt.backend == "python"
    lines = [r.getMessage() for r in caplog.records if r.name == "fakes.softplc"]
    assert len(lines) == 1 and "running the Python backend" in lines[0]


def test_the_backend_comes_from_the_argument_or_the_environment(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.delenv("SOFTPLC_BACKEND", raising=False)
    assert select_backend(None) == "python"
    monkeypatch.setenv("SOFTPLC_BACKEND", "Native")
    assert select_backend(None) == "native"
    assert select_backend("python") == "python"
    with pytest.raises(PlcLoadError, match="unknown soft PLC backend 'fast'"):
        select_backend("fast")


def test_the_cache_keeps_the_newest_modules(tmp_path: Path) -> None:
    import os

    for i in range(5):
        (tmp_path / f"softplc_{i}.so").write_bytes(b"")
        (tmp_path / f"softplc_{i}.lock").write_bytes(b"")
        os.utime(tmp_path / f"softplc_{i}.so", (1000 + i, 1000 + i))
    (tmp_path / "other.so").write_bytes(b"")
    native_mod._evict(tmp_path, keep=2)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "other.so", "softplc_3.lock", "softplc_3.so", "softplc_4.lock", "softplc_4.so",
    ]  # fmt: skip
