"""Variable declarations read by the fast parser; Earley parses the rest of a declaration part.

Touches only the text and trees it is given. Most of a declaration part is lines such as
``fSpeed : LREAL := 0.1;``, ``aX : ARRAY[1..3] OF LREAL;`` or ``sName : STRING(31);`` in VAR
blocks. Each one the fast parser reads is replaced, in the text Earley sees, by the stand-in
``x:T`` padded with spaces to the same length (its line breaks kept), so every position in
Earley's tree is the position in the real text; the stand-in's ``var1_init_decl`` is then
replaced by the fast parser's tree of the real declaration. VAR_GLOBAL blocks are left alone
(there ``x : T`` can also be a ``global_var_decl``), and so is every declaration with a pragma,
an initial value in brackets or parentheses, a pointer, an AT address or anything else not
handled below. If Earley does not give a stand-in the expected node, the whole text is parsed
again as written.
"""

from __future__ import annotations

import re
from typing import Any

import lark

from fakes.softplc.st_exprs import ExprParser, Sym
from fakes.softplc.st_tokens import KEYWORD, OP, WORD, GiveUp, Source, Terminals, scan

_BLOCKS = {"VAR", "VAR_INPUT", "VAR_OUTPUT", "VAR_IN_OUT", "VAR_TEMP", "VAR_INST", "VAR_STAT"}
_ATTRIBUTES = {"CONSTANT", "RETAIN", "NON_RETAIN", "PERSISTENT"}
_ITEMS = re.compile(r"[A-Za-z_][A-Za-z0-9_]*|'(?:\$.|[^$'])*'|\"(?:\$.|[^$\"])*\"|//[^\n]*"
                    r"|\(\*.*?\*\)|\{[^}]*\}|;|\S", re.S)  # fmt: skip
_NUMERIC = {"SINT", "INT", "DINT", "LINT", "USINT", "UINT", "UDINT", "ULINT", "REAL", "LREAL"}
_BITS = {"BOOL", "BYTE", "WORD", "DWORD", "LWORD"}
_DATES = {"TIME", "LTIME", "DATE", "LDATE", "TOD", "TIME_OF_DAY", "LTOD", "LTIME_OF_DAY", "DT",
          "DATE_AND_TIME", "LDT", "LDATE_AND_TIME"}  # fmt: skip
_STAND_IN = "x:T"
_ARRAY_PATTERN = ("_ARRAY", "LSQB", "subrange", "*", "RSQB", "_OF", "_array_spec_type")


def declaration_spans(text: str) -> list[tuple[int, int]]:
    """[first, end) of each declaration in a VAR block (not VAR_GLOBAL) up to its ``;``,
    without the ones that hold a pragma or a line break in their first three characters."""
    spans: list[tuple[int, int]] = []
    in_block = False
    lo: int | None = None
    hi = 0
    clean = True
    for m in _ITEMS.finditer(text):
        item = m.group(0)
        key = item.upper()
        if item.startswith(("//", "(*", "'", '"')):
            if item[0] in "'\"" and lo is not None:
                hi = m.end()
            continue
        if item.startswith("{"):
            clean = False
            continue
        if key in _BLOCKS:
            in_block, lo, clean = True, None, True
            continue
        if key == "END_VAR" or key.startswith("VAR_"):
            in_block, lo = False, None
            continue
        if not in_block:
            continue
        if lo is None and key in _ATTRIBUTES:
            continue
        if item == ";":
            if lo is not None and clean and "\n" not in text[lo : lo + len(_STAND_IN)]:
                spans.append((lo, hi))
            lo, clean = None, True
            continue
        if lo is None:
            lo = m.start()
        hi = m.end()
    return spans


class DeclParser(ExprParser):
    """``names : spec [:= expression]`` as blark's ``var1_init_decl`` or
    ``array_var_init_decl``."""

    def declaration(self) -> Sym:
        names = self.var1_list()
        colon = self.expect(OP, ":")
        t = self.peek()
        if t is None:
            raise GiveUp("type expected")
        if t.key == "ARRAY":
            spec = self.node("array_spec_init", [self.array_spec()])
            return self.node("array_var_init_decl", [names, colon, spec])
        kids = [self.simple_spec()]
        if self.at_op(":="):
            if self.peek(1) is not None and self.peek(1).text in ("(", "["):  # type: ignore[union-attr]
                raise GiveUp("structured initial value")
            kids += [self.take(), self.expression()]
        return self.node("var1_init_decl", [names, colon, self.node("simple_spec_init", kids)])

    def var1_list(self) -> Sym:
        first = self.node("var1", [self.variable_name()])
        star: Sym | None = None
        while self.at_op(","):
            item = [self.take(), self.node("var1", [self.variable_name()])]
            name = self.g.helper("var1_list", ("var1", "*"))
            star = self.node(name, item if star is None else [star, *item])
        return self.node("var1_list", [first] if star is None else [first, star])

    def type_token(self) -> tuple[str, Sym]:
        """An elementary type name (with blark's terminal for it) or a plain type name."""
        t = self.peek()
        if t is None or t.kind != WORD:
            raise GiveUp("type name")
        for names, term in ((_NUMERIC, "NUMERIC_TYPE_NAME"), (_BITS, "BIT_STRING_TYPE_NAME"),
                            (_DATES, "DATE_TYPE_NAME")):  # fmt: skip
            if t.key in names:
                return "elementary", self.node("elementary_type_name", [self.take(term)])
        if t.key in ("STRING", "WSTRING", "POINTER", "REFERENCE"):
            raise GiveUp("string or pointer")
        n = self.peek(1)
        if n is not None and n.kind == OP and n.text in (".", "("):
            raise GiveUp("dotted type name or call")
        return "derived", self.take("IDENTIFIER")

    def simple_spec(self) -> Sym:
        t = self.peek()
        if t is not None and t.kind == WORD and t.key in ("STRING", "WSTRING"):
            elementary = self.node("elementary_type_name", [self.string_spec()])
            return self.node("simple_specification", [elementary])
        kind, tok = self.type_token()
        if kind == "elementary":
            return self.node("simple_specification", [tok])
        return self.node("simple_specification", [self.node("simple_type_name", [tok])])

    def string_spec(self) -> Sym:
        t = self.peek()
        assert t is not None
        kids = [self.take(t.key)]
        if self.at_op("("):
            paren = [self.take(), self.expression(), self.expect(OP, ")")]
            length = self.node("parenthesized_expression", paren)
            kids.append(self.node("string_spec_length", [length]))
        return self.node("string_type_specification", kids)

    def array_spec(self) -> Sym:
        kids = [self.take("_ARRAY"), self.expect(OP, "[")]
        kids.append(self.subrange())
        star: Sym | None = None
        while self.at_op(","):
            item = [self.take(), self.subrange()]
            name = self.g.helper("array_specification", _ARRAY_PATTERN)
            star = self.node(name, item if star is None else [star, *item])
        if star is not None:
            kids.append(star)
        kids += [self.expect(OP, "]"), self.expect(KEYWORD, "OF")]
        t = self.peek()
        if t is not None and t.key == "ARRAY":
            elem = self.node("_array_spec_type", [self.array_spec()])
        else:
            kind, tok = self.type_token()
            if kind == "derived":
                tok = self.node("derived_type_name", [self.node("single_element_type_name",
                                [self.node("simple_type_name", [tok])])])  # fmt: skip
            elem = self.node("_array_spec_type", [self.node("non_generic_type_name", [tok])])
        return self.node("array_specification", [*kids, elem])

    def subrange(self) -> Sym:
        low = self.expression()
        dots = self.expect(OP, "..")
        return self.node("subrange", [low, dots, self.expression()])


def parse_with_decls(text: str, start: str, earley: lark.Lark, terms: Terminals) -> Any:
    """Earley's tree of ``text`` with the declarations the fast parser reads put in."""
    src: Source | None = None
    trees: dict[int, Any] = {}
    chars = list(text)
    for lo, hi in declaration_spans(text):
        toks = scan(text, terms, lo, hi)
        if not toks:
            continue
        src = src or Source(text)
        parser = DeclParser(src, toks, grammar_of(earley))
        try:
            _, tree = parser.declaration()
        except GiveUp:
            continue
        if parser.i != len(toks):
            continue
        trees[lo] = tree
        for i in range(lo, hi):
            if chars[i] != "\n":
                chars[i] = " "
        chars[lo : lo + len(_STAND_IN)] = _STAND_IN
    if not trees:
        return earley.parse(text, start=start)
    try:
        masked = earley.parse("".join(chars), start=start)
    except lark.LarkError:  # the error as Earley reports it on the text as written
        return earley.parse(text, start=start)
    found = 0

    def walk(n: Any) -> Any:
        nonlocal found
        if not isinstance(n, lark.Tree):
            return n
        if n.data == "var1_init_decl" and not n.meta.empty and n.meta.start_pos in trees:
            found += 1
            return trees[n.meta.start_pos]
        n.children = [walk(c) for c in n.children]
        return n

    tree = walk(masked)
    return tree if found == len(trees) else earley.parse(text, start=start)


_GRAMMARS: dict[int, Any] = {}


def grammar_of(earley: lark.Lark) -> Any:
    from fakes.softplc.st_exprs import Grammar

    g = _GRAMMARS.get(id(earley))
    if g is None:
        g = _GRAMMARS[id(earley)] = Grammar(earley)
    return g
