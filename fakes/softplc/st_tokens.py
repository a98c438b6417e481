"""The scanner of the fast statement parser (fakes.softplc.fastparse): ST text into tokens.

Touches nothing outside the text it is given. Words, numbers, strings and operators come out
with their offsets; whitespace and comments are skipped exactly where blark's grammar ignores
them. Anything the scanner is not sure to read as blark's lexer does (a pragma, a double-quoted
string, a character it does not know) makes it give up: ``scan`` returns None and the caller
parses the text with blark's Earley parser instead.
"""

from __future__ import annotations

import re
from bisect import bisect_right
from dataclasses import dataclass

import lark

# kinds of token
WORD, KEYWORD, NUMBER, STRING, OP = "word", "kw", "num", "str", "op"
BASE, DURATION = "base", "dur"  # "16#" before its digits; the text after T# or TIME#

_WS = re.compile(r"[ \t\f\r\n]+")
_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_DIGITS = re.compile(r"[0-9][0-9_]*")
_DURATION = re.compile(r"-?[0-9][0-9A-Za-z_.]*")
# the digits after 2#, 8#, 16#, 10# as blark's BIT_STRING, OCTAL_STRING, HEX_STRING, INTEGER
_BASED = {
    "2": re.compile(r"(1|0)(_?(1|0))*"),
    "8": re.compile(r"[0-7][0-7_]*"),
    "16": re.compile(r"[0-9A-F][0-9A-F_]*", re.I),
    "10": re.compile(r"[0-9][0-9_]*"),
}
_DATES = {"TOD", "TIME_OF_DAY", "LTOD", "LTIME_OF_DAY", "D", "DATE", "LDATE", "DT",
          "DATE_AND_TIME", "LDT", "LDATE_AND_TIME", "LT", "LTIME"}  # fmt: skip
# longest first: ":=" before ":", "<=" before "<", ".." before "."
_OPS = (":=", "=>", "<=", ">=", "<>", "..", "(", ")", "[", "]", ",", ";", ":", ".", "+", "-",
        "*", "/", "=", "<", ">", "^", "#")  # fmt: skip


class GiveUp(Exception):
    """The text is outside what the fast parser reads exactly; Earley parses it."""


@dataclass(slots=True)
class Tok:
    kind: str
    text: str  # as written
    key: str  # upper-case text of a word or keyword, else the text
    start: int
    end: int


class Source:
    """A text and the line/column of any offset in it (1-based, as lark counts them)."""

    def __init__(self, text: str) -> None:
        self.text = text
        self._starts = [0] + [m.end() for m in re.finditer("\n", text)]

    def line_col(self, pos: int) -> tuple[int, int]:
        i = bisect_right(self._starts, pos) - 1
        return i + 1, pos - self._starts[i] + 1

    def token(self, type_: str, tok: Tok) -> lark.Token:
        """A lark Token of ``tok`` as blark's Earley scanner makes it (its end is the line and
        column just past its last character)."""
        line, col = self.line_col(tok.start)
        end_line, end_col = self.line_col(tok.end - 1)
        return lark.Token(type_, tok.text, tok.start, line, col, end_line, end_col + 1, tok.end)


class Terminals:
    """The regular expressions of blark's terminals that the scanner must agree with."""

    def __init__(self, parser: lark.Lark) -> None:
        by_name = {t.name: t for t in parser.terminals}

        def rx(name: str) -> re.Pattern[str]:
            return re.compile(by_name[name].pattern.to_regexp())

        self.identifier = rx("IDENTIFIER")
        self.string = rx("SINGLE_BYTE_CHARACTER_STRING")
        self.real_fixed = rx("__ANON_4")  # 1.5, 1.5E-3
        self.real_exp = rx("__ANON_5")  # 1E-3


def scan(text: str, terms: Terminals, lo: int = 0, hi: int | None = None) -> list[Tok] | None:
    """The tokens of ``text[lo:hi]`` (offsets in ``text``), or None where it would not be sure
    to read it as blark does."""
    out: list[Tok] = []
    i, n = lo, len(text) if hi is None else hi
    while i < n:
        c = text[i]
        m = _WS.match(text, i)
        if m:
            i = m.end()
            continue
        if text.startswith("//", i):
            j = text.find("\n", i)
            i = n if j < 0 else j
            continue
        if text.startswith("(*", i):
            j = text.find("*)", i + 2)
            if j < 0:
                return None
            i = j + 2
            continue
        if c == "{":  # a pragma is ignored like a comment, with the ;s right after it
            j = text.find("}", i)
            if j < 0 or j + 1 >= n or text[j + 1] == ";":
                return None
            i = j + 1
            continue
        m = _WORD.match(text, i)
        if m is not None:
            word, key = m.group(0), m.group(0).upper()
            ident = terms.identifier.match(text, i)
            kind = WORD if ident is not None and ident.end() == m.end() else KEYWORD
            out.append(Tok(kind, word, key, i, m.end()))
            i = m.end()
            if text.startswith("#", i):  # a typed literal: TYPE#value
                if key in _DATES:
                    return None
                out.append(Tok(OP, "#", "#", i, i + 1))
                i += 1
                if key in ("T", "TIME"):
                    m = _DURATION.match(text, i)
                    if m is None:
                        return None
                    out.append(Tok(DURATION, m.group(0), m.group(0), i, m.end()))
                    i = m.end()
            continue
        m = _DIGITS.match(text, i)
        if m is not None and text.startswith("#", m.end()):
            based = _BASED.get(m.group(0))
            if based is None:
                return None
            out.append(Tok(BASE, m.group(0) + "#", m.group(0) + "#", i, m.end() + 1))
            i = m.end() + 1
            m = based.match(text, i)
            if m is None:
                return None
            out.append(Tok(NUMBER, m.group(0), m.group(0), i, m.end()))
            i = m.end()
            continue
        if m is not None:
            m = terms.real_fixed.match(text, i)
            if m is None:
                m = terms.real_exp.match(text, i)
            kind = NUMBER + ".real" if m is not None else NUMBER
            if m is None:
                m = _DIGITS.match(text, i)
                assert m is not None
            word = m.group(0)
            if m.end() < n and (text[m.end()].isalnum() or text[m.end()] == "_"):
                return None  # 16#FF, 2#1010, 1d2h: read by the caller from the raw text
            out.append(Tok(kind, word, word, i, m.end()))
            i = m.end()
            continue
        if c == "'":
            m = terms.string.match(text, i)
            if m is None:
                return None
            out.append(Tok(STRING, m.group(0), m.group(0), i, m.end()))
            i = m.end()
            continue
        for op in _OPS:
            if text.startswith(op, i):
                out.append(Tok(OP, op, op, i, i + len(op)))
                i += len(op)
                break
        else:
            return None  # a pragma, a "string", %IX0.0 or anything else: Earley reads it
    return out
