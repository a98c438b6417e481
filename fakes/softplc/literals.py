"""Literal values: blark literal nodes -> (Python value, type, typed?) per IEC 61131-3."""

from __future__ import annotations

import calendar
import re
from typing import Any

import blark.transform as tf

from fakes.softplc.model import ELEMENTARY, DataType, StringType

_STRING_ESCAPES = {
    "$": "$",
    "'": "'",
    '"': '"',
    "L": "\n",
    "N": "\n",
    "P": "\f",
    "R": "\r",
    "T": "\t",
}


def unescape_string(raw: str) -> str:
    body = raw[1:-1] if len(raw) >= 2 and raw[0] in "'\"" else raw
    out: list[str] = []
    i = 0
    while i < len(body):
        c = body[i]
        if c == "$" and i + 1 < len(body):
            nxt = body[i + 1]
            if nxt.upper() in _STRING_ESCAPES:
                out.append(_STRING_ESCAPES[nxt.upper()])
                i += 2
                continue
            if re.match(r"[0-9A-Fa-f]{2}", body[i + 1 : i + 3]):
                out.append(chr(int(body[i + 1 : i + 3], 16)))
                i += 3
                continue
        out.append(c)
        i += 1
    return "".join(out)


def _num(tok: Any) -> float:
    return float(str(tok).replace("_", "")) if tok is not None else 0.0


def duration_ms(node: Any) -> int:
    total = (
        _num(node.days) * 86_400_000
        + _num(node.hours) * 3_600_000
        + _num(node.minutes) * 60_000
        + _num(node.seconds) * 1000
        + _num(node.milliseconds)
    )
    v = round(total)
    return -v if node.negative else v


def lduration_ns(node: Any) -> int:
    total = (
        _num(node.days) * 86_400_000_000_000
        + _num(node.hours) * 3_600_000_000_000
        + _num(node.minutes) * 60_000_000_000
        + _num(node.seconds) * 1_000_000_000
        + _num(node.milliseconds) * 1_000_000
        + _num(node.microseconds) * 1000
        + _num(node.nanoseconds)
    )
    v = round(total)
    return -v if node.negative else v


def _int_text(tok: Any, base: int) -> int:
    s = str(tok).replace("_", "")
    if "#" in s:
        s = s.rsplit("#", 1)[1]
    return int(s, base)


def literal_value(node: Any) -> tuple[Any, DataType | None, bool]:
    """(value, type, typed). Untyped numbers get type None: they adapt to their context."""
    if isinstance(node, tf.Boolean):
        flag = str(node.value).upper() in ("TRUE", "1", "BOOL#TRUE", "BOOL#1")
        return flag, ELEMENTARY["BOOL"], True
    if isinstance(node, (tf.Integer, tf.BitString)):
        v = _int_text(node.value, node.base)
        tname = str(node.type_name).upper() if node.type_name else None
        if tname == "BOOL":
            return bool(v), ELEMENTARY["BOOL"], True
        if tname in ("REAL", "LREAL"):
            return float(v), ELEMENTARY[tname], True
        return v, ELEMENTARY.get(tname or ""), tname is not None
    if isinstance(node, tf.Real):
        fv = float(str(node.value).replace("_", ""))
        tname = str(node.type_name).upper() if node.type_name else None
        return fv, ELEMENTARY.get(tname or ""), tname is not None
    if isinstance(node, tf.Duration):
        return duration_ms(node), ELEMENTARY["TIME"], True
    if isinstance(node, tf.Lduration):
        return lduration_ns(node), ELEMENTARY["LTIME"], True
    if isinstance(node, tf.TimeOfDay):
        ms = (int(node.hour) * 3600 + int(node.minute) * 60) * 1000 + round(
            _num(node.second) * 1000
        )
        return ms, ELEMENTARY["TOD"], True
    if isinstance(node, tf.Date):
        secs = calendar.timegm((int(node.year), int(node.month), int(node.day or 1), 0, 0, 0))
        return secs, ELEMENTARY["DATE"], True
    if isinstance(node, tf.DateTime):
        d = node.date
        t = node.time
        secs = calendar.timegm(
            (
                int(d.year),
                int(d.month),
                int(d.day or 1),
                int(t.hour),
                int(t.minute),
                int(_num(t.second)),
            )
        )
        return secs, ELEMENTARY["DT"], True
    if isinstance(node, tf.String):
        raw = str(node.value)
        s = unescape_string(raw)
        return s, StringType(max(len(s), 1), wide=raw.startswith('"')), False
    raise TypeError(f"unsupported literal {type(node).__name__}")
