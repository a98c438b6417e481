"""Re-parsing a mutated ST section cheaply: blark's parser with a memo and statement splicing.

scripts/mutate_plc.py makes one small edit per mutant, so nearly all of a mutated file parses as
before. ``MemoParser`` stands in for blark's lark parser (``install``): a section text it has
seen returns the tree it made then; an implementation section that differs from a known one by
a single edit is re-parsed only around it. The smallest statement (or run of statements) of the
deepest statement list that contains the edit is parsed alone and spliced into a copy of the
known tree; the known trees are never changed. A spliced tree equals the tree of a whole parse
(``python scripts/st_reparse.py`` checks that over sampled mutants); only the source positions
after the edit are off by the edit's length, which only error messages read. Blark's Earley
parser needs about 5 s for a large POU body and a fraction of a second for one statement.

Touches no file; patches ``blark.parse.get_parser`` in the calling process.
"""

from __future__ import annotations

import os
from typing import Any

import lark

STATEMENTS = "statement_list"  # blark's start rule of an implementation section


def _edit_span(old: str, new: str) -> tuple[int, int]:
    """[lo, hi) of ``old`` that one edit replaced to give ``new``."""
    n = min(len(old), len(new))
    lo = 0
    while lo < n and old[lo] == new[lo]:
        lo += 1
    tail = 0
    while tail < n - lo and old[-1 - tail] == new[-1 - tail]:
        tail += 1
    return lo, len(old) - tail


def _span(node: Any) -> tuple[int, int] | None:
    meta = getattr(node, "meta", None)
    if meta is None or getattr(meta, "empty", True):
        return None
    return meta.start_pos, meta.end_pos


def _shift(node: Any, pos: int, lines: int) -> None:
    """Move the positions of a tree parsed from a snippet to where the snippet sits."""
    if isinstance(node, lark.Token):
        if node.start_pos is not None:
            node.start_pos += pos
            node.end_pos = None if node.end_pos is None else node.end_pos + pos
            node.line = None if node.line is None else node.line + lines
            node.end_line = None if node.end_line is None else node.end_line + lines
        return
    if not isinstance(node, lark.Tree):
        return
    meta = node.meta
    if not getattr(meta, "empty", True):
        meta.start_pos += pos
        meta.end_pos += pos
        meta.line += lines
        meta.end_line += lines
    for child in node.children:
        _shift(child, pos, lines)


class MemoParser:
    """blark's parser with a memo of its trees by section text (see the module docstring)."""

    def __init__(self, parser: Any) -> None:
        self._parser = parser
        self._trees: dict[tuple[str, str | None], Any] = {}
        self.spliced = 0  # sections re-parsed around their edit only
        self.whole = 0  # sections parsed whole

    def __getattr__(self, name: str) -> Any:
        return getattr(self._parser, name)

    def parse(self, text: str, start: str | None = None) -> Any:
        key = (text, start)
        if key not in self._trees:
            tree = self._splice(text) if start == STATEMENTS else None
            if tree is None:
                self.whole += 1
                tree = self._parser.parse(text, start=start)  # raises: nothing stored
            else:
                self.spliced += 1
            self._trees[key] = tree
        return self._trees[key]

    def _splice(self, new: str) -> Any:
        best: tuple[int, str, Any] | None = None
        for (old, start), tree in self._trees.items():
            if start == STATEMENTS and abs(len(old) - len(new)) < 400:
                lo, hi = _edit_span(old, new)
                if best is None or hi - lo < best[0]:
                    best = (hi - lo, old, tree)
        if best is None or best[0] > 400:
            return None
        _, old, tree = best
        lo, hi = _edit_span(old, new)
        try:
            return self._rebuild(tree, old, new, lo, hi, len(old))
        except lark.LarkError:
            return None  # the snippet alone does not parse: parse the whole section

    def _rebuild(self, node: Any, old: str, new: str, lo: int, hi: int, end: int | None) -> Any:
        """A copy of ``node`` with the edit of old[lo:hi] applied, or None (parse more)."""
        if not isinstance(node, lark.Tree):
            return None
        if node.data != STATEMENTS:
            for k, child in enumerate(node.children):
                span = _span(child)
                if span is not None and span[0] <= lo and hi <= span[1]:
                    sub = self._rebuild(child, old, new, lo, hi, None)
                    if sub is not None:
                        children = [*node.children[:k], sub, *node.children[k + 1 :]]
                        return lark.Tree(node.data, children, node.meta)
            return None
        kids = node.children
        starts = [_span(k) for k in kids]
        if not kids or any(s is None for s in starts):
            return None
        first = [s[0] for s in starts if s is not None]
        i = max((k for k, s in enumerate(first) if s <= lo), default=None)
        if i is None:
            return None
        j = max(k for k, s in enumerate(first) if s < max(hi, lo + 1))
        bound = first[j + 1] if j + 1 < len(kids) else end
        if bound is None or hi > bound:
            return None
        if i == j:
            sub = self._rebuild(kids[i], old, new, lo, hi, None)
            if sub is not None:
                return lark.Tree(node.data, [*kids[:i], sub, *kids[i + 1 :]], node.meta)
        delta = len(new) - len(old)
        part = self._parser.parse(new[first[i] : bound + delta], start=STATEMENTS)
        _shift(part, first[i], new.count("\n", 0, first[i]))
        return lark.Tree(node.data, [*kids[:i], *part.children, *kids[j + 1 :]], node.meta)


def install() -> MemoParser:
    """Put a MemoParser in front of blark's shared parser (blark looks it up at each parse)."""
    import blark.parse as bparse

    current = bparse.get_parser()
    memo = current if isinstance(current, MemoParser) else MemoParser(current)
    bparse.get_parser = lambda: memo
    return memo


def _check(sample: int = 40, seed: int = 5) -> int:
    """Compare spliced and whole parses of sampled mutants of the largest POUs."""
    import random
    import re
    import sys
    from pathlib import Path

    import blark.parse as bparse
    from blark import util

    repo = Path(__file__).resolve().parent.parent
    sys.path.insert(0, str(repo))
    from scripts.st_mutants import DEFAULT_OPERATORS, enum_members, mutants

    base = repo / "plc" / "CellCtl" / "CellPlc"
    enums = enum_members(base / "DUTs")
    files = [base / "POUs" / "Control" / "FB_ForceControl.TcPOU",
             base / "POUs" / "Modes" / "FB_PassSequencer.TcPOU"]  # fmt: skip
    todo = [m for f in files for m in mutants(f, enums, DEFAULT_OPERATORS)]
    memo = MemoParser(bparse.new_parser())
    section = re.compile(r"<ST><!\[CDATA\[(.*?)\]\]></ST>", re.S)

    def clean(text: str) -> str:
        return str(util.find_and_clean_comments(text)[1])

    for f in files:
        for body in section.findall(f.read_text()):
            memo.parse(clean(body), start=STATEMENTS)
    bad = 0
    for m in random.Random(seed).sample(todo, min(sample, len(todo))):
        old_sections = section.findall(m.file.read_text())
        for body in section.findall(m.apply(m.file.read_text())):
            if body in old_sections:
                continue
            text = clean(body)
            try:
                whole = memo._parser.parse(text, start=STATEMENTS)
            except lark.LarkError:
                continue  # an invalid mutant
            memo._trees.pop((text, STATEMENTS), None)
            got = memo.parse(text, start=STATEMENTS)
            same = got == whole
            bad += not same
            print(f"{'same' if same else 'DIFFERENT'}  {m.ident}", flush=True)
    print(f"{bad} different; spliced {memo.spliced}, whole {memo.whole}", file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(_check(int(os.environ.get("SAMPLE", "40"))))
