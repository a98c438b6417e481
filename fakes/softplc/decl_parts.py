"""Declaration parts of FUNCTION_BLOCKs and METHODs read by the fast parser (no Earley at all).

Touches only the text and grammar it is given. Earley spends about 2 ms per declaration in a
VAR block whatever the declaration is, so masking declarations (decls.py) is not enough for a
.TcPOU's declaration part: this reads the header (``FUNCTION_BLOCK FB_X EXTENDS FB_Y
IMPLEMENTS I_Z``, ``METHOD M : BOOL``) and every VAR block itself, through DeclParser for each
declaration, and gives up (the caller then uses the masking path) on anything else.
"""

from __future__ import annotations

from typing import Any

from fakes.softplc.decls import DeclParser
from fakes.softplc.st_exprs import Sym
from fakes.softplc.st_tokens import KEYWORD, OP, WORD, GiveUp, Tok

_BLOCKS = {
    "VAR_INPUT": "input_declarations",
    "VAR_OUTPUT": "output_declarations",
    "VAR_IN_OUT": "input_output_declarations",
    "VAR": "var_declarations",
    "VAR_TEMP": "temp_var_decls",
    "VAR_INST": "var_inst_declaration",
    "VAR_STAT": "static_var_declarations",
}
_ACCESS = {"ABSTRACT", "PUBLIC", "PRIVATE", "PROTECTED", "INTERNAL", "FINAL"}


class DeclPartParser(DeclParser):
    """A FUNCTION_BLOCK or METHOD declaration part as blark hands it over (its END_xxx
    appended)."""

    def part(self, start: str) -> Any:
        if start == "function_block_type_declaration":
            tree = self.function_block()
        elif start == "function_block_method_declaration":
            tree = self.method()
        else:
            raise GiveUp(start)
        if self.i != len(self.toks):
            raise GiveUp("text after the end")
        return tree[1]

    def access(self) -> list[Sym]:
        if not self.at_keyword(*_ACCESS) and not self.at_word(*_ACCESS):
            return []
        acc: Sym | None = None
        name = self.g.helper("access_specifier", ("*",))
        while self.at_keyword(*_ACCESS) or self.at_word(*_ACCESS):
            tok = self.take("ACCESS_SPECIFIER")
            acc = self.node(name, [tok] if acc is None else [acc, tok])
        assert acc is not None
        return [self.node("access_specifier", [acc])]

    def at_word(self, *keys: str) -> bool:
        t = self.peek()
        return t is not None and t.kind == WORD and t.key in keys

    def dotted(self) -> Sym:
        t = self.peek()
        if t is None or t.kind != WORD:
            raise GiveUp("name expected")
        end = self.i + 1
        while end + 1 < len(self.toks) and self.toks[end].text == "." and self.toks[end].kind == OP:
            dot, word = self.toks[end], self.toks[end + 1]
            if dot.start != self.toks[end - 1].end or word.start != dot.end or word.kind != WORD:
                raise GiveUp("dotted name with spaces")
            end += 2
        first, last = self.toks[self.i], self.toks[end - 1]
        self.i = end
        text = self.src.text[first.start : last.end]
        return self.sym("DOTTED_IDENTIFIER", Tok(WORD, text, text.upper(), first.start, last.end))

    def name_list(self, rule: str, keyword: str) -> Sym:
        kids = [self.take(), self.dotted()]
        star: Sym | None = None
        helper = self.g.helper("extends", ("_EXTENDS", "DOTTED_IDENTIFIER", "*"))
        while self.at_op(","):
            item = [self.take(), self.dotted()]
            star = self.node(helper, item if star is None else [star, *item])
        if star is not None:
            kids.append(star)
        return self.node(rule, kids)

    def function_block(self) -> Sym:
        t = self.peek()
        if t is None or t.key not in ("FUNCTION_BLOCK", "FUNCTIONBLOCK"):
            raise GiveUp("FUNCTION_BLOCK")
        kids = [self.take("FUNCTION_BLOCK"), *self.access()]
        kids.append(self.node("derived_function_block_name", [self.take("IDENTIFIER")]))
        if self.at_keyword("EXTENDS"):
            kids.append(self.name_list("extends", "EXTENDS"))
        if self.at_keyword("IMPLEMENTS"):
            kids.append(self.name_list("implements", "IMPLEMENTS"))
        blocks = self.blocks("function_block_type_declaration", "fb_var_declaration",
                             ("FUNCTION_BLOCK", "derived_function_block_name", "*",
                              "END_FUNCTION_BLOCK"))  # fmt: skip
        kids += blocks
        t = self.peek()
        if t is None or t.key not in ("END_FUNCTION_BLOCK", "END_FUNCTIONBLOCK"):
            raise GiveUp("END_FUNCTION_BLOCK")
        kids.append(self.take("END_FUNCTION_BLOCK"))
        return self.node("function_block_type_declaration", kids)

    def method(self) -> Sym:
        kids = [self.expect(KEYWORD, "METHOD"), *self.access(), self.dotted()]
        if self.at_op(":"):
            kids.append(self.take())
            t = self.peek()
            if t is None or t.key in ("STRING", "WSTRING", "ARRAY", "POINTER", "REFERENCE"):
                raise GiveUp("return type")
            spec = self.node("simple_spec_init", [self.simple_spec()])
            located = self.node("_located_var_spec_init", [spec])
            kids.append(self.node("method_return_type", [located]))
        if self.at_op(";"):
            raise GiveUp("; after the header")
        kids += self.blocks("function_block_method_declaration", "method_var_declaration",
                            ("_METHOD", "DOTTED_IDENTIFIER", "*", "_END_METHOD"))  # fmt: skip
        kids.append(self.expect(KEYWORD, "END_METHOD"))
        return self.node("function_block_method_declaration", kids)

    def blocks(self, owner: str, item_rule: str, pattern: tuple[str, ...]) -> list[Sym]:
        helper = self.g.helper(owner, pattern)
        acc: Sym | None = None
        while True:
            t = self.peek()
            if t is None or t.kind != KEYWORD or t.key not in _BLOCKS:
                break
            block = self.var_block(t.key)
            if item_rule == "method_var_declaration":
                block = self.node("fb_var_declaration", [block])
            item = self.node(item_rule, [block])
            acc = self.node(helper, [item] if acc is None else [acc, item])
        return [] if acc is None else [acc]

    def var_block(self, key: str) -> Sym:
        rule = _BLOCKS[key]
        kids = [self.take()]
        if self.at_keyword("PERSISTENT"):
            raise GiveUp("PERSISTENT")  # also blark's PERSISTENT terminal
        if self.at_word("CONSTANT", "RETAIN", "NON_RETAIN") and rule != "temp_var_decls":
            helper = self.g.helper("variable_attributes", ("*",))
            acc: Sym | None = None
            while self.at_word("CONSTANT", "RETAIN", "NON_RETAIN"):
                tok = self.take("VAR_ATTRIB")
                acc = self.node(helper, [tok] if acc is None else [acc, tok])
            assert acc is not None
            kids.append(self.node("variable_attributes", [acc]))
        if self.at_op(";"):
            raise GiveUp("; after the block keyword")
        body_rule = "_var_input_body" if rule == "input_declarations" else "var_body"
        star_name = self.g.helper(body_rule, ("*",))
        acc = None
        while not self.at_keyword("END_VAR"):
            decl = self.node("var_init_decl", [self.declaration()])
            if body_rule == "_var_input_body":
                decl = self.node("_var_input_body_item", [decl])
            item = [decl, self.semis()]
            acc = self.node(star_name, item if acc is None else [acc, *item])
        kids.append(self.node(body_rule, [] if acc is None else [acc]))
        kids.append(self.take())  # END_VAR
        if self.at_op(";"):
            raise GiveUp("; after END_VAR")
        return self.node(rule, kids)

    def semis(self) -> Sym:
        semi = self.expect(OP, ";")
        if self.at_op(";"):
            raise GiveUp("a run of ;")
        return self.node(self.SEMIS, [semi])
