"""The memory image of a loaded ST program: bytes follow the cycles, writes reach the code."""

from __future__ import annotations

import struct
import uuid
from pathlib import Path
from typing import Any

import pytest

from fakes.softplc.tables import IG_INPUTS, IG_OUTPUTS, IG_PLC_MEMORY, ImageError

HEAD = '<?xml version="1.0" encoding="utf-8"?>\n<TcPlcObject Version="1.1.0.1">\n'
DUT = """{attribute 'pack_mode' := '1'}
TYPE ST_Frame :
STRUCT
    nCount : UDINT;  // cycles seen
    bOn : BOOL;      // mirrors bEnable
    fGain : LREAL := 2.5;
    fOut : LREAL;    // fGain * nCount
END_STRUCT
END_TYPE
"""
GVL = """{attribute 'qualified_only'}
VAR_GLOBAL
    stFrame : ST_Frame;
    bEnable : BOOL := TRUE;
    nIn AT %I* : INT;
    nOut AT %Q* : DINT;
END_VAR
"""
FB = """FUNCTION_BLOCK FB_Acc
VAR_INPUT
    nStep : INT;
END_VAR
VAR_OUTPUT
    nSum : DINT;
END_VAR
VAR CONSTANT
    nLimit : DINT := 1000;
END_VAR
"""
FB_BODY = "nSum := MIN(nSum + nStep, nLimit);"
MAIN = """PROGRAM MAIN
VAR
    bFlag : BOOL;
    fbAcc : FB_Acc;
END_VAR
"""
MAIN_BODY = """GVL_T.stFrame.nCount := GVL_T.stFrame.nCount + 1;
GVL_T.stFrame.bOn := GVL_T.bEnable;
GVL_T.stFrame.fOut := GVL_T.stFrame.fGain * GVL_T.stFrame.nCount;
fbAcc(nStep := GVL_T.nIn);
GVL_T.nOut := fbAcc.nSum;
"""


def _gid() -> str:
    return "{" + str(uuid.uuid4()) + "}"


def _write(root: Path) -> Path:
    files = {
        "DUTs/ST_Frame.TcDUT": f'  <DUT Name="ST_Frame" Id="{_gid()}">'
        f"<Declaration><![CDATA[{DUT}]]></Declaration></DUT>",
        "GVLs/GVL_T.TcGVL": f'  <GVL Name="GVL_T" Id="{_gid()}">'
        f"<Declaration><![CDATA[{GVL}]]></Declaration></GVL>",
        "POUs/FB_Acc.TcPOU": f'  <POU Name="FB_Acc" Id="{_gid()}" SpecialFunc="None">'
        f"<Declaration><![CDATA[{FB}]]></Declaration>"
        f"<Implementation><ST><![CDATA[{FB_BODY}]]></ST></Implementation></POU>",
        "POUs/MAIN.TcPOU": f'  <POU Name="MAIN" Id="{_gid()}" SpecialFunc="None">'
        f"<Declaration><![CDATA[{MAIN}]]></Declaration>"
        f"<Implementation><ST><![CDATA[{MAIN_BODY}]]></ST></Implementation></POU>",
        "PlcTask.TcTTO": f'  <Task Name="PlcTask" Id="{_gid()}"><CycleTime>1000</CycleTime>'
        "<Priority>20</Priority><PouCall><Name>MAIN</Name></PouCall></Task>",
    }
    for rel, body in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(HEAD + body + "\n</TcPlcObject>\n")
    items = "".join(
        f'<Compile Include="{rel.replace("/", chr(92))}"><SubType>Code</SubType></Compile>'
        for rel in files
    )
    proj = root / "T.plcproj"
    proj.write_text(
        '<?xml version="1.0" encoding="utf-8"?>\n<Project '
        'xmlns="http://schemas.microsoft.com/developer/msbuild/2003">'
        f"<PropertyGroup><Name>T</Name></PropertyGroup><ItemGroup>{items}</ItemGroup></Project>\n"
    )
    return proj


@pytest.fixture(scope="module")
def rt(tmp_path_factory: pytest.TempPathFactory) -> Any:
    from fakes.softplc import load_project

    runtime = load_project(_write(tmp_path_factory.mktemp("proj")))
    assert runtime.image is not None
    return runtime


def test_symbols_of_the_loaded_program(rt: Any) -> None:
    syms = {s.name: s for s in rt.image.symbols()}
    frame = syms["GVL_T.stFrame"]
    assert (frame.index_group, frame.size, frame.type_name) == (IG_PLC_MEMORY, 21, "ST_Frame")
    assert (syms["GVL_T.nIn"].index_group, syms["GVL_T.nIn"].size) == (IG_INPUTS, 2)
    assert (syms["GVL_T.nOut"].index_group, syms["GVL_T.nOut"].size) == (IG_OUTPUTS, 4)
    acc = rt.image.data_type("FB_Acc")
    # vtable pointer 0..3, nStep 4, nSum 8, the VAR CONSTANT nLimit 12
    assert [(m.name, m.offset) for m in acc.members] == [("nStep", 4), ("nSum", 8), ("nLimit", 12)]


def test_bytes_follow_the_cycles_and_writes_reach_the_program(rt: Any) -> None:
    image = rt.image
    frame = image.lookup("GVL_T.stFrame")
    rt.run(3)
    raw = image.read_bytes(IG_PLC_MEMORY, frame.index_offset, 21)
    count, on, gain, out = struct.unpack("<I?dd", raw)
    assert (count, on, gain) == (rt.read("GVL_T.stFrame.nCount"), True, 2.5)
    assert out == pytest.approx(2.5 * count)
    gain_sym = image.lookup("GVL_T.stFrame.fGain")
    image.write_bytes(IG_PLC_MEMORY, gain_sym.index_offset, struct.pack("<d", -1.0))
    enable = image.lookup("GVL_T.bEnable")
    image.write_bytes(IG_PLC_MEMORY, enable.index_offset, b"\x00")
    rt.run(1)
    assert rt.read("GVL_T.stFrame.fOut") == -1.0 * rt.read("GVL_T.stFrame.nCount")
    assert rt.read("GVL_T.stFrame.bOn") is False


def test_process_image_in_and_out(rt: Any) -> None:
    image = rt.image
    image.write_process_inputs(struct.pack("<h", 400))
    rt.run(2)
    total = rt.read("MAIN.fbAcc.nSum")
    assert total >= 800 and struct.unpack("<i", image.process_outputs()[:4])[0] == total
    rt.run(5)
    assert struct.unpack("<i", image.process_outputs()[:4])[0] == 1000  # MIN with nLimit


def test_the_constant_in_the_fb_reads_but_refuses_writes(rt: Any) -> None:
    limit = rt.image.lookup("MAIN.fbAcc.nLimit")
    assert rt.image.read_bytes(IG_PLC_MEMORY, limit.index_offset, 4) == struct.pack("<i", 1000)
    with pytest.raises(ImageError) as err:
        rt.image.write_bytes(IG_PLC_MEMORY, limit.index_offset, struct.pack("<i", 5))
    assert err.value.ads_error == 0x706
