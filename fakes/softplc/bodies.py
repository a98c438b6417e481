"""Plain ST texts (libraries) with their POU bodies read by the fast parser, the rest by Earley.

Touches only the text and trees it is given. A library text is one ``iec_source``: FUNCTIONs,
FUNCTION_BLOCKs and METHODs with their bodies, which is where blark's Earley parser spends its
time. Each body that the fast parser reads whole (fastparse.py) is cut out of the text Earley
sees and replaced by a one-statement stand-in (``x;`` and the body's line breaks, so that every
line and column after it stays where it was); in Earley's tree of that text the stand-in's
statement list is replaced by the fast parser's tree of the real body, and every offset after a
cut is moved back by what the cut removed. The parents' positions come from the tokens around a
body (END_VAR before it, END_FUNCTION after it), which are Earley's own, so the result is the
tree of the whole text. A body is cut only where its limits are certain: after an END_VAR not
followed by ``;``, up to an END_xxx that starts its own line.
"""

from __future__ import annotations

import re
from bisect import bisect_right
from collections.abc import Callable
from typing import Any

import lark

_ENDS = {"END_FUNCTION", "END_FUNCTION_BLOCK", "END_FUNCTIONBLOCK", "END_METHOD", "END_PROGRAM"}
_WORDS = re.compile(r"[A-Za-z_][A-Za-z0-9_]*|'(?:\$.|[^$'])*'|\"(?:\$.|[^$\"])*\"|//[^\n]*"
                    r"|\(\*.*?\*\)|\{[^}]*\}|;", re.S)  # fmt: skip
_STAND_IN = " x;"


def body_spans(text: str) -> list[tuple[int, int]]:
    """[start, end) of each POU body: from just after the last END_VAR of a declaration to the
    start of the line of its END_FUNCTION / END_FUNCTION_BLOCK / END_METHOD / END_PROGRAM."""
    spans: list[tuple[int, int]] = []
    start: int | None = None
    after_end_var = False
    for m in _WORDS.finditer(text):
        word = m.group(0)
        if word[0] in "'\"/({" and word != "(":  # strings, comments, pragmas
            after_end_var = False
            continue
        key = word.upper()
        if key == ";" and after_end_var:
            start = None  # END_VAR; : the ; might be the END_VAR's or an empty statement
        after_end_var = key == "END_VAR"
        if key == "END_VAR":
            start = m.end()
        elif key in _ENDS and start is not None:
            line_start = text.rfind("\n", 0, m.start()) + 1
            if line_start > start and not text[line_start : m.start()].strip():
                spans.append((start, line_start))
            start = None
        elif key.startswith("VAR") or key in ("METHOD", "PROPERTY", "ACTION"):
            start = None
    return spans


Parse = Callable[[str, str], Any]  # (text, start rule) -> lark tree


def parse_with_bodies(
    text: str,
    start: str,
    earley: Parse,
    plain: Parse,
    fast_body: Callable[[str, int, int], Any | None],
) -> Any:
    """``earley``'s tree of ``text``, the bodies that ``fast_body(text, lo, hi)`` reads put in;
    ``plain`` (Earley alone) where that cannot be done."""
    cuts: list[tuple[int, int, Any]] = []  # (start, end, fast tree) in text coordinates
    for lo, hi in body_spans(text):
        if not text[lo:hi].strip():
            continue
        tree = fast_body(text, lo, hi)
        if tree is not None:
            cuts.append((lo, hi, tree))
    if not cuts:
        return earley(text, start)
    pieces: list[str] = []
    prev = 0
    stand_ins: dict[int, Any] = {}  # masked offset of a stand-in's "x" -> the real body
    marks: list[int] = []  # masked offsets from which ...
    deltas: list[int] = []  # ... this much is added to get the offset in text
    masked_len = 0
    for lo, hi, tree in cuts:
        pieces.append(text[prev:lo])
        masked_len += lo - prev
        stand_in = _STAND_IN + "\n" * text.count("\n", lo, hi)
        stand_ins[masked_len + 1] = tree
        pieces.append(stand_in)
        masked_len += len(stand_in)
        marks.append(masked_len)
        deltas.append(hi - masked_len)
        prev = hi
    pieces.append(text[prev:])
    try:
        masked = earley("".join(pieces), start)
    except lark.LarkError:  # report the error on the text as written
        return plain(text, start)
    tree, found = _restore(masked, stand_ins, marks, deltas)
    # a stand-in Earley read in some other way: the text as written, all by Earley
    return tree if found == len(stand_ins) else plain(text, start)


def _restore(
    node: Any, stand_ins: dict[int, Any], marks: list[int], deltas: list[int]
) -> tuple[Any, int]:
    def pos(p: Any) -> Any:
        if not isinstance(p, int):
            return p
        i = bisect_right(marks, p) - 1
        return p if i < 0 else p + deltas[i]

    done: set[int] = set()
    found = 0

    def walk(n: Any) -> Any:
        nonlocal found
        if isinstance(n, lark.Token):
            if id(n) not in done:
                done.add(id(n))
                n.start_pos, n.end_pos = pos(n.start_pos), pos(n.end_pos)
            return n
        if not isinstance(n, lark.Tree):
            return n
        meta = n.meta
        if n.data == "statement_list" and not meta.empty and meta.start_pos in stand_ins:
            found += 1
            return stand_ins[meta.start_pos]
        if id(meta) not in done:
            done.add(id(meta))
            for attr in ("start_pos", "end_pos", "container_start_pos", "container_end_pos"):
                if hasattr(meta, attr):
                    setattr(meta, attr, pos(getattr(meta, attr)))
        n.children = [walk(c) for c in n.children]
        return n

    tree = walk(node)
    return tree, found
