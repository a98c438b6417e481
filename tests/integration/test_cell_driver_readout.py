"""The in-process cell's sample readout through the memory image equals the readout by name.

``CellDriver`` reads the PLC's sample ring as byte ranges of the soft PLC's memory image, decoded
with the layout of ``plc/``'s declarations (the supervisor's ADS path); the plain path reads
each ring element by name. Both must give the same rows, across the ring's wrap.
"""

from __future__ import annotations

import numpy as np
import pytest

from cellctl.samples import SAMPLE_DTYPE
from cellctl.stream import ByteRangeIO, SampleStream
from scripts.cell_driver import CellDriver, ImageIO, load_preset, new_cell, run_isolated

pytestmark = [pytest.mark.slow, pytest.mark.timeout(300)]


def _both_readouts() -> tuple[np.ndarray, np.ndarray, int]:
    drv = CellDriver(new_cell("fast-cell", 0.0, 19163.0))
    drv.commit_params({**load_preset("guarded-fast-cell"), "fTraverseLength": 0.0})
    drv.request("ARM")
    drv.wait_for(lambda: bool(drv.read("GVL_Ads.stStatus.bReady")), 3.0, "ready")
    drv.request("START_PASS")
    drv.step(1100 - drv.cell.cycle_count % 2048)  # the next 1500 samples wrap the 2048 ring
    image_io = ImageIO(drv.cell, drv.cell.runtime.image)  # type: ignore[attr-defined]
    assert isinstance(image_io, ByteRangeIO)
    by_image = SampleStream(image_io, drv.types)
    by_name = SampleStream(drv.cell, drv.types)
    by_image.start()
    by_name.start()
    drv.cell.step(1500)
    return by_image.poll(), by_name.poll(), by_image.lost + by_name.lost


def test_image_readout_equals_readout_by_name_across_the_wrap() -> None:
    rows_image, rows_name, lost = run_isolated(_both_readouts)
    assert lost == 0
    assert len(rows_image) == len(rows_name) == 1500
    assert rows_image.dtype == rows_name.dtype == SAMPLE_DTYPE
    for field in SAMPLE_DTYPE.names or ():
        assert np.array_equal(rows_image[field], rows_name[field], equal_nan=True), field
    cycles = rows_image["cycle"].astype(np.int64)
    assert np.all(np.diff(cycles) == 1)
    assert len(set(rows_image["state"].tolist())) >= 1
    assert float(np.max(np.abs(rows_image["fn"]))) > 0.0  # real values, not zeros
