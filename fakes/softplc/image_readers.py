"""Readers of the memory image for ranges read again and again (handles, sum reads, notifications).

Touches only the live values the generated code keeps (``Runtime.instances``), through the
attribute and index paths of the image's layout. A range that is exactly one scalar (a variable,
a struct member or an array element at any depth) is read as that value, fetched by one C-level
``attrgetter`` where the path has no index, and packed with its struct format; a batch of ranges
(a sum read) packs all its values with one ``struct.pack``. Any other range (part of a scalar, a
struct, padding) calls the general reader that serialises what it overlaps.

Same bytes as the general reader: the scalar's own format (``<``, no padding), a BOOL as 0/1, a
value that does not fit its type refused with ADS 0x706.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from operator import attrgetter
from typing import Any

from fakes.softplc.image_codec import (
    ArrayPlan,
    FlatStructPlan,
    Plan,
    ReadOnlyPlan,
    ScalarPlan,
    StructPlan,
)
from fakes.softplc.tables import ImageError

ERR_INVALID_DATA = 0x706
_UNFIT = (struct.error, AttributeError, IndexError, TypeError, KeyError)

Path = tuple[Any, ...]  # attribute names and list indices from a variable's holder


@dataclass(frozen=True)
class Leaf:
    """One whole scalar: where its value lives and how it packs."""

    holder: object
    path: Path  # from the holder: the variable's attribute, then members and indices
    scalar: ScalarPlan
    name: str  # the variable, for error messages


def leaf_path(plan: Plan, start: int, end: int) -> tuple[Path, ScalarPlan] | None:
    """The path (from a value of ``plan``) and plan of the scalar that is exactly the bytes
    ``[start, end)``, or None when the range is anything else."""
    path: Path = ()
    while True:
        if isinstance(plan, ReadOnlyPlan):
            plan = plan.inner
        elif isinstance(plan, ScalarPlan):
            return (path, plan) if start == 0 and end == plan.size else None
        elif isinstance(plan, FlatStructPlan):
            for off, sub, leaf in plan.leaves:
                if off == start:
                    inner = leaf.inner if isinstance(leaf, ReadOnlyPlan) else leaf
                    if isinstance(inner, ScalarPlan) and end - start == inner.size:
                        return (*path, *sub), inner
                    return None
            return None
        elif isinstance(plan, StructPlan):
            member = next(
                (m for m in plan.members if m[0] <= start and end <= m[0] + m[2].size), None
            )
            if member is None or member[1] is None:
                return None
            off, name, plan = member
            path, start, end = (*path, name), start - off, end - off
        elif isinstance(plan, ArrayPlan):
            stride = plan.stride
            if stride == 0:
                return None
            i = start // stride
            if end > (i + 1) * stride:
                return None
            path, start, end = (*path, i), start - i * stride, end - i * stride
            plan = plan.element
        else:
            return None


def _walk(holder: object, path: Path) -> Any:
    value: Any = holder
    for step in path:
        value = value[step] if isinstance(step, int) else getattr(value, step)
    return value


def _getter(leaf: Leaf) -> Callable[[], Any]:
    """A call that returns the leaf's value as its struct format packs it."""
    get: Callable[[], Any]
    if all(isinstance(step, str) and step.isidentifier() for step in leaf.path):
        get = partial(attrgetter(".".join(leaf.path)), leaf.holder)
    else:
        get = partial(_walk, leaf.holder, leaf.path)
    encode = leaf.scalar.encode
    if encode is None:
        return get
    return lambda: encode(get())


Part = Leaf | tuple[Callable[[], bytes], int]  # a scalar, or a general reader and its length


def batch_reader(parts: Sequence[Part]) -> Callable[[], bytes]:
    """One function returning the bytes of every part, back to back."""
    fmt = "<"
    getters: list[Callable[[], Any]] = []
    names: list[str] = []
    for part in parts:
        if isinstance(part, Leaf):
            fmt += part.scalar.fmt
            getters.append(_getter(part))
            names.append(part.name)
        else:
            general, length = part
            fmt += f"{length}s"
            getters.append(general)
    pack = struct.Struct(fmt).pack
    what = ", ".join(names[:3]) + (", ..." if len(names) > 3 else "")

    if len(getters) == 1:
        (only,) = getters

        def read_one() -> bytes:
            try:
                return pack(only())
            except _UNFIT as exc:
                raise ImageError(
                    ERR_INVALID_DATA, f"value of {what} does not fit its declared type: {exc}"
                ) from exc

        return read_one

    def read_all() -> bytes:
        try:
            return pack(*[get() for get in getters])
        except _UNFIT as exc:
            raise ImageError(
                ERR_INVALID_DATA, f"a value of {what} does not fit its declared type: {exc}"
            ) from exc

    return read_all
