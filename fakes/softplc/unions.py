"""UNION values of the soft PLC: the members overlay the same bytes, as in TwinCAT.

A generated UNION class keeps its value in one ``bytearray`` (``_b``, the union's size); each
member is a descriptor that reads and writes its own type at offset 0 with the layout of the
memory image (little-endian, the codec of ``image_codec.scalar_plan``), so that writing one
member changes what the others read. Array members are live views of the bytes. Touches no
other state: generated code only.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from fakes.softplc.image_codec import ScalarPlan, scalar_plan
from fakes.softplc.model import ELEMENTARY, StringType


class _UnionScalar:
    """One elementary (or STRING) member of a UNION at ``offset``."""

    __slots__ = ("offset", "plan")

    def __init__(self, offset: int, plan: ScalarPlan) -> None:
        self.offset = offset
        self.plan = plan

    def __get__(self, obj: Any, owner: Any = None) -> Any:
        if obj is None:
            return self
        return _decode(self.plan, obj._b, self.offset)

    def __set__(self, obj: Any, value: Any) -> None:
        _encode(self.plan, obj._b, self.offset, value)


class _UnionArray:
    """An ARRAY member of a UNION: a view of ``count`` elements of ``stride`` bytes."""

    __slots__ = ("count", "offset", "plan", "stride")

    def __init__(self, offset: int, plan: ScalarPlan, count: int, stride: int) -> None:
        self.offset, self.plan, self.count, self.stride = offset, plan, count, stride

    def __get__(self, obj: Any, owner: Any = None) -> Any:
        if obj is None:
            return self
        return _UnionArrayView(obj._b, self)

    def __set__(self, obj: Any, value: Any) -> None:
        _UnionArrayView(obj._b, self)[:] = value


class _UnionArrayView:
    """The elements of an array member, read and written in the union's bytes (flat indexes
    from 0, as the generated code indexes every array)."""

    __slots__ = ("_buf", "_m")

    def __init__(self, buf: bytearray, member: _UnionArray) -> None:
        self._buf = buf
        self._m = member

    def __len__(self) -> int:
        return self._m.count

    def _at(self, i: int) -> int:
        m = self._m
        if i < 0:
            i += m.count
        if not 0 <= i < m.count:
            raise IndexError("array index out of bounds")
        return m.offset + i * m.stride

    def __getitem__(self, i: Any) -> Any:
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(self._m.count))]
        return _decode(self._m.plan, self._buf, self._at(i))

    def __setitem__(self, i: Any, value: Any) -> None:
        if isinstance(i, slice):
            keys = range(*i.indices(self._m.count))
            values = list(value)
            if len(values) != len(keys):
                raise ValueError(f"{len(values)} values for {len(keys)} array elements")
            for k, v in zip(keys, values, strict=True):
                self[k] = v
            return
        _encode(self._m.plan, self._buf, self._at(i), value)

    def __iter__(self) -> Iterator[Any]:
        return (self[k] for k in range(self._m.count))

    def __eq__(self, other: object) -> bool:
        return list(self) == list(other) if isinstance(other, (list, _UnionArrayView)) else False

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return repr(list(self))


def _decode(plan: ScalarPlan, buf: bytearray, offset: int) -> Any:
    raw = plan.struct.unpack_from(buf, offset)[0]
    if plan.fmt == "?":
        return bool(raw)
    if plan.fmt.endswith("s"):
        assert plan.decode is not None
        return plan.decode(raw)
    return raw


def _encode(plan: ScalarPlan, buf: bytearray, offset: int, value: Any) -> None:
    if plan.encode is not None:
        value = plan.encode(value)
    plan.struct.pack_into(buf, offset, value)


def _union_plan(name: str, length: int = 0, wide: bool = False) -> ScalarPlan:
    """The byte codec of an elementary type (by name) or of STRING(length) / WSTRING."""
    plan = scalar_plan(StringType(length, wide=wide) if name == "STRING" else ELEMENTARY[name])
    assert plan is not None
    return plan
