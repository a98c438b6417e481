"""Expressions, variables, calls and literals of the fast statement parser (fastparse.py).

Touches only the lark parser whose grammar it reads. Each ``node`` call names the compiled
rule Earley would derive (its origin and the symbols of its expansion) and hands lark's own
callback for that rule the children, so the trees are lark's; the symbols are (name, value)
pairs so that an inlined ``?rule`` keeps the name its parent expects.
"""

from __future__ import annotations

import itertools
import re
from typing import Any

import lark

from fakes.softplc.st_tokens import (
    BASE,
    DURATION,
    KEYWORD,
    NUMBER,
    OP,
    STRING,
    WORD,
    GiveUp,
    Source,
    Tok,
)

Sym = tuple[str, Any]  # (grammar symbol, lark Tree / Token / callback result)

# the anonymous terminals of the operators and keywords the statements use
_OP_NAMES = {";": "SEMICOLON", ",": "COMMA", "(": "LPAR", ")": "RPAR", "[": "LSQB",
             "]": "RSQB", ".": "DOT", ":": "COLON", "..": "__ANON_8", "=>": "__ANON_10",
             "#": "HASH", ":=": "ASSIGNMENT", "^": "DEREFERENCED"}  # fmt: skip
# (rule, operator terminal, operand rule) from the loosest binding level down
_LEVELS = (
    ("assignment_expression", "LOGICAL_OR_ELSE", "or_else_expression"),
    ("or_else_expression", "LOGICAL_AND_THEN", "and_then_expression"),
    ("and_then_expression", "LOGICAL_OR", "xor_expression"),
    ("xor_expression", "LOGICAL_XOR", "and_expression"),
    ("and_expression", "LOGICAL_AND", "comparison_expression"),
    ("comparison_expression", "EQUALS_OP", "equality_expression"),
    ("equality_expression", "COMPARE_OP", "add_expression"),
    ("add_expression", "ADD_OPERATOR", "expression_term"),
    ("expression_term", "MULTIPLY_OPERATOR", "unary_expression"),
)
_OPERATORS = {
    "LOGICAL_OR_ELSE": {"OR_ELSE"}, "LOGICAL_AND_THEN": {"AND_THEN"}, "LOGICAL_OR": {"OR"},
    "LOGICAL_XOR": {"XOR"}, "LOGICAL_AND": {"AND"}, "EQUALS_OP": {"=", "<>"},
    "COMPARE_OP": {"<=", ">=", "<", ">"}, "ADD_OPERATOR": {"+", "-"},
    "MULTIPLY_OPERATOR": {"MOD", "*", "/"},
}  # fmt: skip
_NAMED = {("op", ":="), ("op", "=>")}  # f(x := 1): a named parameter, not x := 1 as a value
_INT_TYPES = {"SINT", "INT", "DINT", "LINT", "USINT", "UINT", "UDINT", "ULINT"}
_REAL_TYPES = {"REAL", "LREAL"}
_UNIT = re.compile(r"([0-9][0-9_]*(?:\.[0-9][0-9_]*)?)(ms|d|h|m|s)(_?)", re.I)
_UNIT_RULES = {"d": "days", "h": "hours", "m": "minutes", "s": "seconds", "ms": "milliseconds"}
_NEXT_UNIT = {"d": "h", "h": "m", "m": "s", "s": "ms"}


class Grammar:
    """The compiled rules of a lark parser by (origin, expansion), with their callbacks."""

    def __init__(self, parser: lark.Lark) -> None:
        callbacks = parser._callbacks
        self.rules: dict[tuple[str, tuple[str, ...]], Any] = {}
        self._helpers: dict[tuple[str, tuple[str, ...]], str] = {}
        seen: dict[tuple[str, tuple[str, ...]], Any] = {}
        for rule in parser.rules:
            key = (rule.origin.name, tuple(s.name for s in rule.expansion))
            shape = (rule.alias, rule.options.empty_indices, rule.options.expand1)
            if key in seen:  # one expansion twice: the same tree only if built the same way
                if seen[key] != shape:
                    self.rules.pop(key, None)
                continue
            seen[key] = shape
            self.rules[key] = callbacks[rule]

    def helper(self, origin: str, pattern: tuple[str, ...]) -> str:
        """The name lark gave the repetition helper at ``*`` in ``origin``'s ``pattern``."""
        key = (origin, pattern)
        name = self._helpers.get(key)
        if name is None:
            name = self._helpers[key] = self._find_helper(origin, pattern)
        return name

    def _find_helper(self, origin: str, pattern: tuple[str, ...]) -> str:
        found: list[str] = []
        for o, names in self.rules:
            if o == origin and len(names) == len(pattern):
                picked = [n for n, p in zip(names, pattern, strict=True) if p == "*"]
                fits = all(p in ("*", n) for n, p in zip(names, pattern, strict=True))
                if fits and picked and picked[0].startswith("__"):
                    found.append(picked[0])
        own = [n for n in found if n.startswith(f"__{origin}_")]  # not a shared ";"* helper
        if own or found:
            return (own or found)[0]
        raise LookupError(f"no rule {origin} {pattern}")


class ExprParser:
    """Tokens in, lark trees out: the expression part of blark's grammar."""

    def __init__(self, src: Source, toks: list[Tok], grammar: Grammar) -> None:
        self.src, self.toks, self.i, self.g = src, toks, 0, grammar
        h = grammar.helper
        self.SEMIS = h("assignment_statement", ("_variable", "ASSIGNMENT", "expression", "*"))
        self.IF_ELSIFS = h("if_statement", ("_IF", "expression", "_THEN", "*", "_END_IF"))
        self.CASE_ELEMENTS = h("case_elements", ("*",))
        self.CASE_LABELS = h("case_list", ("case_list_element", "*"))
        self.PARAMS = h("function_call", ("symbolic_variable", "LPAR", "param_assignment", "*",
                                          "RPAR"))  # fmt: skip
        self.SUBSCRIPTS = h("subscript_list", ("LSQB", "_subscript", "*", "RSQB"))
        self.SELECTORS = h("multi_element_variable", ("variable_name", "*"))
        self.STMTS = {
            "statement_list": h("statement_list", ("*",)),
            "case_element_statement_list": h("case_element_statement_list", ("*",)),
        }
        self.STARS = {lv: h(lv, (arg, "*")) for lv, _, arg in _LEVELS}

    @staticmethod
    def grammar_of(parser: lark.Lark) -> Grammar:
        return Grammar(parser)

    # -- tokens and nodes

    def peek(self, k: int = 0) -> Tok | None:
        j = self.i + k
        return self.toks[j] if j < len(self.toks) else None

    def next(self) -> Tok:
        if self.i >= len(self.toks):
            raise GiveUp("end of text")
        self.i += 1
        return self.toks[self.i - 1]

    def take(self, name: str | None = None) -> Sym:
        """The next token as the terminal ``name`` (default: its keyword or operator)."""
        t = self.next()
        if name is None:
            name = "_" + t.key if t.kind == KEYWORD else _OP_NAMES.get(t.text, "")
        return name, self.src.token(name, t)

    def expect(self, kind: str, text: str) -> Sym:
        t = self.peek()
        if t is None or t.kind != kind or t.key != text:
            raise GiveUp(f"expected {text}")
        return self.take()

    def at_op(self, *texts: str) -> bool:
        t = self.peek()
        return t is not None and t.kind == OP and t.text in texts

    def at_keyword(self, *keys: str) -> bool:
        t = self.peek()
        return t is not None and t.kind == KEYWORD and t.key in keys

    def node(self, origin: str, kids: list[Sym]) -> Sym:
        cb = self.g.rules.get((origin, tuple(n for n, _ in kids)))
        if cb is None:
            raise GiveUp(f"no rule {origin}")
        return origin, cb([v for _, v in kids])

    def plus(self, helper_of: str, acc: Sym | None, item: Sym) -> Sym:
        """One more item of a left-recursive ``x+`` / ``x*`` helper rule."""
        name = self.STMTS.get(helper_of, helper_of)
        return self.node(name, [item] if acc is None else [acc, item])

    # -- expressions

    def expression(self) -> Sym:
        return self.node("expression", [self.level(0)])

    def level(self, k: int) -> Sym:
        rule, op_name, _ = _LEVELS[k]
        first = self.level(k + 1) if k + 1 < len(_LEVELS) else self.unary()
        ops = _OPERATORS[op_name]
        star: Sym | None = None
        while True:
            t = self.peek()
            if t is None or t.kind not in (OP, KEYWORD) or t.key not in ops:
                break
            op = self.take(op_name)
            right = self.level(k + 1) if k + 1 < len(_LEVELS) else self.unary()
            star = self.node(self.STARS[rule], [op, right] if star is None else [star, op, right])
        return self.node(rule, [first] if star is None else [first, star])

    def unary(self) -> Sym:
        t = self.peek()
        if t is not None and (t.kind, t.key) in (("kw", "NOT"), ("op", "-"), ("op", "+")):
            op = self.take("UNARY_OPERATOR")
            return self.node("unary_expression", [op, self.primary()])
        return self.node("unary_expression", [self.primary()])

    def primary(self) -> Sym:
        t = self.peek()
        if t is None:
            raise GiveUp("end of text")
        if t.kind == OP and t.text == "(":
            kids = [self.take(), self.expression(), self.expect(OP, ")")]
            return self.node("primary_expression", [self.node("parenthesized_expression", kids)])
        if t.kind == WORD and t.key not in ("TRUE", "FALSE") and not self.typed_literal_ahead():
            var = self.variable()
            if self.at_op("("):
                call = self.call(var)
                if self.at_op("."):
                    raise GiveUp("chained call")
                return self.node("primary_expression", [call])
            return self.node("primary_expression", [self.var_node(var)])
        return self.node("primary_expression", [self.constant()])

    def typed_literal_ahead(self) -> bool:
        t, h = self.peek(), self.peek(1)
        return (
            t is not None and h is not None and h.kind == OP and h.text == "#" and h.start == t.end
        )

    # -- variables and calls

    def variable(self) -> list[Sym]:
        """A variable as its parts: variable_name, then subscript lists and field selectors."""
        parts = [self.variable_name()]
        while True:
            t = self.peek()
            if t is None or t.kind != OP:
                return parts
            if t.text == "[":
                kids = [self.take(), self.subscript()]
                star = None
                while self.at_op(","):
                    item = [self.take(), self.subscript()]
                    star = self.node(self.SUBSCRIPTS, item if star is None else [star, *item])
                kids += ([star] if star else []) + [self.expect(OP, "]")]
                if self.at_op("^") and not self.deref_then_dot():
                    kids.append(self.take())
                parts.append(self.node("subscript_list", kids))
            elif t.text == ".":
                kids = [self.take()]
                n = self.peek()
                if n is not None and n.kind == NUMBER:
                    kids.append(self.take("INTEGER"))
                else:
                    kids.append(self.variable_name())
                parts.append(self.node("field_selector", kids))
            else:
                return parts

    def subscript(self) -> Sym:
        return self.node("_subscript", [self.expression()])

    def deref_then_dot(self) -> bool:
        """``p^.x``: Earley puts that ``^`` in the name or in the field selector depending on
        what follows, so it is left to Earley."""
        t, n = self.peek(), self.peek(1)
        if t is not None and t.text == "^" and n is not None and n.kind == OP and n.text == ".":
            raise GiveUp("^.")
        return False

    def variable_name(self) -> Sym:
        t = self.peek()
        if t is None or t.kind != WORD:
            raise GiveUp("name expected")
        kids = [self.take("IDENTIFIER")]
        if self.at_op("^") and not self.deref_then_dot():
            kids.append(self.take())
        return self.node("variable_name", kids)

    def symbolic(self, parts: list[Sym]) -> Sym:
        if len(parts) == 1:
            return self.node("symbolic_variable", parts)
        acc: Sym | None = None
        for p in parts[1:]:
            acc = self.node(self.SELECTORS, [p] if acc is None else [acc, p])
        assert acc is not None
        mev = self.node("multi_element_variable", [parts[0], acc])
        return self.node("symbolic_variable", [mev])

    def var_node(self, parts: list[Sym]) -> Sym:
        return self.node("_variable", [self.symbolic(parts)])

    def call(self, parts: list[Sym]) -> Sym:
        kids = [self.symbolic(parts), self.take()]
        if not self.at_op(")"):
            kids.append(self.param())
            star = None
            while self.at_op(","):
                comma = self.take()
                if self.at_op(")"):
                    raise GiveUp("trailing comma")
                item = [comma, self.param()]
                star = self.node(self.PARAMS, item if star is None else [star, *item])
            if star is not None:
                kids.append(star)
        kids.append(self.expect(OP, ")"))
        if self.at_op("^"):
            kids.append(self.take())
        return self.node("function_call", kids)

    def param(self) -> Sym:
        t, n = self.peek(), self.peek(1)
        if t is not None and t.kind == KEYWORD and t.key == "NOT":
            n2 = self.peek(2)
            if n is not None and n.kind == WORD and n2 is not None and n2.text == "=>":
                kids = [self.take("LOGICAL_NOT"), self.variable_name(), self.take()]
                return self.node("param_assignment", self.param_value(kids))
        if t is not None and t.kind == WORD and n is not None and (n.kind, n.text) in _NAMED:
            kids = [self.variable_name(), self.take()]
            return self.node("param_assignment", self.param_value(kids))
        return self.node("param_assignment", [self.expression()])

    def param_value(self, kids: list[Sym]) -> list[Sym]:
        if not self.at_op(",", ")"):
            kids.append(self.expression())
        return kids

    # -- literals

    def constant(self) -> Sym:
        t = self.next()
        if t.kind == STRING:
            lit = self.node("string_literal", [self.sym("SINGLE_BYTE_CHARACTER_STRING", t)])
            return self.node("constant", [lit])
        if t.kind == WORD and t.key in ("TRUE", "FALSE"):
            name = t.key + "_VALUE"
            return self.node("constant", [self.node("boolean_literal", [self.sym(name, t)])])
        if t.kind == NUMBER + ".real":
            real = self.real([], t)
            return self.node("constant", [self.node("numeric_literal", [real])])
        if t.kind in (NUMBER, BASE):
            self.i -= 1
            lit = self.integer_literal([])
            return self.node("constant", [self.node("numeric_literal", [lit])])
        if t.kind == WORD and self.at_op("#"):
            if t.key in ("T", "TIME"):
                return self.node("constant", [self.node("time_literal", [self.duration(t)])])
            h = self.take()
            n = self.peek()
            if t.key in _REAL_TYPES and n is not None and n.kind == NUMBER + ".real":
                real = self.real([self.sym("REAL_TYPE_NAME", t), h], self.next())
                return self.node("constant", [self.node("numeric_literal", [real])])
            if t.key in _INT_TYPES and n is not None and n.kind in (NUMBER, BASE):
                lit = self.integer_literal([self.sym("INTEGER_TYPE_NAME", t), h])
                return self.node("constant", [self.node("numeric_literal", [lit])])
        raise GiveUp("literal")

    def tok(self, t: Tok, name: str) -> Any:
        return self.src.token(name, t)

    def sym(self, name: str, t: Tok) -> Sym:
        return name, self.src.token(name, t)

    def real(self, prefix: list[Sym], t: Tok) -> Sym:
        name = "__ANON_4" if "." in t.text else "__ANON_5"
        return self.node("real_literal", [*prefix, (name, self.tok(t, name))])

    def integer_literal(self, prefix: list[Sym]) -> Sym:
        t = self.next()
        if t.kind == BASE:
            digits = self.next()
            base = {"2#": ("__ANON_0", "BIT_STRING"), "8#": ("__ANON_1", "OCTAL_STRING"),
                    "16#": ("__ANON_2", "HEX_STRING")}.get(t.text)  # fmt: skip
            if base is None:  # 10#
                inner = self.node("integer", [self.sym("__ANON_3", t), self.sym("INTEGER", digits)])
                anyi = self.node("any_integer", [inner])
            else:
                anyi = self.node("any_integer", [self.sym(base[0], t), self.sym(base[1], digits)])
        elif t.kind == NUMBER:
            inner = self.node("integer", [("INTEGER", self.tok(t, "INTEGER"))])
            anyi = self.node("any_integer", [inner])
        else:
            raise GiveUp("integer")
        return self.node("integer_literal", [*prefix, anyi])

    def duration(self, t: Tok) -> Sym:
        kids: list[Sym] = [(t.key, self.tok(t, t.key)), self.take()]
        body = self.next()
        if body.kind != DURATION:
            raise GiveUp("duration")
        text, pos = body.text, body.start
        if text.startswith("-"):
            kids.append(("MINUS", self.tok(Tok(OP, "-", "-", pos, pos + 1), "MINUS")))
            text, pos = text[1:], pos + 1
        parts: list[tuple[Tok, Tok, Tok | None]] = []
        j = 0
        while j < len(text):
            m = _UNIT.match(text, j)
            if m is None:
                raise GiveUp("duration unit")
            p = pos + m.start()
            num = Tok(NUMBER, m.group(1), m.group(1), p, p + len(m.group(1)))
            p = num.end
            unit = Tok(OP, m.group(2), m.group(2).lower(), p, p + len(m.group(2)))
            under = Tok(OP, "_", "_", unit.end, unit.end + 1) if m.group(3) else None
            parts.append((num, unit, under))
            j = m.end()
        if not parts or parts[-1][2] is not None:
            raise GiveUp("duration")
        for (_, u, _), (_, nxt, _) in itertools.pairwise(parts):
            if _NEXT_UNIT.get(u.key) != nxt.key:
                raise GiveUp("duration units out of order")
        if any("." in n.text for n, _, _ in parts[:-1]):
            raise GiveUp("fixed point before the last unit")
        acc: Sym | None = None
        for num, unit, under in reversed(parts):
            numname = "FIXED_POINT" if "." in num.text else "INTEGER"
            uname = unit.key.upper()
            kid = [(numname, self.tok(num, numname)), (uname, self.tok(unit, uname))]
            if acc is not None:
                if under is not None:
                    kid.append(("UNDERSCORE", self.tok(under, "UNDERSCORE")))
                kid.append(acc)
            acc = self.node(_UNIT_RULES[unit.key], kid)
        assert acc is not None
        kids.append(self.node("_interval", [acc]))
        return self.node("duration", kids)
