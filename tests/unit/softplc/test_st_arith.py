"""Elementary types: integer wrap, division, MOD, REAL rounding, conversions, literals."""

from __future__ import annotations

import math
import struct
from pathlib import Path

import pytest

from tests.unit.softplc.stproj import run_main


def f32(v: float) -> float:
    return float(struct.unpack("<f", struct.pack("<f", v))[0])


def test_integers_wrap_at_their_width_on_assignment(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    nInt : INT := 32767;
    nSint : SINT := -128;
    nUint : UINT;
    nByte : BYTE := 250;
    nUdint : UDINT := 16#FFFFFFFF;
    nDint : DINT := 2147483647;
    nLint : LINT := 9223372036854775807;
    nUsint : USINT;
    k : USINT := 3;
END_VAR""",
        """nInt := nInt + 1;
nSint := nSint - 1;
nUint := nUint - 1;
nByte := nByte + 10;
nUdint := nUdint + 2;
nDint := nDint * 2;
nLint := nLint + 1;
nUsint := k * 100;""",
    )
    assert rt.read("MAIN.nInt") == -32768
    assert rt.read("MAIN.nSint") == 127
    assert rt.read("MAIN.nUint") == 65535
    assert rt.read("MAIN.nByte") == 4
    assert rt.read("MAIN.nUdint") == 1
    assert rt.read("MAIN.nDint") == -2  # 0x7FFFFFFF * 2 = 0xFFFFFFFE
    assert rt.read("MAIN.nLint") == -(2**63)
    assert rt.read("MAIN.nUsint") == 44  # 300 mod 256


def test_integer_division_truncates_toward_zero_and_mod_takes_dividend_sign(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    a, b, c, d : DINT;
    m1, m2, m3, m4 : DINT;
    x : DINT := -7;
    y : DINT := 2;
    u : UINT := 7;
END_VAR""",
        """a := x / y;
b := 7 / -2;
c := x / -y;
d := u / 2;
m1 := x MOD y;
m2 := 7 MOD -2;
m3 := x MOD -y;
m4 := u MOD 4;""",
    )
    assert [rt.read(f"MAIN.{n}") for n in "abcd"] == [-3, -3, 3, 3]
    assert [rt.read(f"MAIN.m{i}") for i in range(1, 5)] == [-1, 1, -1, 3]


def test_integer_division_by_zero_faults_the_cycle(tmp_path: Path) -> None:
    from fakes.softplc import PlcRuntimeError

    with pytest.raises(PlcRuntimeError, match=r"MAIN\.TcPOU:\d+: integer division by zero"):
        run_main(tmp_path, "VAR\n a, z : INT;\nEND_VAR", "a := 5 / z;")


def test_real_is_rounded_to_float32_and_lreal_is_double(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    fR : REAL;
    fL : LREAL;
    fSum : REAL;
    fBig : REAL;
    fDiv : LREAL;
    fInf : LREAL;
END_VAR""",
        """fR := 0.1;
fL := 0.1;
fSum := fR + fR + fR;
fBig := 16777216.0 + 1.0;
fDiv := 1 / 3.0;
fInf := 1.0 / fL * 0.0 + 1.0 / (fL - fL);""",
    )
    assert rt.read("MAIN.fR") == f32(0.1) != 0.1
    assert rt.read("MAIN.fL") == 0.1
    assert rt.read("MAIN.fSum") == f32(f32(0.1) * 3)
    assert rt.read("MAIN.fBig") == 16777216.0  # 2^24 + 1 is not a float32
    assert rt.read("MAIN.fDiv") == pytest.approx(1 / 3, rel=1e-15)
    assert rt.read("MAIN.fInf") == math.inf  # IEEE: x / 0.0 = inf, no exception


def test_float_to_int_rounds_half_away_and_trunc_truncates(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    a, b, c, d, e : INT;
    t1, t2 : DINT;
    i3 : INT;
    w : WORD;
    f : LREAL := 2.5;
END_VAR""",
        """a := REAL_TO_INT(1.5);
b := REAL_TO_INT(1.4);
c := REAL_TO_INT(-1.5);
d := LREAL_TO_INT(-1.4);
e := LREAL_TO_INT(f);
t1 := TRUNC(1.9);
t2 := TRUNC(-1.4);
i3 := TRUNC_INT(-2.7);
w := LREAL_TO_WORD(-1.0);""",
    )
    assert [rt.read(f"MAIN.{n}") for n in "abcde"] == [2, 1, -2, -1, 3]
    assert rt.read("MAIN.t1") == 1
    assert rt.read("MAIN.t2") == -1
    assert rt.read("MAIN.i3") == -2
    assert rt.read("MAIN.w") == 0xFFFF  # out-of-range conversions wrap at the width


def test_conversions_between_integer_widths_bool_time_and_string(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    n1 : SINT;
    n2 : UINT;
    n3 : DINT;
    b1, b2 : BOOL;
    t : TIME;
    lt : LTIME;
    s1, s2, s3, s4 : STRING;
    n4 : INT;
    f : REAL;
    n5 : DINT;
END_VAR""",
        """n1 := INT_TO_SINT(200);
n2 := DINT_TO_UINT(-1);
n3 := BOOL_TO_DINT(TRUE) + WORD_TO_DINT(16#FFFF);
b1 := INT_TO_BOOL(3);
b2 := TO_BOOL(0);
t := DINT_TO_TIME(1500);
lt := TIME_TO_LTIME(t);
s1 := INT_TO_STRING(-42);
s2 := BOOL_TO_STRING(TRUE);
s3 := TIME_TO_STRING(T#1S500MS);
s4 := REAL_TO_STRING(1.5);
n4 := STRING_TO_INT('123');
f := TO_REAL(n4);
n5 := TIME_TO_DINT(T#2M);""",
    )
    assert rt.read("MAIN.n1") == -56
    assert rt.read("MAIN.n2") == 65535
    assert rt.read("MAIN.n3") == 65536
    assert rt.read("MAIN.b1") is True
    assert rt.read("MAIN.b2") is False
    assert rt.read("MAIN.t") == 1500
    assert rt.read("MAIN.lt") == 1_500_000_000
    assert rt.read("MAIN.s1") == "-42"
    assert rt.read("MAIN.s2") == "TRUE"
    assert rt.read("MAIN.s3") == "T#1s500ms"
    assert rt.read("MAIN.s4") == "1.5"
    assert rt.read("MAIN.n4") == 123
    assert rt.read("MAIN.f") == 123.0
    assert rt.read("MAIN.n5") == 120000


def test_typed_and_based_literals(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    w : WORD := WORD#16#FF00;
    b : BYTE := 2#1010_0101;
    o : DINT := 8#777;
    h : DINT := 16#7FFF_FFFF;
    t : TIME := T#1S500MS;
    t2 : TIME := TIME#2M3S;
    lt : LTIME := LTIME#1MS;
    lt2 : LTIME := LTIME#5US;
    f : LREAL := 1E-3;
    f2 : LREAL := 1.5E+3;
    r : REAL := REAL#2.5;
    i : INT := INT#-5;
    bo : BOOL := TRUE;
    u : ULINT := 18446744073709551615;
    d : DINT := 1_000_000;
END_VAR""",
        "",
    )
    expect = {
        "w": 0xFF00,
        "b": 0xA5,
        "o": 511,
        "h": 2**31 - 1,
        "t": 1500,
        "t2": 123000,
        "lt": 1_000_000,
        "lt2": 5000,
        "f": 1e-3,
        "f2": 1500.0,
        "r": 2.5,
        "i": -5,
        "bo": True,
        "u": 2**64 - 1,
        "d": 1_000_000,
    }
    assert {k: rt.read(f"MAIN.{k}") for k in expect} == expect


def test_time_arithmetic(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    t1 : TIME := T#1S;
    t2 : TIME;
    t3 : TIME;
    t4 : TIME;
    bLess : BOOL;
END_VAR""",
        """t2 := t1 + T#250MS;
t3 := t1 * 3;
t4 := t1 / 4;
bLess := t4 < t1;""",
    )
    assert (rt.read("MAIN.t2"), rt.read("MAIN.t3"), rt.read("MAIN.t4")) == (1250, 3000, 250)
    assert rt.read("MAIN.bLess") is True


def test_bit_operators_and_shifts_at_operand_width(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    w : WORD := 16#8001;
    b : BYTE := 16#81;
    r1, r2, s1, s2 : WORD;
    rb : BYTE;
    n : WORD;
    x : DWORD;
    bits : BOOL;
    bit15 : BOOL;
    i : INT := -1;
    ni : INT;
END_VAR""",
        """r1 := ROL(w, 1);
r2 := ROR(w, 1);
s1 := SHL(w, 1);
s2 := SHR(w, 15);
rb := ROL(b, 4);
n := NOT w;
x := (16#F0 AND 16#3C) OR 16#100 XOR 16#1;
bits := TRUE XOR FALSE AND NOT FALSE;
bit15 := w.15;
w.0 := FALSE;
ni := NOT i;""",
    )
    assert rt.read("MAIN.r1") == 0x0003
    assert rt.read("MAIN.r2") == 0xC000
    assert rt.read("MAIN.s1") == 0x0002
    assert rt.read("MAIN.s2") == 0x0001
    assert rt.read("MAIN.rb") == 0x18
    assert rt.read("MAIN.n") == 0x7FFE
    assert rt.read("MAIN.x") == (0x30 | (0x100 ^ 0x1))
    assert rt.read("MAIN.bits") is True
    assert rt.read("MAIN.bit15") is True
    assert rt.read("MAIN.w") == 0x8000
    assert rt.read("MAIN.ni") == 0


def test_math_functions(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    a, b, c, d, e, f, g, h, i, j, k : LREAL;
    r : REAL;
    n : DINT;
    m : DINT;
    l : DINT;
END_VAR""",
        """a := SQRT(2.0);
b := EXP(1.0);
c := LN(EXP(2.0));
d := LOG(1000.0);
e := SIN(0.5) + COS(0.5) + TAN(0.25);
f := ASIN(0.5) + ACOS(0.5) + ATAN(1.0);
g := EXPT(2.0, 10);
h := ABS(-3.5);
i := SQRT(-1.0);
j := ATAN2(1.0, 1.0);
k := MIN(3.0, -1.0, 2.0) + MAX(1.0, 4.0);
r := SQRT(2.0);
n := LIMIT(0, 150, 100) + SEL(TRUE, 1, 2) + MUX(2, 10, 20, 30);
m := ABS(-7) + MIN(5, 3) + MAX(-1, -4);
l := LIMIT(-10, -30, 10);""",
    )
    assert rt.read("MAIN.a") == math.sqrt(2)
    assert rt.read("MAIN.b") == math.e
    assert rt.read("MAIN.c") == pytest.approx(2.0)
    assert rt.read("MAIN.d") == pytest.approx(3.0)
    assert rt.read("MAIN.e") == math.sin(0.5) + math.cos(0.5) + math.tan(0.25)
    assert rt.read("MAIN.f") == pytest.approx(math.pi / 6 + math.pi / 3 + math.pi / 4)
    assert rt.read("MAIN.g") == 1024.0
    assert rt.read("MAIN.h") == 3.5
    assert math.isnan(rt.read("MAIN.i"))
    assert rt.read("MAIN.j") == pytest.approx(math.pi / 4)
    assert rt.read("MAIN.k") == 3.0
    assert rt.read("MAIN.r") == f32(math.sqrt(2))
    assert rt.read("MAIN.n") == 100 + 2 + 30
    assert rt.read("MAIN.m") == 7 + 3 - 1
    assert rt.read("MAIN.l") == -10


def test_strings(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    s : STRING(10) := 'Hello';
    s2 : STRING;
    sShort : STRING(3);
    n1, n2, n3 : INT;
    sl, sr, sm : STRING;
    sEsc : STRING := 'it$'s $N';
    bEq : BOOL;
END_VAR""",
        """s2 := CONCAT(s, ' world');
sShort := s2;
n1 := LEN(s2);
n2 := FIND(s2, 'world');
n3 := FIND(s2, 'xyz');
sl := LEFT(s2, 4);
sr := RIGHT(s2, 3);
sm := MID(s2, 3, 2);
s := CONCAT(s2, s2);
bEq := sl = 'Hell';""",
    )
    assert rt.read("MAIN.s2") == "Hello world"
    assert rt.read("MAIN.sShort") == "Hel"
    assert (rt.read("MAIN.n1"), rt.read("MAIN.n2"), rt.read("MAIN.n3")) == (11, 7, 0)
    assert (rt.read("MAIN.sl"), rt.read("MAIN.sr"), rt.read("MAIN.sm")) == ("Hell", "rld", "ell")
    assert rt.read("MAIN.s") == "Hello worl"  # STRING(10) truncates
    assert rt.read("MAIN.sEsc") == "it's \n"
    assert rt.read("MAIN.bEq") is True


def test_sizeof_follows_the_layout(tmp_path: Path) -> None:
    from tests.unit.softplc.stproj import Dut

    rt = run_main(
        tmp_path,
        """VAR
    n1, n2, n3, n4 : UDINT;
    st : ST_A;
    a : ARRAY[1..5] OF INT;
END_VAR""",
        """n1 := SIZEOF(st);
n2 := SIZEOF(a);
n3 := SIZEOF(n1);
n4 := SIZEOF(ST_P1);""",
        Dut("""TYPE ST_A :
STRUCT
    b : BYTE;
    f : LREAL;
END_STRUCT
END_TYPE"""),
        Dut("""{attribute 'pack_mode' := '1'}
TYPE ST_P1 :
STRUCT
    b : BYTE;
    f : LREAL;
END_STRUCT
END_TYPE"""),
    )
    assert [rt.read(f"MAIN.n{i}") for i in range(1, 5)] == [16, 10, 4, 9]


def test_32_bit_intermediates_wrap_like_the_cpu_register(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    nNow : UDINT := 5;
    nLast : UDINT := 16#FFFFFFFE;
    bGapOk : BOOL;
    nBig : DINT := 2147483647;
    bNeg : BOOL;
    nSmall : INT := 32767;
    bWide : BOOL;
END_VAR""",
        """bGapOk := nNow - nLast = 7;      // the sample counter wrapped at 2^32
bNeg := nBig + 1 < 0;            // DINT overflow inside the comparison
bWide := nSmall + 1 > 32767;     // INT arithmetic is done in 32 bits""",
    )
    assert rt.read("MAIN.bGapOk") is True
    assert rt.read("MAIN.bNeg") is True
    assert rt.read("MAIN.bWide") is True


def test_real_operations_round_each_step_and_literals_are_real(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    fA : REAL := 16777216.0;
    fB : REAL;
    fTenth : REAL := 0.1;
    bEq : BOOL;
END_VAR""",
        """fB := (fA + 1.0) - fA;           // 2^24 + 1 rounds to 2^24 in single precision
bEq := fTenth = 0.1;""",
    )
    assert rt.read("MAIN.fB") == 0.0
    assert rt.read("MAIN.bEq") is True


def test_rounding_helper_at_the_halves() -> None:
    from fakes.softplc.rtlib import _round_half_away

    values = [0.49999999999999994, 0.5, 1.5, 2.5, -0.5, -2.5, -1.4, 7.0]
    assert [_round_half_away(v) for v in values] == [0, 1, 2, 3, -1, -3, -1, 7]
