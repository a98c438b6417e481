"""Memory image: bytes of live values, partial reads and writes, errors, symbols and types."""

from __future__ import annotations

import struct
from types import SimpleNamespace
from typing import Any

import pytest

from fakes.softplc.image import MemoryImage
from fakes.softplc.model import (
    EnumType,
    GlobalList,
    PouKind,
    PouType,
    ReferenceType,
    StringType,
    VarSection,
)
from fakes.softplc.tables import (
    ADST_BIGTYPE,
    ADST_BIT,
    ADST_INT16,
    ADST_REAL64,
    ADST_STRING,
    IG_INPUTS,
    IG_OUTPUTS,
    IG_PLC_MEMORY,
    ImageError,
)
from tests.unit.softplc.image_models import E, arr, fb, instances, model, v
from tests.unit.softplc.image_models import struct as st
from tests.unit.softplc.test_layout import cell_io_model

SAMPLE = st(
    "ST_Sample",
    v("nCycle", E["UDINT"]),
    v("bValid", E["BOOL"]),
    v("fFz", E["LREAL"]),
    v("aPos", arr(E["LREAL"], 1, 3)),
    v("sTag", StringType(5)),
    v("eMode", EnumType("E_Mode", E["INT"], {"IDLE": 0, "RUN": 1})),
)  # nCycle 0, bValid 4, fFz 8, aPos 16..40, sTag 40..46, eMode 46, size 48


def sample_image(n: int = 8) -> tuple[MemoryImage, Any]:
    ctrl = fb(
        "FB_Ctrl",
        v("fIn", E["LREAL"], section=VarSection.INPUT),
        v("fOut", E["LREAL"], section=VarSection.OUTPUT),
        v("nMax", E["INT"], constant=True),
        v("rRef", ReferenceType(E["LREAL"])),
    )  # vtable 0, fIn 8, fOut 16, nMax 24, rRef 28, size 32
    gvl = GlobalList(
        "GVL_Ads",
        [v("nIndex", E["UDINT"]), v("aSamples", arr(SAMPLE, 0, n - 1))],
        qualified_only=True,
    )
    main = PouType("MAIN", PouKind.PROGRAM, [v("fbCtrl", ctrl), v("bRun", E["BOOL"])])
    m = model([SAMPLE, ctrl], [gvl], [main])
    inst = instances(m)
    inst["MAIN"].fbCtrl.nMax = 7  # type: ignore[attr-defined]
    return MemoryImage(m, inst), inst


def fill(sample: Any, i: int) -> None:
    sample.nCycle = 1000 + i
    sample.bValid = i % 2 == 0
    sample.fFz = -0.5 * i
    sample.aPos[:] = [i + 0.25, i + 0.5, i + 0.75]
    sample.sTag = f"s{i}"
    sample.eMode = 1


def expected_sample(i: int) -> bytes:
    tag = f"s{i}".encode().ljust(6, b"\0")
    return struct.pack(
        "<I?3xd3d6sh", 1000 + i, i % 2 == 0, -0.5 * i, i + 0.25, i + 0.5, i + 0.75, tag, 1
    )


def test_symbols_have_full_names_offsets_sizes_and_types() -> None:
    image, _ = sample_image()
    syms = {s.name: s for s in image.symbols()}
    assert list(syms) == ["GVL_Ads.nIndex", "GVL_Ads.aSamples", "MAIN.fbCtrl", "MAIN.bRun"]
    samples = syms["GVL_Ads.aSamples"]
    assert (samples.index_group, samples.index_offset, samples.size) == (IG_PLC_MEMORY, 8, 384)
    assert samples.type_name == "ARRAY [0..7] OF ST_Sample"
    assert samples.ads_type == ADST_BIGTYPE
    ctrl = syms["MAIN.fbCtrl"]
    assert (ctrl.index_offset, ctrl.size, ctrl.type_name) == (392, 32, "FB_Ctrl")
    assert syms["MAIN.bRun"].ads_type == ADST_BIT


def test_lookup_of_member_and_element_paths_is_case_insensitive() -> None:
    image, _ = sample_image()
    fz = image.lookup("gvl_ads.ASAMPLES[3].ffz")
    assert (fz.name, fz.index_offset, fz.size, fz.ads_type) == (
        "GVL_Ads.aSamples[3].fFz", 8 + 3 * 48 + 8, 8, ADST_REAL64,
    )  # fmt: skip
    pos = image.lookup("GVL_Ads.aSamples[7].aPos[3]")
    assert pos.index_offset == 8 + 7 * 48 + 16 + 16
    out = image.lookup("MAIN.fbCtrl.fOut")
    assert (out.index_offset, out.type_name) == (392 + 16, "LREAL")
    assert image.lookup("MAIN.fbCtrl.nMax").flags & 0x20  # read-only
    assert image.lookup("GVL_Ads.aSamples[0].sTag").ads_type == ADST_STRING
    for bad in ("GVL_Ads.aSamples[8]", "GVL_Ads.nope", "MAIN.fbCtrl.__VFTABLEPOINTER", "X"):
        with pytest.raises(ImageError) as err:
            image.lookup(bad)
        assert err.value.ads_error == 0x710


def test_read_of_a_struct_element_and_of_a_batch() -> None:
    image, inst = sample_image()
    for i, s in enumerate(inst["GVL_Ads"].aSamples):
        fill(s, i)
    sym = image.lookup("GVL_Ads.aSamples[2]")
    assert image.read_bytes(IG_PLC_MEMORY, sym.index_offset, 48) == expected_sample(2)
    batch = image.read_bytes(IG_PLC_MEMORY, sym.index_offset, 3 * 48)
    assert batch == b"".join(expected_sample(i) for i in (2, 3, 4))


def test_partial_reads_cut_any_range() -> None:
    image, inst = sample_image()
    for i, s in enumerate(inst["GVL_Ads"].aSamples):
        fill(s, i)
    inst["GVL_Ads"].nIndex = 0xA1B2C3D4
    full = image.read_bytes(IG_PLC_MEMORY, 0, image.area_size(IG_PLC_MEMORY))
    for start, length in [(1, 2), (5, 13), (8 + 40, 3), (30, 100), (8 + 47, 50), (0, 431)]:
        assert image.read_bytes(IG_PLC_MEMORY, start, length) == full[start : start + length]
    assert full[0:4] == struct.pack("<I", 0xA1B2C3D4)
    assert full[4:8] == b"\0" * 4  # gap between blocks


def test_fb_reads_its_vtable_pointer_constant_and_reference() -> None:
    image, inst = sample_image()
    ctrl = inst["MAIN"].fbCtrl
    ctrl.fIn, ctrl.fOut = 1.5, -2.0
    raw = image.read_bytes(IG_PLC_MEMORY, 392, 32)
    vtable, f_in, f_out, n_max, ref = struct.unpack("<I4xddh2xI", raw)
    assert vtable != 0 and (f_in, f_out, n_max) == (1.5, -2.0, 7)
    assert ref == 0  # unbound reference
    ctrl.rRef = object()
    assert struct.unpack_from("<I", image.read_bytes(IG_PLC_MEMORY, 392 + 28, 4))[0] != 0


def test_write_of_one_member_changes_only_that_member() -> None:
    image, inst = sample_image()
    s = inst["GVL_Ads"].aSamples[5]
    fill(s, 5)
    sym = image.lookup("GVL_Ads.aSamples[5].fFz")
    image.write_bytes(IG_PLC_MEMORY, sym.index_offset, struct.pack("<d", 42.0))
    assert s.fFz == 42.0
    assert (s.nCycle, s.aPos, s.sTag) == (1005, [5.25, 5.5, 5.75], "s5")


def test_partial_write_inside_a_scalar_and_across_members() -> None:
    image, inst = sample_image()
    s = inst["GVL_Ads"].aSamples[0]
    fill(s, 0)
    base = image.lookup("GVL_Ads.aSamples[0]").index_offset
    image.write_bytes(IG_PLC_MEMORY, base + 1, b"\x01")  # second byte of nCycle (1000 = 0x3E8)
    assert s.nCycle == 0x1E8
    # bytes 4..11: bValid, padding, first 4 bytes of fFz
    before = bytearray(image.read_bytes(IG_PLC_MEMORY, base, 48))
    patch = b"\x01" + b"\xff" * 3 + struct.pack("<d", 3.0)[:4]
    image.write_bytes(IG_PLC_MEMORY, base + 4, patch)
    after = image.read_bytes(IG_PLC_MEMORY, base, 48)
    before[4] = 1
    before[8:12] = patch[4:]
    assert after == bytes(before)  # padding stays zero, the rest of fFz kept its bytes
    assert s.bValid is True


def test_string_write_keeps_the_nul_terminator_semantics() -> None:
    image, inst = sample_image()
    sym = image.lookup("GVL_Ads.aSamples[1].sTag")
    image.write_bytes(IG_PLC_MEMORY, sym.index_offset, b"abc\0zz")
    assert inst["GVL_Ads"].aSamples[1].sTag == "abc"
    inst["GVL_Ads"].aSamples[1].sTag = "toolongtag"
    assert image.read_bytes(IG_PLC_MEMORY, sym.index_offset, 6) == b"toolo\0"


def test_read_modify_write_of_a_whole_fb_is_accepted_but_pointer_changes_are_refused() -> None:
    image, inst = sample_image()
    ctrl = inst["MAIN"].fbCtrl
    raw = bytearray(image.read_bytes(IG_PLC_MEMORY, 392, 32))
    raw[8:16] = struct.pack("<d", 9.5)
    image.write_bytes(IG_PLC_MEMORY, 392, bytes(raw))
    assert ctrl.fIn == 9.5
    for offset, data in [(392, b"\0\0\0\0"), (392 + 24, b"\x08\0"), (392 + 28, b"\x01")]:
        with pytest.raises(ImageError) as err:
            image.write_bytes(IG_PLC_MEMORY, offset, data)
        assert err.value.ads_error == 0x706
    assert ctrl.nMax == 7


def test_a_refused_write_changes_nothing() -> None:
    image, inst = sample_image()
    ctrl = inst["MAIN"].fbCtrl
    raw = bytearray(image.read_bytes(IG_PLC_MEMORY, 392, 32))
    raw[8:16] = struct.pack("<d", 9.5)
    raw[24] = 99  # the constant
    with pytest.raises(ImageError):
        image.write_bytes(IG_PLC_MEMORY, 392, bytes(raw))
    assert ctrl.fIn == 0.0


def test_area_errors() -> None:
    image, _ = sample_image()
    size = image.area_size(IG_PLC_MEMORY)
    cases = [
        (0x1234, 0, 4, 0x702),
        (IG_PLC_MEMORY, size + 1, 1, 0x703),
        (IG_PLC_MEMORY, size - 2, 4, 0x705),
    ]
    for group, offset, length, code in cases:
        with pytest.raises(ImageError) as err:
            image.read_bytes(group, offset, length)
        assert err.value.ads_error == code
        with pytest.raises(ImageError) as err:
            image.write_bytes(group, offset, b"\0" * length)
        assert err.value.ads_error == code


def test_a_value_of_the_wrong_type_is_reported_with_its_name() -> None:
    image, inst = sample_image()
    inst["GVL_Ads"].nIndex = "oops"
    with pytest.raises(ImageError, match=r"GVL_Ads\.nIndex"):
        image.read_bytes(IG_PLC_MEMORY, 0, 4)


def test_process_image_of_the_cell() -> None:
    ft, axis_in, axis_out, gvl = cell_io_model()
    m = model([ft, axis_in, axis_out], [gvl])  # type: ignore[list-item]
    inst = instances(m)
    io: Any = inst["GVL_IO"]
    image = MemoryImage(m, inst)
    frame = struct.pack("<6iII", 1, -2, 3, -4, 5, -6, 0x80000000, 77)
    axes = b"".join(struct.pack("<HbiiH", 0x27, 9, 100 * k, -k, 0) for k in (1, 2, 3))
    image.write_process_inputs(frame + axes + b"\x01")
    assert (io.stFtIn.nFy, io.stFtIn.nStatus, io.stFtIn.nSampleCounter) == (-2, 0x80000000, 77)
    assert [a.nPosition for a in io.aAxisIn] == [100, 200, 300]
    assert io.bEStopOk is True
    io.aAxisOut[2].nTargetVelocity = -12345
    io.aAxisOut[0].nControlword = 0x0F
    out = image.process_outputs()
    assert len(out) == 24
    assert struct.unpack_from("<Hbi", out, 0) == (0x0F, 0, 0)
    assert struct.unpack_from("<Hbi", out, 14) == (0, 0, -12345)
    assert image.lookup("GVL_IO.aAxisOut[3].nTargetVelocity").index_group == IG_OUTPUTS
    assert image.lookup("GVL_IO.stFtIn.nFz").index_group == IG_INPUTS


def test_data_type_table_lists_dependencies_first_with_member_offsets() -> None:
    image, _ = sample_image()
    names = [e.name for e in image.data_types()]
    assert names.index("ST_Sample") < names.index("ARRAY [0..7] OF ST_Sample")
    assert names.index("E_Mode") < names.index("ST_Sample")
    sample = image.data_type("st_sample")
    assert [(m.name, m.offset, m.size) for m in sample.members] == [
        ("nCycle", 0, 4), ("bValid", 4, 1), ("fFz", 8, 8), ("aPos", 16, 24), ("sTag", 40, 6),
        ("eMode", 46, 2),
    ]  # fmt: skip
    assert sample.size == 48
    ctrl = image.data_type("FB_Ctrl")
    assert [m.name for m in ctrl.members] == ["fIn", "fOut", "nMax", "rRef"]
    assert image.data_type("ARRAY [0..7] OF ST_Sample").array_dims == ((0, 8),)
    mode = image.data_type("E_Mode")
    assert (mode.ads_type, mode.base_type, mode.enum_values) == (
        ADST_INT16, "INT", (("IDLE", 0), ("RUN", 1)),
    )  # fmt: skip
    with pytest.raises(ImageError):
        image.data_type("ST_Nope")


def test_reader_follows_live_values() -> None:
    image, inst = sample_image()
    read = image.reader(IG_PLC_MEMORY, 0, 4)
    for n in (1, 2, 0xFFFFFFFF):
        inst["GVL_Ads"].nIndex = n
        assert read() == struct.pack("<I", n)


def test_multidimensional_array_is_row_major() -> None:
    from fakes.softplc.model import ArrayType

    grid = ArrayType(E["INT"], [(1, 2), (0, 2)])
    gvl = GlobalList("GVL", [v("aGrid", grid)])
    m = model([], [gvl])
    inst = {"GVL": SimpleNamespace(aGrid=[0, 1, 2, 10, 11, 12])}
    image = MemoryImage(m, inst)
    sym = image.lookup("GVL.aGrid[2, 1]")
    assert sym.index_offset == 8 and sym.name == "GVL.aGrid[2,1]"
    assert image.read_bytes(IG_PLC_MEMORY, sym.index_offset, 2) == struct.pack("<h", 11)


def test_structs_too_big_to_flatten_read_and_write_member_by_member() -> None:
    from fakes.softplc.image_codec import FlatStructPlan, StructPlan

    big = st("ST_Big", v("b", E["BOOL"]), v("aData", arr(E["INT"], 0, 999)), v("f", E["LREAL"]))
    gvl = GlobalList("GVL", [v("stBig", big)])
    m = model([big], [gvl])
    inst = instances(m)
    obj: Any = inst["GVL"]
    obj.stBig.aData[:] = list(range(-500, 500))
    obj.stBig.f = 0.125
    image = MemoryImage(m, inst)
    assert isinstance(image.plans.plan(big), StructPlan)
    assert not isinstance(image.plans.plan(big), FlatStructPlan)
    whole = image.read_bytes(IG_PLC_MEMORY, 0, 2016)
    assert whole[2:4] == struct.pack("<h", -500) and whole[2008:] == struct.pack("<d", 0.125)
    assert image.read_bytes(IG_PLC_MEMORY, 1001, 7) == whole[1001:1008]
    image.write_bytes(IG_PLC_MEMORY, 3, b"\x7f\x01\x00")  # high byte of [0], all of [1]
    assert obj.stBig.aData[:3] == [struct.unpack("<h", whole[2:3] + b"\x7f")[0], 1, -498]


def test_ads_type_ids_follow_twincat() -> None:
    from fakes.softplc.image_types import POINTER_ADS_TYPE, ads_type_of
    from fakes.softplc.model import AliasType, PointerType
    from fakes.softplc.tables import ADST_INT32, ADST_UINT8, ADST_UINT32, ADST_UINT64

    enum = EnumType("E_B", E["BYTE"], {"A": 1})
    assert ads_type_of(enum) == ADST_UINT8
    assert ads_type_of(arr(enum, 0, 3)) == ADST_UINT8
    assert ads_type_of(AliasType("T_N", E["DINT"])) == ADST_INT32
    assert ads_type_of(E["TIME"]) == ADST_UINT32 and ads_type_of(E["LTIME"]) == ADST_UINT64
    assert ads_type_of(PointerType(E["LREAL"])) == POINTER_ADS_TYPE == ADST_UINT32
    assert ads_type_of(arr(SAMPLE, 0, 1)) == ADST_BIGTYPE


def test_time_and_date_values_are_their_integer_counts() -> None:
    gvl = GlobalList("GVL", [v("tDelay", E["TIME"]), v("tLong", E["LTIME"]), v("dtNow", E["DT"])])
    m = model([], [gvl])
    image = MemoryImage(m, {"GVL": SimpleNamespace(tDelay=1500, tLong=2**40, dtNow=1_700_000_000)})
    raw = image.read_bytes(IG_PLC_MEMORY, 0, 24)
    assert struct.unpack("<I4xQI4x", raw) == (1500, 2**40, 1_700_000_000)


def test_comments_attributes_and_aliases_reach_the_tables() -> None:
    from fakes.softplc.model import AliasType

    alias = AliasType("T_Counts", E["DINT"], comment="raw sensor counts")
    gvl = GlobalList(
        "GVL",
        [v("nFz", alias, comment="force z [counts]", attributes={"monitoring": "call"})],
    )
    image = MemoryImage(model([alias], [gvl]), {"GVL": SimpleNamespace(nFz=-3)})
    sym = image.lookup("GVL.nFz")
    assert (sym.type_name, sym.comment, sym.attributes) == (
        "T_Counts", "force z [counts]", {"monitoring": "call"},
    )  # fmt: skip
    entry = image.data_type("T_Counts")
    assert (entry.base_type, entry.size, entry.comment) == ("DINT", 4, "raw sensor counts")
    assert image.read_bytes(IG_PLC_MEMORY, 0, 4) == struct.pack("<i", -3)
