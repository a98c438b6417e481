"""The image's readers of whole scalars and batches: the same bytes as the general serialiser."""

from __future__ import annotations

from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fakes.softplc.image import MemoryImage
from fakes.softplc.image_readers import leaf_path
from fakes.softplc.model import GlobalList, StringType
from fakes.softplc.tables import IG_PLC_MEMORY, ImageError
from tests.unit.softplc.image_models import E, arr, instances, model, v
from tests.unit.softplc.image_models import struct as mk_struct

PAIR = mk_struct("ST_Pair", v("nA", E["UINT"]), v("fB", E["LREAL"]))
BIG = mk_struct(  # more leaves than a flat plan takes: packed member by member
    "ST_Big", v("nHead", E["UDINT"]), v("aRing", arr(E["INT"], 0, 599)), v("stPair", PAIR)
)
NEST = mk_struct(  # flat, leaves two steps deep
    "ST_Nest", v("nX", E["INT"]), v("stPair", PAIR), v("aW", arr(E["WORD"], 0, 1))
)
GVL = GlobalList(
    "GVL",
    [
        v("bFlag", E["BOOL"]),
        v("nCount", E["UDINT"]),
        v("sName", StringType(9)),
        v("aPairs", arr(PAIR, 1, 3)),
        v("stBig", BIG),
        v("aWords", arr(E["WORD"], 0, 4)),
        v("stNest", NEST),
    ],
)
MODEL = model([PAIR, BIG, NEST], [GVL])

SCALARS = [
    "GVL.bFlag",
    "GVL.nCount",
    "GVL.sName",
    "GVL.aPairs[2].nA",
    "GVL.aPairs[3].fB",
    "GVL.stBig.nHead",
    "GVL.stBig.aRing[599]",
    "GVL.stBig.stPair.fB",
    "GVL.aWords[4]",
    "GVL.stNest.stPair.fB",
    "GVL.stNest.aW[1]",
]


def build(seed: int) -> tuple[MemoryImage, Any]:
    inst = instances(MODEL)
    gvl: Any = inst["GVL"]
    gvl.bFlag, gvl.nCount, gvl.sName = bool(seed & 1), seed * 7919 % 2**32, f"n{seed}"
    for k, pair in enumerate(gvl.aPairs):
        pair.nA, pair.fB = (seed + k) % 65536, seed / (k + 1)
    gvl.stBig.nHead = seed
    gvl.stBig.aRing = [(seed * i) % 30000 - 15000 for i in range(600)]
    gvl.stBig.stPair.nA, gvl.stBig.stPair.fB = 3, -seed / 3
    gvl.aWords = [(seed + i) % 65536 for i in range(5)]
    gvl.stNest.nX, gvl.stNest.stPair.fB, gvl.stNest.aW = -seed % 1000, seed * 0.5, [seed % 9, 4]
    return MemoryImage(MODEL, inst), gvl


def test_every_scalar_range_resolves_to_its_value() -> None:
    image, _ = build(5)
    for name in SCALARS:
        symbol = image.lookup(name)
        (span,) = image._areas[IG_PLC_MEMORY].overlapping(
            symbol.index_offset, symbol.index_offset + symbol.size
        )
        start = symbol.index_offset - span.offset
        assert leaf_path(span.plan, start, start + symbol.size) is not None, name
        assert leaf_path(span.plan, start, start + symbol.size - 1) is None, name


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**20), st.data())
def test_batches_read_what_the_whole_area_holds(seed: int, data: st.DataObject) -> None:
    image, _ = build(seed)
    size = image.area_size(IG_PLC_MEMORY)
    whole = image.read_bytes(IG_PLC_MEMORY, 0, size)
    scalar_ranges = [
        (image.lookup(n).index_offset, image.lookup(n).size) for n in SCALARS
    ]  # fmt: skip
    any_range = st.integers(0, size).flatmap(
        lambda a: st.tuples(st.just(a), st.integers(0, size - a))
    )
    ranges = data.draw(st.lists(st.sampled_from(scalar_ranges) | any_range, max_size=12))
    for offset, length in ranges:
        read = image.reader(IG_PLC_MEMORY, offset, length)
        assert read() == whole[offset : offset + length]
    batch = image.batch_reader([(IG_PLC_MEMORY, o, n) for o, n in ranges])
    assert batch() == b"".join(whole[o : o + n] for o, n in ranges)


def test_readers_follow_the_live_values() -> None:
    image, gvl = build(1)
    count = image.lookup("GVL.aPairs[2].nA")
    ring = image.lookup("GVL.stBig.aRing[7]")
    read = image.batch_reader(
        [(IG_PLC_MEMORY, s.index_offset, s.size) for s in (count, ring)]
    )  # fmt: skip
    gvl.aPairs[1].nA = 513
    gvl.stBig.aRing = [-2] * 600  # a new list object: the path is followed on every read
    assert read() == (513).to_bytes(2, "little") + (-2).to_bytes(2, "little", signed=True)


def test_a_value_that_does_not_fit_is_refused_with_its_name() -> None:
    image, gvl = build(1)
    count = image.lookup("GVL.nCount")
    read = image.reader(IG_PLC_MEMORY, count.index_offset, count.size)
    batch = image.batch_reader([(IG_PLC_MEMORY, count.index_offset, count.size)] * 2)
    gvl.nCount = -1
    for reader in (read, batch):
        with pytest.raises(ImageError, match=r"GVL\.nCount") as err:
            reader()
        assert err.value.ads_error == 0x706


def test_a_batch_with_a_range_outside_the_area_is_refused_when_planned() -> None:
    image, _ = build(1)
    size = image.area_size(IG_PLC_MEMORY)
    with pytest.raises(ImageError) as err:
        image.batch_reader([(IG_PLC_MEMORY, 0, 4), (IG_PLC_MEMORY, size - 2, 4)])
    assert err.value.ads_error == 0x705
