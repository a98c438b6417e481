"""The parser the soft PLC hands blark: the exact fast parser first, blark's Earley parser for
the rest, set up to spend less time per character.

Touches only lark objects in this process. fakes.softplc.fastparse reads statement lists and
declaration parts itself and builds the trees through the grammar's own callbacks; what it is
not sure of goes to Earley. For Earley, the grammar symbols of the parser built here get plain
``str`` names, and lark's ``Symbol``/``Rule`` equality first tries identity. Neither changes what
any comparison answers, so the trees are the ones blark's own parser builds; they only remove
Python-level calls from the Earley completer's inner loop, which compares the symbol each item
of a column expects with the symbol just completed (``Symbol.__eq__`` and, through the names,
``Token.__eq__``).
"""

from __future__ import annotations

from typing import Any

import blark.parse as bparse
import lark
import lark.grammar

from fakes.softplc.fastparse import FastParser

_PARSER: FastParser | None = None
_SYMBOL_EQ: Any = lark.grammar.Symbol.__eq__
_RULE_EQ: Any = lark.grammar.Rule.__eq__


def _symbol_eq(self: Any, other: Any) -> Any:
    return True if self is other else _SYMBOL_EQ(self, other)


def _rule_eq(self: Any, other: Any) -> Any:
    return True if self is other else _RULE_EQ(self, other)


def _identity_first() -> None:
    """An object equals itself under lark's value equality too: answer that without the
    attribute comparisons (idempotent; other Lark parsers in the process see the same answers)."""
    if lark.grammar.Symbol.__eq__ is not _symbol_eq:
        lark.grammar.Symbol.__eq__ = _symbol_eq  # type: ignore[method-assign]
    if lark.grammar.Rule.__eq__ is not _rule_eq:
        lark.grammar.Rule.__eq__ = _rule_eq  # type: ignore[method-assign]


def get_parser() -> FastParser:
    """The parser ``parse_source_code``/``parse`` get as ``parser=``: blark's grammar and
    options (a new instance, blark's shared one is left as it is), statement lists read by the
    exact fast parser where it can (fakes.softplc.fastparse), the rest by Earley."""
    global _PARSER
    if _PARSER is None:
        _identity_first()
        parser = bparse.new_parser()
        # The grammar's names are lark Tokens, whose __eq__ is Python code; as str they compare
        # in C. Same text and hash, so every dict and set keyed by the symbols stays valid.
        for rule in parser.rules:
            for sym in (rule.origin, *rule.expansion):
                if type(sym.name) is not str:
                    sym.name = str(sym.name)
        _PARSER = FastParser(parser)
    return _PARSER
