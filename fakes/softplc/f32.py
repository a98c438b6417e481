"""Rounding to IEEE 754 single precision (REAL), as the PLC stores it."""

from __future__ import annotations

import math
import struct

_F32 = struct.Struct("<f")
_pack = _F32.pack
_unpack = _F32.unpack
_F32_MAX = 3.4028234663852886e38


def round_f32(v: float) -> float:
    """The nearest float32 value (overflow gives +-inf, as the FPU does)."""
    try:
        return _unpack(_pack(v))[0]  # type: ignore[no-any-return]
    except OverflowError:
        return math.copysign(math.inf, v)
    except TypeError:
        return _unpack(_pack(float(v)))[0]  # type: ignore[no-any-return]
