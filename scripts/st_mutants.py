"""Mutants of Structured Text: the mutation operators of scripts/mutate_plc.py, on tokens.

Reads one TwinCAT object file (.TcPOU) as text and returns every mutant of its implementation
sections (the bodies of the POU, its methods, properties and actions; declarations are left
alone). Touches no file and runs nothing. A mutant is one small edit of the file text: the span
it replaces, the new text, the file line, and the operator that made it:

- ``negate``: a condition of IF/ELSIF/WHILE/UNTIL becomes ``NOT (...)``;
- ``drop-operand``: one operand of an AND/OR chain (in a condition, an assignment or a
  parenthesised group) is removed with its operator;
- ``logic``: AND <-> OR, and a NOT removed;
- ``compare``: a comparison moved off its boundary (< <-> <=, > <-> >=) or turned around
  (< <-> >, <= <-> >=, = <-> <>);
- ``drop-stmt``: an assignment or call statement replaced by the empty statement;
- ``const``: a number literal changed (0 -> 1, 1 -> 0, n -> n + 1, x -> 2x; not array indices),
  TRUE <-> FALSE;
- ``enum``: a qualified enum member replaced by the next member of its type;
- ``arith`` (only on request): + <-> -, * <-> /.

The enum members come from the project's DUTs (``enum_members``).
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass, replace
from pathlib import Path

OPERATORS = ("negate", "drop-operand", "logic", "compare", "drop-stmt", "const", "enum", "arith")
DEFAULT_OPERATORS = OPERATORS[:-1]

_SECTION = re.compile(r"<ST><!\[CDATA\[(.*?)\]\]></ST>", re.S)
_TOKEN = re.compile(
    r"(?P<ws>\s+)|(?P<comment>//[^\n]*|\(\*.*?\*\)|\{[^}]*\})"
    r"|(?P<string>'(?:[^'$]|\$.)*'|\"(?:[^\"$]|\$.)*\")"
    r"|(?P<typed>[A-Za-z_]\w*#[\w.:+-]+|\d+#[\w.]+)"
    r"|(?P<number>\d[\d_]*(?:\.\d[\d_]*)?(?:[eE][+-]?\d+)?)"
    r"|(?P<ident>[A-Za-z_]\w*)"
    r"|(?P<op>:=|=>|<=|>=|<>|\.\.|\*\*|[-+*/<>=:;,.()\[\]^&#])",
    re.S,
)
_KEYWORDS = {
    "IF", "THEN", "ELSIF", "ELSE", "END_IF", "CASE", "OF", "END_CASE", "FOR", "TO", "BY", "DO",
    "END_FOR", "WHILE", "END_WHILE", "REPEAT", "UNTIL", "END_REPEAT", "RETURN", "EXIT",
    "CONTINUE", "AND", "OR", "XOR", "NOT", "MOD", "TRUE", "FALSE", "AND_THEN", "OR_ELSE",
}  # fmt: skip
_STMT_START_AFTER = {";", "THEN", "ELSE", "DO", "REPEAT", ":"}
_BOUNDARY = {"<": "<=", "<=": "<", ">": ">=", ">=": ">"}
_TURNED = {"<": ">", ">": "<", "<=": ">=", ">=": "<=", "=": "<>", "<>": "="}


@dataclass(frozen=True)
class Token:
    kind: str  # ident, number, string, typed, op
    text: str
    start: int  # offset in the file text
    end: int

    @property
    def upper(self) -> str:
        return self.text.upper()


@dataclass(frozen=True)
class Mutant:
    file: Path
    line: int
    operator: str
    start: int  # span of the file text that is replaced
    end: int
    new: str
    original: str  # the source line, stripped, before the edit
    mutated: str  # the same line after it
    column: int  # of the edit in its line
    old: str = ""  # the replaced text, whitespace collapsed
    nth: int = 0  # earlier mutants of the file with the same line text, column and edit

    @property
    def what(self) -> str:
        """The edit, e.g. "`aX[3] < fMinZ AND ` -> ``" (an empty right side is a removal)."""
        return f"`{self.old}` -> `{self.new}`"

    @property
    def ident(self) -> str:
        """Stable name across unrelated edits: file, operator, a digest of the line and the edit."""
        key = f"{self.original}|{self.column}|{self.new}" + (f"|{self.nth}" if self.nth else "")
        h = hashlib.sha1(key.encode())
        return f"{self.file.stem}:{self.operator}:{h.hexdigest()[:8]}"

    def apply(self, text: str) -> str:
        return text[: self.start] + self.new + text[self.end :]


def enum_members(dut_dir: Path) -> dict[str, list[str]]:
    """Enum type name (upper case) -> member names in declaration order, from *.TcDUT files."""
    found: dict[str, list[str]] = {}
    for path in sorted(dut_dir.glob("*.TcDUT")):
        text = re.sub(r"//[^\n]*|\(\*.*?\*\)|\{[^}]*\}", "", path.read_text(), flags=re.S)
        m = re.search(r"TYPE\s+(\w+)\s*:\s*\((.*?)\)\s*\w*\s*;", text, re.S)
        if m is None:
            continue
        names = [re.split(r"[\s:=]", part.strip())[0] for part in m.group(2).split(",")]
        found[m.group(1).upper()] = [n for n in names if n]
    return found


def tokens(text: str, lo: int, hi: int) -> list[Token]:
    out: list[Token] = []
    pos = lo
    while pos < hi:
        m = _TOKEN.match(text, pos, hi)
        if m is None:
            raise ValueError(f"cannot read ST at offset {pos}: {text[pos : pos + 20]!r}")
        kind = m.lastgroup or "op"
        if kind not in ("ws", "comment"):
            out.append(Token(kind, m.group(), m.start(), m.end()))
        pos = m.end()
    return out


def _matching(toks: list[Token], i: int) -> int:
    """Index of the bracket closing the one at i."""
    pairs = {"(": ")", "[": "]"}
    depth = 0
    for j in range(i, len(toks)):
        if toks[j].text in pairs:
            depth += 1
        elif toks[j].text in (")", "]"):
            depth -= 1
            if depth == 0:
                return j
    return len(toks) - 1


def _split(toks: list[Token], lo: int, hi: int, word: str) -> list[tuple[int, int]]:
    """Operand index ranges [a, b] of toks[lo..hi] split at depth-0 ``word`` tokens."""
    parts: list[tuple[int, int]] = []
    depth, first = 0, lo
    for j in range(lo, hi + 1):
        t = toks[j].text
        if t in ("(", "["):
            depth += 1
        elif t in (")", "]"):
            depth -= 1
        elif depth == 0 and toks[j].upper == word:
            parts.append((first, j - 1))
            first = j + 1
    parts.append((first, hi))
    return [p for p in parts if p[0] <= p[1]]


class _Builder:
    def __init__(self, path: Path, text: str) -> None:
        self.path, self.text = path, text
        self.out: list[Mutant] = []
        self.seen: set[tuple[int, int, str]] = set()

    def add(self, operator: str, start: int, end: int, new: str) -> None:
        if (start, end, new) in self.seen or self.text[start:end] == new:
            return
        self.seen.add((start, end, new))
        line_start = self.text.rfind("\n", 0, start) + 1
        line_end = self.text.find("\n", end)
        line_end = len(self.text) if line_end < 0 else line_end
        line = self.text[line_start:line_end]
        mutated = line[: start - line_start] + new + line[end - line_start :]
        m = Mutant(
            self.path, self.text.count("\n", 0, start) + 1, operator, start, end, new,
            " ".join(line.split()), " ".join(mutated.split()), start - line_start,
            " ".join(self.text[start:end].split()),
        )  # fmt: skip
        self.out.append(m)

    def drop_operands(self, toks: list[Token], lo: int, hi: int, depth: int = 0) -> None:
        """Drop each operand of the OR chain, then of each AND chain, then inside groups."""
        if depth > 8 or lo > hi:
            return
        for word in ("OR", "AND"):
            parts = _split(toks, lo, hi, word)
            if len(parts) < 2:
                continue
            for k, (a, b) in enumerate(parts):
                if k + 1 < len(parts):
                    self.add("drop-operand", toks[a].start, toks[parts[k + 1][0]].start, "")
                else:
                    self.add("drop-operand", toks[parts[k - 1][1]].end, toks[b].end, "")
            if word == "OR":
                for a, b in parts:
                    self.drop_operands(toks, a, b, depth + 1)
                return
        j = lo
        while j <= hi:
            if toks[j].text == "(":
                close = _matching(toks, j)
                before = toks[j - 1] if j > 0 else None
                is_call = before is not None and before.kind == "ident"
                if not is_call or (before is not None and before.upper in _KEYWORDS):
                    self.drop_operands(toks, j + 1, close - 1, depth + 1)
                j = close + 1
            else:
                j += 1


def mutants(path: Path, enums: dict[str, list[str]], operators: tuple[str, ...]) -> list[Mutant]:
    """Every mutant of the implementation sections of one object file, in file order."""
    text = path.read_text()
    b = _Builder(path, text)
    ops = set(operators)
    for sec in _SECTION.finditer(text):
        toks = tokens(text, sec.start(1), sec.end(1))
        _conditions(b, toks, ops)
        _statements(b, toks, ops)
        _token_ops(b, toks, enums, ops)
    b.out.sort(key=lambda m: (m.start, m.operator))
    seen: dict[str, int] = {}
    unique = []
    for m in b.out:  # the same edit of two identical lines: number the later ones
        n = seen.get(m.ident, 0)
        seen[m.ident] = n + 1
        unique.append(replace(m, nth=n) if n else m)
    return unique


def _conditions(b: _Builder, toks: list[Token], ops: set[str]) -> None:
    for i, t in enumerate(toks):
        end_word = {"IF": "THEN", "ELSIF": "THEN", "WHILE": "DO", "UNTIL": ";"}.get(t.upper)
        if end_word is None:
            continue
        j = i + 1
        while j < len(toks) and toks[j].upper not in (end_word, "END_REPEAT"):
            j += 1
        if j >= len(toks) or j == i + 1:
            continue
        first, last = toks[i + 1], toks[j - 1]
        if "negate" in ops:
            b.add("negate", first.start, last.end, f"NOT ({b.text[first.start : last.end]})")
        if "drop-operand" in ops:
            b.drop_operands(toks, i + 1, j - 1)


def _statements(b: _Builder, toks: list[Token], ops: set[str]) -> None:
    for i, t in enumerate(toks):
        if t.kind != "ident" or t.upper in _KEYWORDS:
            continue
        if i > 0 and toks[i - 1].upper not in _STMT_START_AFTER:
            continue
        if i > 0 and toks[i - 1].text == ":" and i > 1 and toks[i - 2].text == ")":
            continue
        j, depth, assign = i, 0, -1
        while j < len(toks) and not (depth == 0 and toks[j].text == ";"):
            if toks[j].text in ("(", "["):
                depth += 1
            elif toks[j].text in (")", "]"):
                depth -= 1
            elif depth == 0 and toks[j].text == ":=" and assign < 0:
                assign = j
            j += 1
        if j >= len(toks):
            continue
        if "drop-stmt" in ops:
            b.add("drop-stmt", t.start, toks[j].end, ";")
        if "drop-operand" in ops and assign > 0:
            b.drop_operands(toks, assign + 1, j - 1)


def _token_ops(b: _Builder, toks: list[Token], enums: dict[str, list[str]], ops: set[str]) -> None:
    index_depth = 0
    for i, t in enumerate(toks):
        u = t.upper
        if t.text == "[":
            index_depth += 1
        elif t.text == "]":
            index_depth -= 1
        prev = toks[i - 1] if i > 0 else None
        if "logic" in ops:
            if u in ("AND", "OR"):
                b.add("logic", t.start, t.end, "OR" if u == "AND" else "AND")
            elif u == "NOT":
                b.add("logic", t.start, toks[i + 1].start, "")
        if "compare" in ops and t.kind == "op":
            if t.text in _BOUNDARY:
                b.add("compare", t.start, t.end, _BOUNDARY[t.text])
            if t.text in _TURNED:
                b.add("compare", t.start, t.end, _TURNED[t.text])
        if "const" in ops:
            if u in ("TRUE", "FALSE"):
                b.add("const", t.start, t.end, "FALSE" if u == "TRUE" else "TRUE")
            elif t.kind == "number" and index_depth == 0:
                b.add("const", t.start, t.end, _changed_number(t.text))
        qualified = i + 2 < len(toks) and toks[i + 1].text == "." and toks[i + 2].kind == "ident"
        if "enum" in ops and t.kind == "ident" and u in enums and qualified:
            members = enums[u]
            names = [m.upper() for m in members]
            here = toks[i + 2].upper
            if here in names and len(members) > 1:
                nxt = members[(names.index(here) + 1) % len(members)]
                b.add("enum", toks[i + 2].start, toks[i + 2].end, nxt)
        if "arith" in ops and t.kind == "op" and t.text in "+-*/" and prev is not None:
            binary = prev.kind in ("ident", "number", "typed") or prev.text in (")", "]")
            if binary and prev.upper not in _KEYWORDS:
                b.add("arith", t.start, t.end, {"+": "-", "-": "+", "*": "/", "/": "*"}[t.text])


def _changed_number(text: str) -> str:
    clean = text.replace("_", "")
    if "." in clean or "e" in clean.lower():
        value = float(clean)
        return "1.0" if value == 0.0 else repr(value * 2.0)
    value_i = int(clean)
    return "1" if value_i == 0 else "0" if value_i == 1 else str(value_i + 1)
