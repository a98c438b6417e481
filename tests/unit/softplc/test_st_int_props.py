"""Integer arithmetic against a reference model of IEC 61131-3 two's-complement semantics."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fakes.softplc import Runtime, load_project
from tests.unit.softplc.stproj import Pou, write_project

TYPES = {
    "SINT": (8, True),
    "INT": (16, True),
    "DINT": (32, True),
    "LINT": (64, True),
    "USINT": (8, False),
    "UINT": (16, False),
    "UDINT": (32, False),
    "ULINT": (64, False),
}


def wrap(v: int, bits: int, signed: bool) -> int:
    v &= (1 << bits) - 1
    if signed and v >= 1 << (bits - 1):
        v -= 1 << bits
    return v


def trunc_div(a: int, b: int) -> int:
    q = abs(a) // abs(b)
    return q if (a >= 0) == (b >= 0) else -q


def iec_mod(a: int, b: int) -> int:
    r = abs(a) % abs(b)
    return r if a >= 0 else -r


@pytest.fixture(scope="module")
def rt(tmp_path_factory: pytest.TempPathFactory) -> Runtime:
    decl = ["PROGRAM MAIN", "VAR"]
    body = []
    for t in TYPES:
        decl.append(f"    a{t}, b{t}, add{t}, sub{t}, mul{t}, div{t}, mod{t}, neg{t} : {t};")
        body += [
            f"add{t} := a{t} + b{t};",
            f"sub{t} := a{t} - b{t};",
            f"mul{t} := a{t} * b{t};",
            f"neg{t} := -a{t};",
            f"IF b{t} <> 0 THEN div{t} := a{t} / b{t}; mod{t} := a{t} MOD b{t}; END_IF",
        ]
    decl.append("END_VAR")
    root: Path = tmp_path_factory.mktemp("intprops")
    return load_project(write_project(root, Pou("\n".join(decl), "\n".join(body))))


@st.composite
def operands(draw: st.DrawFn) -> tuple[str, int, int]:
    t = draw(st.sampled_from(sorted(TYPES)))
    bits, signed = TYPES[t]
    lo, hi = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if signed else (0, (1 << bits) - 1)
    edge = st.sampled_from([lo, hi, 0, 1, -1 if signed else 2, lo + 1, hi - 1])
    val = st.one_of(edge, st.integers(lo, hi))
    return t, draw(val), draw(val)


@settings(max_examples=300, deadline=None)
@given(operands())
def test_integer_operations_match_the_reference(rt: Runtime, case: tuple[str, int, int]) -> None:
    t, a, b = case
    bits, signed = TYPES[t]
    rt.write(f"MAIN.div{t}", 0)
    rt.write(f"MAIN.mod{t}", 0)
    rt.write(f"MAIN.a{t}", a)
    rt.write(f"MAIN.b{t}", b)
    rt.run(1)
    assert rt.read(f"MAIN.add{t}") == wrap(a + b, bits, signed)
    assert rt.read(f"MAIN.sub{t}") == wrap(a - b, bits, signed)
    assert rt.read(f"MAIN.mul{t}") == wrap(a * b, bits, signed)
    assert rt.read(f"MAIN.neg{t}") == wrap(-a, bits, signed)
    if b != 0:
        assert rt.read(f"MAIN.div{t}") == wrap(trunc_div(a, b), bits, signed)
        assert rt.read(f"MAIN.mod{t}") == wrap(iec_mod(a, b), bits, signed)


@pytest.fixture(scope="module")
def rt_real(tmp_path_factory: pytest.TempPathFactory) -> Runtime:
    decl = """PROGRAM MAIN
VAR
    fA, fB, fAdd, fMul, fDiv : REAL;
    lA : LREAL;
    nRound : DINT;
    nTrunc : DINT;
END_VAR"""
    body = """fAdd := fA + fB;
fMul := fA * fB;
IF fB <> 0.0 THEN fDiv := fA / fB; END_IF
nRound := LREAL_TO_DINT(lA);
nTrunc := TRUNC(lA);"""
    root: Path = tmp_path_factory.mktemp("realprops")
    return load_project(write_project(root, Pou(decl, body)))


def f32(v: float) -> float:
    import math
    import struct

    try:
        return float(struct.unpack("<f", struct.pack("<f", v))[0])
    except OverflowError:  # beyond the float32 range: the FPU gives infinity
        return math.copysign(math.inf, v)


finite32 = st.floats(-(2.0**100), 2.0**100, allow_nan=False, width=32)


@settings(max_examples=200, deadline=None)
@given(finite32, finite32, st.floats(-2e9, 2e9, allow_nan=False))
def test_real_operations_and_conversions_match_the_reference(
    rt_real: Runtime, a: float, b: float, la: float
) -> None:
    import math

    rt_real.write("MAIN.fA", a)
    rt_real.write("MAIN.fB", b)
    rt_real.write("MAIN.lA", la)
    rt_real.run(1)
    assert rt_real.read("MAIN.fAdd") == f32(a + b)
    assert rt_real.read("MAIN.fMul") == f32(a * b) or math.isinf(f32(a * b))
    if b != 0.0:
        assert rt_real.read("MAIN.fDiv") == f32(a / b) or math.isinf(f32(a / b))
    frac = abs(la) - math.floor(abs(la))
    expect = math.floor(abs(la)) + (1 if frac >= 0.5 else 0)
    assert rt_real.read("MAIN.nRound") == (expect if la >= 0 else -expect)
    assert rt_real.read("MAIN.nTrunc") == int(la)
