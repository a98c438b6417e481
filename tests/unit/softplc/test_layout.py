"""Golden layouts worked out by hand from TwinCAT 3's rules (see fakes/softplc/layout.py)."""

from __future__ import annotations

import pytest

from fakes.softplc.layout import LayoutError, Layouts, lay_out_program, parse_address
from fakes.softplc.model import (
    POINTER_SIZE,
    AliasType,
    EnumType,
    GlobalList,
    PointerType,
    PouKind,
    PouType,
    ReferenceType,
    StringType,
    VarSection,
)
from fakes.softplc.tables import IG_INPUTS, IG_OUTPUTS, IG_PLC_MEMORY
from tests.unit.softplc.image_models import E, arr, fb, model, struct, v

IN, OUT, IO, LOC = VarSection.INPUT, VarSection.OUTPUT, VarSection.IN_OUT, VarSection.LOCAL


def offsets(layouts: Layouts, t: object) -> dict[str, int]:
    return {f.name: f.offset for f in layouts.fields(t)}  # type: ignore[arg-type]


def test_lreal_after_bool_is_at_offset_8_natural_and_1_packed() -> None:
    natural = struct("ST_N", v("bFlag", E["BOOL"]), v("fVal", E["LREAL"]))
    packed = struct("ST_P", v("bFlag", E["BOOL"]), v("fVal", E["LREAL"]), pack=1)
    lay = Layouts(model([natural, packed]))
    assert offsets(lay, natural) == {"bFlag": 0, "fVal": 8}
    assert lay.size_align(natural) == (16, 8)
    assert offsets(lay, packed) == {"bFlag": 0, "fVal": 1}
    assert lay.size_align(packed) == (9, 1)


def test_infosys_alignment_examples() -> None:
    # InfoSys "Alignment" ST_Test1..3: filler bytes to the next member and to the largest type.
    t1 = struct("ST_Test1", v("fVar", E["LREAL"]), v("nVar1", E["DINT"]), v("nVar2", E["SINT"]))
    t2 = struct("ST_Test2", v("nVar2", E["SINT"]), v("nVar1", E["DINT"]), v("fVar", E["LREAL"]))
    t3 = struct("ST_Test3", v("nVar2", E["SINT"]), v("fVar", E["LREAL"]), v("nVar1", E["DINT"]))
    lay = Layouts(model([t1, t2, t3]))
    assert (offsets(lay, t1), lay.size_align(t1)[0]) == ({"fVar": 0, "nVar1": 8, "nVar2": 12}, 16)
    assert (offsets(lay, t2), lay.size_align(t2)[0]) == ({"nVar2": 0, "nVar1": 4, "fVar": 8}, 16)
    assert (offsets(lay, t3), lay.size_align(t3)[0]) == ({"nVar2": 0, "fVar": 8, "nVar1": 16}, 24)


@pytest.mark.parametrize(("pack", "size"), [(0, 8), (1, 8), (2, 10), (4, 12), (8, 12), (None, 12)])
def test_pack_mode_sizes_of_the_infosys_sample(pack: int | None, size: int) -> None:
    # str_Test {BYTE; DINT; BYTE; INT}: 8 bytes packed, 10 at pack 2, 12 at 4 and 8.
    t = struct(
        "str_Test",
        v("byTest1", E["BYTE"]),
        v("iTest", E["DINT"]),
        v("byTest2", E["BYTE"]),
        v("nValue", E["INT"]),
        pack=pack,
    )
    assert Layouts(model([t])).size_align(t)[0] == size


def test_pack_2_puts_an_lreal_on_an_even_address() -> None:
    t = struct("ST", v("b", E["BYTE"]), v("f", E["LREAL"]), pack=2)
    lay = Layouts(model([t]))
    assert offsets(lay, t) == {"b": 0, "f": 2}
    assert lay.size_align(t) == (10, 2)


def test_strings_are_n_plus_one_bytes_at_any_address() -> None:
    t = struct("ST", v("b", E["BOOL"]), v("s", StringType(80)), v("n", E["INT"]))
    lay = Layouts(model([t]))
    assert offsets(lay, t) == {"b": 0, "s": 1, "n": 82}
    assert lay.size_align(t) == (84, 2)


def test_nested_struct_keeps_its_own_layout_and_alignment() -> None:
    inner = struct("ST_In", v("n", E["DINT"]), v("b", E["BOOL"]))  # 8 bytes, align 4
    outer = struct("ST_Out", v("b", E["BOOL"]), v("st", inner), v("a", arr(inner, 0, 1)))
    lay = Layouts(model([inner, outer]))
    assert lay.size_align(inner) == (8, 4)
    assert offsets(lay, outer) == {"b": 0, "st": 4, "a": 12}
    assert lay.size_align(outer) == (28, 4)


def test_packed_outer_does_not_repack_the_inner_type() -> None:
    inner = struct("ST_In", v("b", E["BOOL"]), v("n", E["DINT"]))  # 8 bytes natural
    outer = struct("ST_Out", v("b", E["BOOL"]), v("st", inner), pack=1)
    lay = Layouts(model([inner, outer]))
    assert offsets(lay, outer) == {"b": 0, "st": 1}
    assert lay.size_align(outer) == (9, 1)


def test_ton_like_fb_has_the_vtable_pointer_first() -> None:
    # The .tmc of a 32-bit target: TON is 224 bits, IN at bit 32, StartTime at bit 192.
    ton = fb(
        "TON",
        v("IN", E["BOOL"], section=IN),
        v("PT", E["TIME"], section=IN),
        v("Q", E["BOOL"], section=OUT),
        v("ET", E["TIME"], section=OUT),
        v("M", E["BOOL"]),
        v("StartTime", E["TIME"]),
    )
    lay = Layouts(model([ton]))
    assert POINTER_SIZE == 4
    assert offsets(lay, ton) == {
        "__VFTABLEPOINTER": 0, "IN": 4, "PT": 8, "Q": 12, "ET": 16, "M": 20, "StartTime": 24,
    }  # fmt: skip
    assert lay.size_align(ton) == (28, 4)


def test_fb_sections_in_declaration_order_in_out_as_pointer_temp_and_stat_left_out() -> None:
    s = struct("ST_Big", v("a", arr(E["LREAL"], 0, 9)))
    f = fb(
        "FB_X",
        v("stRef", s, section=IO),
        v("bIn", E["BOOL"], section=IN),
        v("nTmp", E["LINT"], section=VarSection.TEMP),
        v("nStat", E["LINT"], section=VarSection.STAT),
        v("nMax", E["INT"], constant=True),
        v("fOut", E["LREAL"], section=OUT),
    )
    lay = Layouts(model([s, f]))
    assert offsets(lay, f) == {"__VFTABLEPOINTER": 0, "stRef": 4, "bIn": 8, "nMax": 10, "fOut": 16}
    assert lay.size_align(f) == (24, 8)


def test_each_implemented_interface_adds_a_hidden_pointer() -> None:
    itf = PouType("I_Fmt", PouKind.INTERFACE, [])
    one = fb("FB_One", v("n", E["DINT"]), implements=["I_Fmt"])
    two = fb("FB_Two", v("n", E["DINT"]), implements=["I_Fmt", "I_Other"])
    lay = Layouts(model([itf, one, two]))
    assert offsets(lay, one)["n"] == 8
    assert offsets(lay, two)["n"] == 12


def test_extends_puts_base_members_first_and_starts_after_the_padded_base() -> None:
    base = struct("ST_Base", v("f", E["LREAL"]), v("b", E["BOOL"]))  # 16 bytes
    derived = struct("ST_Derived", v("n", E["INT"]), extends="ST_Base")
    fb_base = fb("FB_Base", v("b", E["BOOL"]), implements=["I_A"])
    fb_derived = fb("FB_Derived", v("n", E["DINT"]), extends="FB_Base", implements=["I_A"])
    lay = Layouts(model([base, derived, fb_base, fb_derived]))
    assert offsets(lay, derived) == {"f": 0, "b": 8, "n": 16}
    assert lay.size_align(derived) == (24, 8)
    assert offsets(lay, fb_derived) == {
        "__VFTABLEPOINTER": 0, "__INTERFACEPOINTER__I_A": 4, "b": 8, "n": 12,
    }  # fmt: skip


def test_pointers_references_interfaces_enums_aliases() -> None:
    itf = PouType("I_X", PouKind.INTERFACE, [])
    enum = EnumType("E_Mode", E["UDINT"], {"A": 0, "B": 1})
    alias = AliasType("T_Count", E["LINT"])
    t = struct(
        "ST",
        v("b", E["BOOL"]),
        v("p", PointerType(E["LREAL"])),
        v("r", ReferenceType(E["INT"])),
        v("i", itf),
        v("e", enum),
        v("c", alias),
    )
    lay = Layouts(model([itf, enum, alias, t]))
    assert offsets(lay, t) == {"b": 0, "p": 4, "r": 8, "i": 12, "e": 16, "c": 24}
    assert lay.size_align(t) == (32, 8)


def test_union_members_share_offset_zero() -> None:
    u = struct("U", v("n", E["DINT"]), v("a", arr(E["BYTE"], 0, 5)), is_union=True)
    lay = Layouts(model([u]))
    assert offsets(lay, u) == {"n": 0, "a": 0}
    assert lay.size_align(u) == (8, 4)


def test_bad_pack_mode_and_self_containment_are_load_errors() -> None:
    with pytest.raises(LayoutError, match="pack_mode 3"):
        t = struct("ST", v("n", E["INT"]), pack=3)
        Layouts(model([t])).size_align(t)
    loop = struct("ST_Loop", v("n", E["INT"]))
    loop.members.append(v("me", loop))
    with pytest.raises(LayoutError, match="contains itself"):
        Layouts(model([loop])).size_align(loop)


def cell_io_model() -> tuple[object, ...]:
    ft = struct(
        "ST_FtInput",
        *[v(n, E["DINT"]) for n in ("nFx", "nFy", "nFz", "nTx", "nTy", "nTz")],
        v("nStatus", E["UDINT"]),
        v("nSampleCounter", E["UDINT"]),
        pack=1,
    )
    axis_in = struct(
        "ST_Cia402In",
        v("nStatusword", E["UINT"]),
        v("nModeDisplay", E["SINT"]),
        v("nPosition", E["DINT"]),
        v("nVelocity", E["DINT"]),
        v("nErrorCode", E["UINT"]),
        pack=1,
    )
    axis_out = struct(
        "ST_Cia402Out",
        v("nControlword", E["UINT"]),
        v("nModeOfOperation", E["SINT"]),
        v("nTargetVelocity", E["DINT"]),
        pack=1,
    )
    gvl = GlobalList(
        "GVL_IO",
        [
            v("stFtIn", ft, location="%I*"),
            v("aAxisIn", arr(axis_in, 1, 3), location="%I*"),
            v("aAxisOut", arr(axis_out, 1, 3), location="%Q*"),
            v("bEStopOk", E["BOOL"], location="%I*"),
            v("nCycles", E["UDINT"]),
        ],
        qualified_only=True,
    )
    return ft, axis_in, axis_out, gvl


def test_cell_process_image_layout() -> None:
    ft, axis_in, axis_out, gvl = cell_io_model()
    m = model([ft, axis_in, axis_out], [gvl])  # type: ignore[list-item]
    lay = Layouts(m)
    assert lay.size_align(ft) == (32, 1)
    assert lay.size_align(axis_in) == (13, 1)
    assert lay.size_align(axis_out) == (7, 1)
    image = lay_out_program(m, lay)
    where = {p.full_name: (p.index_group, p.index_offset, p.size) for p in image.placements}
    assert where == {
        "GVL_IO.stFtIn": (IG_INPUTS, 0, 32),
        "GVL_IO.aAxisIn": (IG_INPUTS, 32, 39),
        "GVL_IO.aAxisOut": (IG_OUTPUTS, 0, 21),
        "GVL_IO.bEStopOk": (IG_INPUTS, 71, 1),
        "GVL_IO.nCycles": (IG_PLC_MEMORY, 0, 4),
    }
    assert image.area_sizes[IG_INPUTS] == 72
    assert image.area_sizes[IG_OUTPUTS] == 24


def test_gvls_and_programs_are_aligned_blocks_in_model_order() -> None:
    g1 = GlobalList("GVL_A", [v("b", E["BOOL"])])
    g2 = GlobalList("GVL_B", [v("f", E["LREAL"]), v("c", E["INT"], constant=True)])
    main = PouType(
        "MAIN",
        PouKind.PROGRAM,
        [v("n", E["INT"]), v("t", E["LREAL"], section=VarSection.TEMP), v("x", E["BYTE"])],
    )
    image = lay_out_program(model([], [g1, g2], [main]))
    where = {p.full_name: p.index_offset for p in image.placements}
    assert where == {"GVL_A.b": 0, "GVL_B.f": 8, "GVL_B.c": 16, "MAIN.n": 24, "MAIN.x": 26}
    assert image.block_offsets == {"GVL_A": 0, "GVL_B": 8, "MAIN": 24}


def test_addresses() -> None:
    assert parse_address("%I*") == (IG_INPUTS, None)
    assert parse_address("%QW4") == (IG_OUTPUTS, 4)
    assert parse_address("%ib7") == (IG_INPUTS, 7)
    with pytest.raises(LayoutError, match="single-bit"):
        parse_address("%IX7.5")
    with pytest.raises(LayoutError, match="not an address"):
        parse_address("%Z*")


def test_fixed_addresses_are_byte_offsets() -> None:
    gvl = GlobalList(
        "GVL", [v("w", E["WORD"], location="%IW2"), v("d", E["DWORD"], location="%ID8")]
    )
    image = lay_out_program(model([], [gvl]))
    assert [(p.index_group, p.index_offset) for p in image.placements] == [
        (IG_INPUTS, 2),
        (IG_INPUTS, 8),
    ]


def test_at_star_inside_a_function_block_is_a_member_and_a_fixed_address_is_refused() -> None:
    f = fb("FB_Io", v("bIn", E["BOOL"], location="%I*"), v("nOut", E["INT"], location="%Q*"))
    plain = fb("FB_Plain", v("bIn", E["BOOL"]), v("nOut", E["INT"]))
    lay = Layouts(model([f, plain]))
    assert lay.size_align(f) == lay.size_align(plain)  # laid out like any member
    fixed = fb("FB_Fixed", v("bIn", E["BOOL"], location="%IX0.0"))
    with pytest.raises(LayoutError, match=r"AT %IX0.0 in a FUNCTION_BLOCK: only %I\* / %Q\*"):
        Layouts(model([fixed])).size_align(fixed)
