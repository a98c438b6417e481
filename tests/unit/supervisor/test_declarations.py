"""cellctl.declarations on small synthetic PLC projects: layout rules, units, errors, cache."""

from __future__ import annotations

from pathlib import Path

import pytest

from cellctl.declarations import (
    DeclarationError,
    find_project_dir,
    global_type,
    load_declarations,
    plc_version,
    unit_of,
)

_DUT = """<?xml version="1.0" encoding="utf-8"?>
<TcPlcObject Version="1.1.0.1" ProductVersion="3.1.4024.12">
  <DUT Name="{name}" Id="{{19121013-4297-4c4a-984a-2a3f25df26bd}}">
    <Declaration><![CDATA[{body}]]></Declaration>
  </DUT>
</TcPlcObject>
"""
_GVL = """<?xml version="1.0" encoding="utf-8"?>
<TcPlcObject Version="1.1.0.1" ProductVersion="3.1.4024.12">
  <GVL Name="{name}" Id="{{29121013-4297-4c4a-984a-2a3f25df26bd}}">
    <Declaration><![CDATA[{body}]]></Declaration>
  </GVL>
</TcPlcObject>
"""


def make_project(root: Path, duts: dict[str, str], gvls: dict[str, str] | None = None) -> Path:
    project = root / "plc" / "Demo" / "DemoPlc"
    (project / "DUTs").mkdir(parents=True)
    (project / "GVLs").mkdir(parents=True)
    (project / "DemoPlc.plcproj").write_text("<Project/>")
    for name, body in duts.items():
        (project / "DUTs" / f"{name}.TcDUT").write_text(_DUT.format(name=name, body=body))
    for name, body in (gvls or {}).items():
        (project / "GVLs" / f"{name}.TcGVL").write_text(_GVL.format(name=name, body=body))
    return root / "plc"


@pytest.fixture(autouse=True)
def _own_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CELLCTL_CACHE_DIR", str(tmp_path / "cache"))


E_MODE = """TYPE E_Mode :
(
    A := 0,     // first
    B,          // implicit: 1
    C := 16#10  // hex
) UDINT;
END_TYPE
"""
ST_INNER = """{attribute 'pack_mode' := '1'}
TYPE ST_Inner :
STRUCT
    bFlag : BOOL;           // a flag
    fValue : LREAL := 2.5;  // a value [m/s]
END_STRUCT
END_TYPE
"""
ST_NATURAL = """TYPE ST_Natural :
STRUCT
    bFlag : BOOL;             // BOOL then LREAL: the LREAL at 8
    fValue : LREAL;           // [N]
    nSmall : INT;             // padding after it to a multiple of 8
END_STRUCT
END_TYPE
"""
ST_OUTER = """{attribute 'pack_mode' := '1'}
TYPE ST_Outer :
STRUCT
    eMode : E_Mode := E_Mode.B;         // an enum on UDINT [-]
    sName : STRING(7) := 'abc';         // 8 bytes
    aGrid : ARRAY[1..3, 0..1] OF INT;   // 6 INTs
    stInner : ST_Inner;                 // nested, 9 bytes
    aInner : ARRAY[0..1] OF ST_Inner;   // 18 bytes
    sDefault : STRING;                  // STRING(80)
    x, y : LREAL;                       // two at once [N*m]
END_STRUCT
END_TYPE
"""


def test_layout_of_packed_nested_arrays_strings_enums(tmp_path: Path) -> None:
    plc = make_project(tmp_path, {"E_Mode": E_MODE, "ST_Inner": ST_INNER, "ST_Outer": ST_OUTER})
    table = load_declarations(plc)
    assert table.enum("E_Mode").values == {"A": 0, "B": 1, "C": 16}
    assert table.enum("E_Mode").base_type == "UDINT"
    assert table.enum("E_Mode").comments == {"A": "first", "B": "implicit: 1", "C": "hex"}
    outer = table.struct("ST_Outer")
    layout = [(m.name, m.type_name, m.offset, m.size) for m in outer.members]
    assert layout == [
        ("eMode", "E_Mode", 0, 4),
        ("sName", "STRING(7)", 4, 8),
        ("aGrid", "ARRAY [1..3, 0..1] OF INT", 12, 12),
        ("stInner", "ST_Inner", 24, 9),
        ("aInner", "ARRAY [0..1] OF ST_Inner", 33, 18),
        ("sDefault", "STRING", 51, 81),
        ("x", "LREAL", 132, 8),
        ("y", "LREAL", 140, 8),
    ]
    assert outer.size == 148
    assert outer.member("eMode").default == "E_Mode.B"
    assert outer.member("sName").default == "'abc'"
    assert outer.member("x").comment == "two at once [N*m]"
    assert table.struct("ST_Inner").member("fValue").default == "2.5"


def test_natural_alignment_without_pack_mode(tmp_path: Path) -> None:
    # InfoSys "Alignment": {BOOL, LREAL} is 16 bytes at 8-byte alignment
    plc = make_project(tmp_path, {"ST_Natural": ST_NATURAL})
    s = load_declarations(plc).struct("ST_Natural")
    assert [(m.offset, m.size) for m in s.members] == [(0, 1), (8, 8), (16, 2)]
    assert s.size == 24


def test_globals_version_and_cache(tmp_path: Path) -> None:
    gvl = """{attribute 'qualified_only'}
VAR_GLOBAL
    sVersion : STRING(31) := '1.2.3';  // project version
    aBuf : ARRAY[0..3] OF ST_Inner;    // ring
END_VAR
"""
    plc = make_project(tmp_path, {"ST_Inner": ST_INNER}, {"GVL_Ads": gvl})
    assert plc_version(plc) == "1.2.3"
    assert global_type("GVL_Ads.aBuf", plc) == "ARRAY [0..3] OF ST_Inner"
    assert len(list((tmp_path / "cache").glob("*.json"))) == 1
    with pytest.raises(DeclarationError, match=r"no global 'GVL_Ads\.nope'"):
        global_type("GVL_Ads.nope", plc)


def test_the_cache_follows_the_content(tmp_path: Path) -> None:
    plc = make_project(tmp_path, {"ST_Inner": ST_INNER})
    assert load_declarations(plc).struct("ST_Inner").size == 9
    dut = next((plc / "Demo" / "DemoPlc" / "DUTs").glob("ST_Inner.TcDUT"))
    dut.write_text(_DUT.format(name="ST_Inner", body=ST_INNER.replace("bFlag : BOOL", "n : DINT")))
    assert load_declarations(plc).struct("ST_Inner").size == 12


def test_version_missing(tmp_path: Path) -> None:
    plc = make_project(tmp_path, {"ST_Inner": ST_INNER})
    with pytest.raises(DeclarationError, match="sVersion"):
        plc_version(plc)


def test_unknown_member_type_is_a_clear_error(tmp_path: Path) -> None:
    body = "TYPE ST_Bad :\nSTRUCT\n    a : ST_Missing;\nEND_STRUCT\nEND_TYPE\n"
    plc = make_project(tmp_path, {"ST_Bad": body})
    with pytest.raises(DeclarationError, match=r"ST_Bad\.a: cannot lay out type 'ST_Missing'"):
        load_declarations(plc)


def test_missing_or_ambiguous_plc_dir(tmp_path: Path) -> None:
    with pytest.raises(DeclarationError, match=r"no PLC sources at .*checkout"):
        find_project_dir(tmp_path / "nowhere")
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "x.plcproj").write_text("")
    (tmp_path / "a" / "y.plcproj").write_text("")
    with pytest.raises(DeclarationError, match=r"expected one \.plcproj"):
        find_project_dir(tmp_path / "a")


def test_the_repository_plc_is_the_default() -> None:
    assert find_project_dir().name == "CellPlc"


@pytest.mark.parametrize(
    ("comment", "unit"),
    [
        ("desired contact force F_d [N]", "N"),
        ("retract speed [m/s]", "m/s"),
        ("outward unit normal q1 x [-]", "-"),
        ("desired inertia M_d [N*s^3/m]  ", "N*s^3/m"),
        ("control strategy of the pass", None),
        ("a [bracket] in the middle, none at the end", None),
    ],
)
def test_unit_of(comment: str, unit: str | None) -> None:
    assert unit_of(comment) == unit
