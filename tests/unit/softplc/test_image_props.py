"""Properties of the memory image over random values, ranges and writes (hypothesis)."""

from __future__ import annotations

import struct
from typing import Any

from hypothesis import given, settings
from hypothesis import strategies as st

from fakes.softplc.image import MemoryImage
from fakes.softplc.model import GlobalList, StringType
from fakes.softplc.tables import IG_PLC_MEMORY
from tests.unit.softplc.image_models import E, arr, instances, model, v
from tests.unit.softplc.image_models import struct as mk_struct

PACKED = mk_struct(
    "ST_Packed",
    v("nA", E["UINT"]),
    v("nB", E["SINT"]),
    v("nC", E["DINT"]),
    v("nD", E["ULINT"]),
    pack=1,
)  # 15 bytes, integers only: any byte pattern is a valid value
NATURAL = mk_struct(
    "ST_Natural",
    v("b", E["BOOL"]),
    v("f", E["LREAL"]),
    v("r", E["REAL"]),
    v("s", StringType(7)),
    v("a", arr(E["INT"], -1, 1)),
    v("st", PACKED),
)
GVL = GlobalList(
    "GVL",
    [v("aPacked", arr(PACKED, 0, 9)), v("stNat", NATURAL), v("aNat", arr(NATURAL, 1, 4))],
)
MODEL = model([PACKED, NATURAL], [GVL])

ints = {
    "UINT": st.integers(0, 0xFFFF),
    "SINT": st.integers(-128, 127),
    "DINT": st.integers(-(2**31), 2**31 - 1),
    "ULINT": st.integers(0, 2**64 - 1),
    "INT": st.integers(-(2**15), 2**15 - 1),
}
f32 = st.floats(width=32, allow_nan=False)
packed_values = st.tuples(ints["UINT"], ints["SINT"], ints["DINT"], ints["ULINT"])
natural_values = st.tuples(
    st.booleans(),
    st.floats(allow_nan=False),
    f32,
    st.text(st.characters(min_codepoint=32, max_codepoint=126), max_size=7),
    st.lists(ints["INT"], min_size=3, max_size=3),
    packed_values,
)


def set_packed(obj: Any, vals: tuple[int, int, int, int]) -> None:
    obj.nA, obj.nB, obj.nC, obj.nD = vals


def set_natural(obj: Any, vals: tuple[Any, ...]) -> None:
    obj.b, obj.f, obj.r, obj.s, obj.a, packed = vals
    set_packed(obj.st, packed)


def build(packed: list[Any], nat: list[Any]) -> tuple[MemoryImage, Any]:
    inst = instances(MODEL)
    gvl: Any = inst["GVL"]
    for obj, vals in zip(gvl.aPacked, packed, strict=True):
        set_packed(obj, vals)
    set_natural(gvl.stNat, nat[0])
    for obj, vals in zip(gvl.aNat, nat[1:], strict=True):
        set_natural(obj, vals)
    return MemoryImage(MODEL, inst), gvl


values = st.tuples(
    st.lists(packed_values, min_size=10, max_size=10),
    st.lists(natural_values, min_size=5, max_size=5),
)


@settings(max_examples=60, deadline=None)
@given(values, st.data())
def test_any_range_reads_the_same_bytes_as_the_whole_area(vals: Any, data: st.DataObject) -> None:
    image, _ = build(*vals)
    size = image.area_size(IG_PLC_MEMORY)
    whole = image.read_bytes(IG_PLC_MEMORY, 0, size)
    for _ in range(10):
        start = data.draw(st.integers(0, size))
        length = data.draw(st.integers(0, size - start))
        assert image.read_bytes(IG_PLC_MEMORY, start, length) == whole[start : start + length]


@settings(max_examples=40, deadline=None)
@given(values)
def test_writing_back_what_was_read_changes_nothing(vals: Any) -> None:
    image, gvl = build(*vals)
    size = image.area_size(IG_PLC_MEMORY)
    whole = image.read_bytes(IG_PLC_MEMORY, 0, size)
    image.write_bytes(IG_PLC_MEMORY, 0, whole)
    assert image.read_bytes(IG_PLC_MEMORY, 0, size) == whole
    assert (gvl.stNat.s, gvl.stNat.a) == (vals[1][0][3], vals[1][0][4])


@settings(max_examples=60, deadline=None)
@given(values, st.data())
def test_random_writes_into_integer_structs_land_byte_exact(vals: Any, data: st.DataObject) -> None:
    image, gvl = build(*vals)
    ring = image.lookup("GVL.aPacked")
    before = image.read_bytes(IG_PLC_MEMORY, ring.index_offset, ring.size)
    start = data.draw(st.integers(0, ring.size - 1))
    patch = data.draw(st.binary(min_size=1, max_size=ring.size - start))
    image.write_bytes(IG_PLC_MEMORY, ring.index_offset + start, patch)
    after = image.read_bytes(IG_PLC_MEMORY, ring.index_offset, ring.size)
    assert after == before[:start] + patch + before[start + len(patch) :]
    k = data.draw(st.integers(0, 9))
    raw = after[15 * k : 15 * k + 15]
    assert struct.unpack("<HbiQ", raw) == (
        gvl.aPacked[k].nA, gvl.aPacked[k].nB, gvl.aPacked[k].nC, gvl.aPacked[k].nD,
    )  # fmt: skip
