"""A fast, exact parser for ST statement lists: the lark tree blark's Earley parser builds.

Touches only the lark parser it is given (reads its rules and tree callbacks). Blark's Earley
parser needs about 0.25 ms per character; the statements of a POU body are mostly assignments,
calls and IF/CASE/FOR/WHILE/REPEAT around expressions, which this recursive descent reads in a
few microseconds per token. It does not build trees of its own: for every node it picks the
compiled grammar rule Earley derives there and calls that rule's lark callback with the same
children, so inlining, ``None`` placeholders and propagated positions are lark's own. Where blark's
grammar is ambiguous the choice is the one Earley makes (``-1`` in an expression is a unary minus,
a CASE label ``cA`` is an enumerated value, ``f(a := 1)`` names a parameter, an END_IF takes one
``;``); constructs it is not sure of (labels, ``S=``, pragmas, typed dates, runs of ``;``, ...)
make it give up, and the caller parses the text with Earley. ``tests/unit/softplc/
test_fastparse.py`` compares its trees with Earley's on every file of plc/.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ClassVar

import lark

from fakes.softplc.bodies import parse_with_bodies
from fakes.softplc.decl_parts import DeclPartParser
from fakes.softplc.decls import parse_with_decls
from fakes.softplc.st_exprs import ExprParser, Grammar, Sym
from fakes.softplc.st_tokens import KEYWORD, NUMBER, OP, WORD, GiveUp, Source, Terminals, Tok, scan

_ENDS = {"END_IF", "ELSE", "ELSIF", "END_CASE", "END_FOR", "END_WHILE", "UNTIL", "END_REPEAT"}
_LABEL_KINDS = (WORD, NUMBER)


class StatementParser(ExprParser):
    """One statement list (blark's ``statement_list`` start rule)."""

    def statement_list(self, case_body: bool = False) -> Sym:
        rule = "case_element_statement_list" if case_body else "statement_list"
        inner = "_case_element_statement" if case_body else "_statement"
        acc: Sym | None = None
        while True:
            t = self.peek()
            if t is None or (t.kind == KEYWORD and t.key in _ENDS):
                break
            if case_body and self.at_case_label():
                break
            acc = self.plus(rule, acc, self.statement(inner))
        if acc is None:
            raise GiveUp("empty statement list")
        return self.node(rule, [acc])

    def statement(self, inner: str) -> Sym:
        t = self.peek()
        assert t is not None
        if t.kind == OP and t.text == ";":
            semi = self.take()
            self.no_more_semicolons()
            return self.node(inner, [semi])
        if t.kind == KEYWORD:
            fn = self._KEYWORDS.get(t.key)
            if fn is None:
                raise GiveUp(f"statement {t.key}")
            return self.node(inner, [fn(self)])
        if t.kind != WORD:
            raise GiveUp("statement start")
        var = self.variable()
        if self.at_op(":="):
            kids = [self.var_node(var), self.take("ASSIGNMENT"), self.expression(), self.semis()]
            return self.node(inner, [self.node("assignment_statement", kids)])
        if self.at_op("("):
            call = self.call(var)
            if self.at_op("."):
                raise GiveUp("chained call")
            return self.node(inner, [self.node("function_call_statement", [call, self.semis()])])
        raise GiveUp("statement form")

    def semis(self) -> Sym:
        """The one ``;`` closing a statement (runs of them are left to Earley, which shares
        them between the statement and empty statements in no fixed way)."""
        semi = self.expect(OP, ";")
        self.no_more_semicolons()
        return self.node(self.SEMIS, [semi])

    def tail_semis(self, kids: list[Sym]) -> list[Sym]:
        """An END_xxx's optional ``;``."""
        if self.at_op(";"):
            kids.append(self.semis())
        return kids

    def no_more_semicolons(self) -> None:
        if self.at_op(";"):
            raise GiveUp("a run of ;")

    def at_case_label(self) -> bool:
        """Whether the next tokens start a CASE label (``1, 2..3, E.A:``), not a statement:
        literals, names, ``.``, ``..``, ``,``, ``#``, ``-`` up to a ``:``."""
        i = self.i
        while i < len(self.toks):
            t = self.toks[i]
            if t.kind == OP and t.text == ":":
                return i > self.i
            if t.kind in _LABEL_KINDS or (t.kind == OP and t.text in (".", "..", ",", "#", "-")):
                i += 1
                continue
            return False
        return False

    def case_label(self) -> Sym:
        t, n = self.peek(), self.peek(1)
        if t is None or n is None:
            raise GiveUp("case label")
        if self.label_ends(1) and t.kind == NUMBER:
            lit = self.integer_literal([])
        elif (
            (t.kind, t.text, n.kind) == (OP, "-", NUMBER)
            and n.start == t.end
            and self.label_ends(2)
        ):
            self.i += 2
            signed = Tok(NUMBER, "-" + n.text, "-" + n.text, t.start, n.end)
            anyi = self.node("any_integer", [self.sym("SIGNED_INTEGER", signed)])
            lit = self.node("integer_literal", [anyi])
        elif t.kind == WORD and t.key not in ("TRUE", "FALSE") and not self.at_label_range():
            lit = self.enum_value()
        else:
            low = self.expression()
            dots = self.expect(OP, "..")
            lit = self.node("subrange", [low, dots, self.expression()])
        return self.node("case_list_element", [lit])

    def label_ends(self, k: int) -> bool:
        t = self.peek(k)
        return t is not None and t.kind == OP and t.text in (":", ",")

    def at_label_range(self) -> bool:
        i = self.i
        while i < len(self.toks) and not (self.toks[i].kind == OP and self.toks[i].text in ":,"):
            if self.toks[i].text == "..":
                return True
            i += 1
        return False

    def enum_value(self) -> Sym:
        """``E_S.A`` (one DOTTED_IDENTIFIER token), ``cA`` or ``E_S#A``."""
        first = self.next()
        prefix: list[Sym] = []
        if self.at_op("#"):
            prefix = [("enumerated_type_name", self.tok(first, "IDENTIFIER")), self.take()]
            first = self.next()
            if first.kind != WORD:
                raise GiveUp("enum value")
        start, end = first.start, first.end
        while self.at_op(".") and self.peek(1) is not None:
            dot, word = self.toks[self.i], self.toks[self.i + 1]
            if dot.start != end or word.start != dot.end or word.kind != WORD:
                raise GiveUp("dotted name with spaces")
            self.i += 2
            end = word.end
        text = self.src.text[start:end]
        dotted = Tok(WORD, text, text.upper(), start, end)
        return self.node("enumerated_value", [*prefix, self.sym("DOTTED_IDENTIFIER", dotted)])

    # -- compound statements

    def if_statement(self) -> Sym:
        kids: list[Sym] = [self.take(), self.expression(), self.expect(KEYWORD, "THEN")]
        if not self.at_keyword("ELSIF", "ELSE", "END_IF"):
            kids.append(self.statement_list())
        acc: Sym | None = None
        while self.at_keyword("ELSIF"):
            clause = [self.take(), self.expression(), self.expect(KEYWORD, "THEN")]
            if not self.at_keyword("ELSIF", "ELSE", "END_IF"):
                clause.append(self.statement_list())
            acc = self.plus(self.IF_ELSIFS, acc, self.node("else_if_clause", clause))
        if acc is not None:
            kids.append(acc)
        if self.at_keyword("ELSE"):
            kids.append(self.else_clause("END_IF"))
        kids.append(self.expect(KEYWORD, "END_IF"))
        return self.node("if_statement", self.tail_semis(kids))

    def else_clause(self, end: str) -> Sym:
        kids = [self.take()]
        if not self.at_keyword(end):
            kids.append(self.statement_list())
        return self.node("else_clause", kids)

    def case_statement(self) -> Sym:
        kids: list[Sym] = [self.take(), self.expression(), self.expect(KEYWORD, "OF")]
        acc: Sym | None = None
        while not self.at_keyword("ELSE", "END_CASE"):
            first = self.case_label()
            star: Sym | None = None
            while self.at_op(","):
                item = [self.take(), self.case_label()]
                star = self.node(self.CASE_LABELS, item if star is None else [star, *item])
            labels = self.node("case_list", [first] if star is None else [first, star])
            element = [labels, self.expect(OP, ":")]
            if not self.at_keyword("ELSE", "END_CASE") and not self.at_case_label():
                element.append(self.statement_list(case_body=True))
            acc = self.plus(self.CASE_ELEMENTS, acc, self.node("case_element", element))
        if acc is None:
            raise GiveUp("CASE without elements")
        kids.append(self.node("case_elements", [acc]))
        if self.at_keyword("ELSE"):
            kids.append(self.else_clause("END_CASE"))
        kids.append(self.expect(KEYWORD, "END_CASE"))
        return self.node("case_statement", self.tail_semis(kids))

    def for_statement(self) -> Sym:
        kids: list[Sym] = [self.take()]
        t = self.peek()
        if t is None or t.kind != WORD:
            raise GiveUp("FOR variable")
        kids.append(self.node("control_variable", [self.symbolic(self.variable())]))
        kids.append(self.expect(OP, ":="))
        for_list = [self.expression(), self.expect(KEYWORD, "TO"), self.expression()]
        if self.at_keyword("BY"):
            for_list += [self.take(), self.expression()]
        kids += [self.node("_for_list", for_list), self.expect(KEYWORD, "DO")]
        kids += [self.statement_list(), self.expect(KEYWORD, "END_FOR")]
        return self.node("for_statement", self.tail_semis(kids))

    def while_statement(self) -> Sym:
        kids = [self.take(), self.expression(), self.expect(KEYWORD, "DO"), self.statement_list()]
        kids.append(self.expect(KEYWORD, "END_WHILE"))
        return self.node("while_statement", self.tail_semis(kids))

    def repeat_statement(self) -> Sym:
        kids = [self.take(), self.statement_list(), self.expect(KEYWORD, "UNTIL")]
        kids += [self.expression(), self.expect(KEYWORD, "END_REPEAT")]
        return self.node("repeat_statement", self.tail_semis(kids))

    def _keyword_statement(self, rule: str) -> Sym:
        return self.node(rule, [self.take(), self.semis()])

    _KEYWORDS: ClassVar[dict[str, Callable[[StatementParser], Sym]]] = {
        "IF": if_statement,
        "CASE": case_statement,
        "FOR": for_statement,
        "WHILE": while_statement,
        "REPEAT": repeat_statement,
        "RETURN": lambda p: p._keyword_statement("return_statement"),
        "EXIT": lambda p: p._keyword_statement("exit_statement"),
        "CONTINUE": lambda p: p._keyword_statement("continue_statement"),
    }


class FastParser:
    """Stands in for blark's lark parser (``parse(text, start=...)``, ``options``): statement
    lists and FB/METHOD declaration parts it reads exactly are built here; in other texts the
    POU bodies and simple VAR lines it reads are spliced into Earley's tree of the rest."""

    def __init__(self, earley: lark.Lark) -> None:
        self.earley = earley
        self.options = earley.options
        self.terminals = Terminals(earley)
        self.grammar = Grammar(earley)

    def try_fast(self, text: str, start: str) -> Any | None:
        """The tree of ``text``, or None where Earley must parse it."""
        return self.statements(text, 0, len(text)) if start == "statement_list" else None

    def statements(self, text: str, lo: int, hi: int) -> Any | None:
        """The statement list ``text[lo:hi]`` (positions in ``text``), or None."""
        toks = scan(text, self.terminals, lo, hi)
        if not toks:
            return None
        parser = StatementParser(Source(text), toks, self.grammar)
        try:
            _, tree = parser.statement_list()
        except GiveUp:
            return None
        return tree if parser.i == len(toks) else None

    def declaration_part(self, text: str, start: str) -> Any | None:
        """A FUNCTION_BLOCK's or METHOD's declaration part read whole, or None."""
        if start not in ("function_block_type_declaration", "function_block_method_declaration"):
            return None
        toks = scan(text, self.terminals)
        if not toks:
            return None
        try:
            return DeclPartParser(Source(text), toks, self.grammar).part(start)
        except GiveUp:
            return None

    def parse(self, text: str, start: str | None = None, on_error: Any = None) -> Any:
        start = start or self.options.start[0]
        if on_error is None and start == "statement_list":
            tree = self.try_fast(text, start)
            if tree is not None:
                return tree
        elif on_error is None:  # declarations and library texts: bodies, declarations here
            whole = self.declaration_part(text, start)
            if whole is not None:
                return whole

            def rest(masked: str, start: str) -> Any:  # what is left, with the VAR lines masked
                return parse_with_decls(masked, start, self.earley, self.terminals)

            def plain(original: str, start: str) -> Any:
                return self.earley.parse(original, start=start)

            return parse_with_bodies(text, start, rest, plain, self.statements)
        return self.earley.parse(text, start=start, on_error=on_error)
