"""Byte codecs for the memory image: live Python values <-> TwinCAT bytes, one plan per type.

A plan is compiled once per type from its layout (``layout.Layouts``) and then serialises a value
without walking type records: a struct of scalars becomes one generated function calling one
``struct.Struct.pack_into`` with every member expression inlined; an array packs a run of scalars
with one format, or calls its element's function per element. Only the bytes that overlap the
requested range are produced.

Writes are two-phase: ``write`` collects ``(holder, key, new value)`` assignments, raising
``ImageError`` before anything changed if the data would alter a read-only byte (a constant, a
pointer or reference, a hidden vtable pointer); the caller applies them. Only the scalar leaves
that the written bytes touch are assigned, so a partial write into a struct or array changes
nothing else. Padding bytes read as zero and ignore what is written to them. A BOOL reads back
as 0 or 1 whatever non-zero byte was written.
"""

from __future__ import annotations

import keyword
import struct
import zlib
from collections.abc import Callable
from typing import Any

from fakes.softplc.layout import Layouts, resolve
from fakes.softplc.model import (
    POINTER_SIZE,
    ArrayType,
    DataType,
    ElementaryKind,
    ElementaryType,
    EnumType,
    PointerType,
    PouKind,
    PouType,
    ReferenceType,
    StringType,
    StructType,
)
from fakes.softplc.tables import ImageError

ERR_INVALID_DATA = 0x706
_FLAT_LEAF_LIMIT = 512  # bigger structs are packed member by member
_POINTER_FMT = {4: "I", 8: "Q"}[POINTER_SIZE]
_SIGNED = {1: "b", 2: "h", 4: "i", 8: "q"}
_UNSIGNED = {1: "B", 2: "H", 4: "I", 8: "Q"}
STRING_ENCODING = "cp1252"  # TwinCAT STRING is Windows-1252

Pending = list[tuple[Any, Any, object]]


def _get(holder: Any, key: Any) -> Any:
    return holder[key] if isinstance(key, int) else getattr(holder, key)


def apply(pending: Pending) -> None:
    for holder, key, value in pending:
        if isinstance(key, int):
            holder[key] = value
        else:
            setattr(holder, key, value)


def pointer_token(value: object) -> int:
    """The address-like number a pointer, reference or interface variable reads as (0 = unset)."""
    if value is None:
        return 0
    return 0x20000000 | ((id(value) >> 4) & 0x0FFFFFF0)


def hidden_token(type_name: str, field_name: str) -> int:
    """A stable non-zero stand-in for a hidden vtable or interface pointer."""
    return 0x10000000 | (zlib.crc32(f"{type_name}.{field_name}".encode()) & 0x0FFFFFF0)


class Plan:
    size: int = 0

    def pack_into(self, buf: bytearray, pos: int, value: Any) -> None:
        raise NotImplementedError

    def read_into(self, value: Any, start: int, end: int, buf: bytearray, pos: int) -> None:
        """Bytes ``[start, end)`` of ``value`` into ``buf[pos:]``."""
        if start == 0 and end == self.size:
            self.pack_into(buf, pos, value)
            return
        tmp = bytearray(self.size)
        self.pack_into(tmp, 0, value)
        buf[pos : pos + end - start] = tmp[start:end]

    def current(self, value: Any) -> bytearray:
        tmp = bytearray(self.size)
        self.pack_into(tmp, 0, value)
        return tmp

    def write(self, holder: Any, key: Any, start: int, data: bytes, pending: Pending) -> None:
        """Queue the assignments that put ``data`` at byte ``start`` of ``holder.key``."""
        raise NotImplementedError


class ScalarPlan(Plan):
    def __init__(
        self,
        fmt: str,
        encode: Callable[[Any], Any] | None,
        decode: Callable[[bytes], Any] | None,
        what: str,
    ) -> None:
        self.fmt = fmt
        self.struct = struct.Struct("<" + fmt)
        self.size = self.struct.size
        self.encode = encode
        self.decode = decode  # None: read-only bytes (pointer)
        self.what = what

    def pack_into(self, buf: bytearray, pos: int, value: Any) -> None:
        self.struct.pack_into(buf, pos, self.encode(value) if self.encode else value)

    def write(self, holder: Any, key: Any, start: int, data: bytes, pending: Pending) -> None:
        old = self.current(_get(holder, key))
        new = bytearray(old)
        new[start : start + len(data)] = data
        if new == old:
            return
        if self.decode is None:
            raise ImageError(ERR_INVALID_DATA, f"{self.what} cannot be written over ADS")
        pending.append((holder, key, self.decode(bytes(new))))


class ReadOnlyPlan(Plan):
    """A constant: writing the bytes it already holds is accepted, anything else refused."""

    def __init__(self, inner: Plan, what: str) -> None:
        self.inner = inner
        self.size = inner.size
        self.what = what

    def pack_into(self, buf: bytearray, pos: int, value: Any) -> None:
        self.inner.pack_into(buf, pos, value)

    def read_into(self, value: Any, start: int, end: int, buf: bytearray, pos: int) -> None:
        self.inner.read_into(value, start, end, buf, pos)

    def write(self, holder: Any, key: Any, start: int, data: bytes, pending: Pending) -> None:
        if self.inner.current(_get(holder, key))[start : start + len(data)] != data:
            raise ImageError(ERR_INVALID_DATA, f"{self.what} is read-only")


def _decode_int(s: struct.Struct) -> Callable[[bytes], Any]:
    return lambda b: s.unpack(b)[0]


def scalar_plan(t: DataType) -> ScalarPlan | None:
    """The plan of a type that packs as one struct item, or None for composite types."""
    t = resolve(t)
    if isinstance(t, EnumType):
        t = t.base
    if isinstance(t, ElementaryType):
        if t.kind is ElementaryKind.BOOL:
            return ScalarPlan("?", None, lambda b: b != b"\0", t.name)
        if t.kind is ElementaryKind.FLOAT:
            fmt = "f" if t.size == 4 else "d"
        elif t.kind is ElementaryKind.SIGNED:
            fmt = _SIGNED[t.size]
        else:
            fmt = _UNSIGNED[t.size]
        return ScalarPlan(fmt, None, _decode_int(struct.Struct("<" + fmt)), t.name)
    if isinstance(t, StringType) and t.wide:
        w = t.length

        def wenc(v: str) -> bytes:
            return v.encode("utf-16-le", "replace")[: 2 * w]

        def wdec(b: bytes) -> str:
            units = [b[i : i + 2] for i in range(0, len(b) - 1, 2)]
            end = next((i for i, u in enumerate(units) if u == b"\0\0"), len(units))
            return b"".join(units[:end]).decode("utf-16-le", "replace")

        return ScalarPlan(f"{2 * (w + 1)}s", wenc, wdec, t.name)
    if isinstance(t, StringType):
        n = t.length

        def enc(v: str) -> bytes:
            return v.encode(STRING_ENCODING, "replace")[:n]

        def dec(b: bytes) -> str:
            return b.split(b"\0", 1)[0].decode(STRING_ENCODING, "replace")

        return ScalarPlan(f"{n + 1}s", enc, dec, t.name)
    if isinstance(t, (PointerType, ReferenceType)) or (
        isinstance(t, PouType) and t.kind is PouKind.INTERFACE
    ):
        return ScalarPlan(_POINTER_FMT, pointer_token, None, t.name)
    return None


def in_out_plan() -> ScalarPlan:
    return ScalarPlan(_POINTER_FMT, pointer_token, None, "VAR_IN_OUT reference")


class HiddenPointerPlan(Plan):
    size = POINTER_SIZE

    def __init__(self, token: int) -> None:
        self.bytes = struct.pack("<" + _POINTER_FMT, token)

    def pack_into(self, buf: bytearray, pos: int, value: Any) -> None:
        buf[pos : pos + POINTER_SIZE] = self.bytes

    def write(self, holder: Any, key: Any, start: int, data: bytes, pending: Pending) -> None:
        if self.bytes[start : start + len(data)] != data:
            raise ImageError(ERR_INVALID_DATA, "a function block's vtable pointer is read-only")


class StructPlan(Plan):
    """Member by member (structs too big to flatten, unions)."""

    def __init__(self, size: int, members: list[tuple[int, str | None, Plan]]) -> None:
        self.size = size
        self.members = members  # (offset, attribute or None when hidden, plan)

    def pack_into(self, buf: bytearray, pos: int, value: Any) -> None:
        for off, name, plan in self.members:
            v = None if name is None else value if name is _SELF else getattr(value, name)
            plan.pack_into(buf, pos + off, v)

    def read_into(self, value: Any, start: int, end: int, buf: bytearray, pos: int) -> None:
        for off, name, plan in self.members:
            m_end = off + plan.size
            if m_end <= start or off >= end:
                continue
            v = None if name is None else value if name is _SELF else getattr(value, name)
            lo, hi = max(start, off), min(end, m_end)
            plan.read_into(v, lo - off, hi - off, buf, pos + lo - start)

    def write(self, holder: Any, key: Any, start: int, data: bytes, pending: Pending) -> None:
        value = _get(holder, key)
        end = start + len(data)
        for off, name, plan in self.members:
            m_end = off + plan.size
            if m_end <= start or off >= end:
                continue
            lo, hi = max(start, off), min(end, m_end)
            plan.write(value, name, lo - off, data[lo - start : hi - start], pending)


class BitsPlan(Plan):
    """The byte that a run of BIT members shares (bit n: the n-th of them); its members are
    attributes of the struct value itself."""

    size = 1

    def __init__(self, bits: list[tuple[int, str]]) -> None:
        self.bits = bits  # (bit, attribute)

    def pack_into(self, buf: bytearray, pos: int, value: Any) -> None:
        buf[pos] = sum(1 << b for b, name in self.bits if getattr(value, name))

    def write(self, holder: Any, key: Any, start: int, data: bytes, pending: Pending) -> None:
        assert key is _SELF and start == 0 and len(data) == 1
        for b, name in self.bits:
            new = bool(data[0] >> b & 1)
            if new != bool(getattr(holder, name)):
                pending.append((holder, name, new))


_SELF: Any = object()  # a StructPlan member that is the struct value itself (a BitsPlan)


class FlatStructPlan(Plan):
    """A struct whose scalar leaves pack with one generated ``pack_into`` call."""

    def __init__(self, size: int, leaves: list[tuple[int, tuple[Any, ...], Plan]], src_name: str):
        self.size = size
        self.leaves = leaves  # (offset, path from the struct value, scalar/readonly/hidden plan)
        env: dict[str, Any] = {}
        args: list[str] = []
        fmt = "<"
        pos = 0
        for n, (off, path, plan) in enumerate(leaves):
            if off > pos:
                fmt += f"{off - pos}x"
            if isinstance(plan, HiddenPointerPlan):
                fmt += f"{POINTER_SIZE}s"
                env[f"_h{n}"] = plan.bytes
                args.append(f"_h{n}")
            else:
                scalar = plan.inner if isinstance(plan, ReadOnlyPlan) else plan
                assert isinstance(scalar, ScalarPlan)
                fmt += scalar.fmt
                expr = _path_expr("o", path)
                if scalar.encode is not None:
                    env[f"_e{n}"] = scalar.encode
                    expr = f"_e{n}({expr})"
                args.append(expr)
            pos = off + plan.size
        if size > pos:
            fmt += f"{size - pos}x"
        env["_S"] = struct.Struct(fmt)
        src = f"def pack(buf, pos, o):\n    _S.pack_into(buf, pos, {', '.join(args)})\n"
        exec(compile(src, f"<image pack {src_name}>", "exec"), env)
        self.pack_into = env["pack"]  # type: ignore[method-assign]

    def write(self, holder: Any, key: Any, start: int, data: bytes, pending: Pending) -> None:
        value = _get(holder, key)
        end = start + len(data)
        for off, path, plan in self.leaves:
            l_end = off + plan.size
            if l_end <= start or off >= end:
                continue
            parent = value
            for step in path[:-1]:
                parent = _get(parent, step)
            lo, hi = max(start, off), min(end, l_end)
            last = path[-1] if path else None
            plan.write(parent, last, lo - off, data[lo - start : hi - start], pending)


def _path_expr(base: str, path: tuple[Any, ...]) -> str:
    expr = base
    for step in path:
        if isinstance(step, int):
            expr = f"{expr}[{step}]"
        elif step.isidentifier() and not keyword.iskeyword(step):
            expr = f"{expr}.{step}"
        else:
            expr = f"getattr({expr}, {step!r})"
    return expr


class ArrayPlan(Plan):
    def __init__(self, element: Plan, count: int) -> None:
        self.element = element
        self.count = count
        self.stride = element.size
        self.size = element.size * count
        bulk = isinstance(element, ScalarPlan) and element.encode is None
        self.bulk_fmt = element.fmt if isinstance(element, ScalarPlan) and bulk else None
        self.bulk = struct.Struct(f"<{count}{self.bulk_fmt}") if self.bulk_fmt else None

    def pack_into(self, buf: bytearray, pos: int, value: Any) -> None:
        if self.bulk is not None:
            self.bulk.pack_into(buf, pos, *value)
            return
        pack, stride = self.element.pack_into, self.stride
        for i in range(self.count):
            pack(buf, pos + i * stride, value[i])

    def read_into(self, value: Any, start: int, end: int, buf: bytearray, pos: int) -> None:
        stride = self.stride
        if stride == 0:
            return
        first_full = -(-start // stride)
        end_full = end // stride
        if first_full > end_full:  # inside one element
            i = start // stride
            self.element.read_into(value[i], start - i * stride, end - i * stride, buf, pos)
            return
        if start < first_full * stride:
            i = first_full - 1
            self.element.read_into(value[i], start - i * stride, stride, buf, pos)
        at = pos + first_full * stride - start
        if self.bulk_fmt is not None:
            n = end_full - first_full
            if n:
                struct.pack_into(f"<{n}{self.bulk_fmt}", buf, at, *value[first_full:end_full])
        else:
            pack = self.element.pack_into
            for i in range(first_full, end_full):
                pack(buf, at, value[i])
                at += stride
        if end > end_full * stride:
            self.element.read_into(
                value[end_full], 0, end - end_full * stride, buf, pos + end_full * stride - start
            )

    def write(self, holder: Any, key: Any, start: int, data: bytes, pending: Pending) -> None:
        lst = _get(holder, key)
        end = start + len(data)
        stride = self.stride
        for i in range(start // stride, -(-end // stride)):
            e0 = i * stride
            lo, hi = max(start, e0), min(end, e0 + stride)
            self.element.write(lst, i, lo - e0, data[lo - start : hi - start], pending)


class PlanCompiler:
    """Builds and caches the plan of every type of one model."""

    def __init__(self, layouts: Layouts) -> None:
        self.layouts = layouts
        self._plans: dict[int, Plan] = {}
        self._keep: list[DataType] = []

    def plan(self, t: DataType) -> Plan:
        t = resolve(t)
        cached = self._plans.get(id(t))
        if cached is not None:
            return cached
        scalar = scalar_plan(t)
        plan: Plan
        if scalar is not None:
            plan = scalar
        elif isinstance(t, ArrayType):
            plan = ArrayPlan(self.plan(t.element), t.count)
        elif isinstance(t, (StructType, PouType)):
            plan = self._struct_plan(t)
        else:
            raise ImageError(ERR_INVALID_DATA, f"type {t.name} has no byte representation")
        self._plans[id(t)] = plan
        self._keep.append(t)
        return plan

    def _struct_plan(self, t: StructType | PouType) -> Plan:
        size, _ = self.layouts.size_align(t)
        leaves = self._leaves(t, 0, (), _FLAT_LEAF_LIMIT)
        if leaves is not None and not (isinstance(t, StructType) and t.is_union):
            return FlatStructPlan(size, leaves, t.name)
        members: list[tuple[int, str | None, Plan]] = []
        bits: dict[int, BitsPlan] = {}
        for f in self.layouts.fields(t):
            if f.bit is not None:  # BIT members: one plan per byte they share
                if f.offset not in bits:
                    bits[f.offset] = BitsPlan([])
                    members.append((f.offset, _SELF, bits[f.offset]))
                bits[f.offset].bits.append((f.bit, f.name))
                continue
            if f.hidden:
                members.append((f.offset, None, HiddenPointerPlan(hidden_token(t.name, f.name))))
                continue
            assert f.type is not None and f.decl is not None
            plan = in_out_plan() if f.in_out else self.plan(f.type)
            if f.decl.constant:
                plan = ReadOnlyPlan(plan, f"constant {t.name}.{f.name}")
            members.append((f.offset, f.name, plan))
        return StructPlan(size, members)

    def _leaves(
        self, t: DataType, base: int, path: tuple[Any, ...], budget: int
    ) -> list[tuple[int, tuple[Any, ...], Plan]] | None:
        """Scalar leaves of ``t`` at absolute offsets, or None if more than ``budget``."""
        t = resolve(t)
        scalar = scalar_plan(t)
        if scalar is not None:
            return [(base, path, scalar)]
        out: list[tuple[int, tuple[Any, ...], Plan]] = []
        if isinstance(t, ArrayType):
            stride, _ = self.layouts.size_align(t.element)
            for i in range(t.count):
                sub = self._leaves(t.element, base + i * stride, (*path, i), budget - len(out))
                if sub is None:
                    return None
                out += sub
            return out
        if isinstance(t, StructType) and t.is_union:
            return None
        if not isinstance(t, (StructType, PouType)):
            return None
        for f in self.layouts.fields(t):
            if len(out) >= budget or f.bit is not None:  # BITs: member by member
                return None
            if f.hidden:
                token = hidden_token(t.name, f.name)
                out.append((base + f.offset, (), HiddenPointerPlan(token)))
                continue
            assert f.type is not None and f.decl is not None
            fpath = (*path, f.name)
            if f.in_out or f.decl.constant:
                inner = in_out_plan() if f.in_out else self.plan(f.type)
                if f.decl.constant:
                    inner = ReadOnlyPlan(inner, f"constant {t.name}.{f.name}")
                if isinstance(inner, ReadOnlyPlan) and not isinstance(inner.inner, ScalarPlan):
                    return None
                out.append((base + f.offset, fpath, inner))
                continue
            sub = self._leaves(f.type, base + f.offset, fpath, budget - len(out))
            if sub is None:
                return None
            out += sub
        return out if len(out) <= budget else None
