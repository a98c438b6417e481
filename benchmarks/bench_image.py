"""Memory image read speed: one 120-byte struct, and 100-element batches of a sample ring buffer.

Run: ``python benchmarks/bench_image.py``. Prints reads per second on this machine (one core).
The struct is laid out like a supervisor sample (cycle counter, time stamp, F/T, position,
velocity, controller state: 120 bytes at natural alignment); the ring holds 2048 of them.
"""

from __future__ import annotations

import time
from types import SimpleNamespace

from fakes.softplc.image import MemoryImage
from fakes.softplc.model import (
    ELEMENTARY,
    ArrayType,
    GlobalList,
    ProgramModel,
    StructType,
    VarDecl,
)
from fakes.softplc.tables import IG_PLC_MEMORY

E = ELEMENTARY
RING = 2048


def sample_type() -> StructType:
    members = [
        VarDecl("nCycle", E["UDINT"]),
        VarDecl("nState", E["INT"]),
        VarDecl("bContact", E["BOOL"]),
        VarDecl("tStamp", E["LINT"]),
        VarDecl("aForce", ArrayType(E["LREAL"], [(0, 2)])),
        VarDecl("aPos", ArrayType(E["LREAL"], [(0, 2)])),
        VarDecl("aVel", ArrayType(E["LREAL"], [(0, 2)])),
        VarDecl("fFn", E["LREAL"]),
        VarDecl("fFnRef", E["LREAL"]),
        VarDecl("fErr", E["REAL"]),
        VarDecl("nFlags", E["UDINT"]),
        VarDecl("fVn", E["LREAL"]),
    ]
    return StructType("ST_Sample", members)


def build() -> tuple[MemoryImage, int, int]:
    sample = sample_type()
    ring = ArrayType(sample, [(0, RING - 1)])
    gvl = GlobalList(
        "GVL_Ads",
        [VarDecl("stLatest", sample), VarDecl("nWriteIndex", E["UDINT"]), VarDecl("aRing", ring)],
    )
    model = ProgramModel("Bench", {"ST_Sample": sample}, [gvl], [], [])

    def new(i: int) -> SimpleNamespace:
        return SimpleNamespace(
            nCycle=i, nState=3, bContact=True, tStamp=i * 1_000_000,
            aForce=[0.1, 0.2, 20.0], aPos=[0.3, 0.2, 0.1], aVel=[0.01, 0.0, -0.001],
            fFn=20.0, fFnRef=20.0, fErr=0.5, nFlags=0, fVn=0.002,
        )  # fmt: skip

    gvl_obj = SimpleNamespace(stLatest=new(0), nWriteIndex=0, aRing=[new(i) for i in range(RING)])
    image = MemoryImage(model, {"GVL_Ads": gvl_obj})
    latest = image.lookup("GVL_Ads.stLatest")
    ring_sym = image.lookup("GVL_Ads.aRing")
    return image, latest.size, ring_sym.index_offset


def rate(fn: object, seconds: float = 1.0) -> float:
    call = fn  # type: ignore[assignment]
    n, t0 = 0, time.perf_counter()
    while True:
        for _ in range(200):
            call()  # type: ignore[operator]
        n += 200
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return n / dt


def main() -> None:
    image, struct_size, ring_offset = build()
    latest = image.lookup("GVL_Ads.stLatest")
    one = rate(lambda: image.read_bytes(IG_PLC_MEMORY, latest.index_offset, struct_size))
    fixed = image.reader(IG_PLC_MEMORY, latest.index_offset, struct_size)
    one_fixed = rate(fixed)
    start = ring_offset + 500 * struct_size
    batch = rate(lambda: image.read_bytes(IG_PLC_MEMORY, start, 100 * struct_size))
    print(f"struct size: {struct_size} B")
    print(f"read_bytes, one struct:              {one:12,.0f} reads/s")
    print(f"reader(), one struct (handle path):  {one_fixed:12,.0f} reads/s")
    print(f"read_bytes, 100-sample batch:        {batch:12,.0f} batches/s "
          f"({batch * 100:,.0f} samples/s)")  # fmt: skip
    cell_project()


def cell_project() -> None:
    """The same figures on the cell's own PLC program (GVL_Ads), when it loads."""
    from pathlib import Path

    from fakes.softplc import load_project

    path = Path(__file__).resolve().parent.parent / "plc/CellCtl/CellPlc/CellPlc.plcproj"
    try:
        rt = load_project(path, tasks=["PlcTask"])  # not the test task (PRG_Tests)
    except Exception as exc:  # the synthetic figures above stand on their own
        print(f"cell project not measured: {exc}")
        return
    rt.run(200)
    image = rt.image
    status = image.lookup("GVL_Ads.stStatus")
    ring = image.lookup("GVL_Ads.aSamples")
    element = image.lookup("GVL_Ads.aSamples[1]").index_offset - ring.index_offset
    one = rate(lambda: image.read_bytes(status.index_group, status.index_offset, status.size))
    at = ring.index_offset + 100 * element
    batch = rate(lambda: image.read_bytes(ring.index_group, at, 100 * element))
    print(f"cell GVL_Ads.stStatus ({status.size} B):      {one:12,.0f} reads/s")
    print(f"cell GVL_Ads.aSamples, 100 x {element} B:    {batch:12,.0f} batches/s")


if __name__ == "__main__":
    main()
