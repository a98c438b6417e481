"""The fast statement parser (fakes.softplc.fastparse) builds exactly the trees of blark's
Earley parser: every implementation section of plc/ compared node by node, token by token,
position by position (Earley's trees are kept in the parse cache directory by content, so only
a changed section costs Earley's seconds), plus the constructs it must leave to Earley."""

from __future__ import annotations

import hashlib
import pickle
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import blark
import blark.parse as bparse
import lark
import pytest
from blark import util
from blark.input import load_file_by_name

import fakes.softplc.project as project
from fakes.softplc.fastparse import FastParser
from fakes.softplc.parser import get_parser
from tests.unit.softplc.stproj import Pou, write_project

REPO = Path(__file__).resolve().parents[3]
PLC = sorted(
    p.relative_to(REPO).as_posix()
    for p in (REPO / "plc").rglob("*")
    if p.suffix.lower() in (".tcpou", ".tcgvl", ".tcdut", ".tcio")
)


def shape(node: Any) -> Any:
    """A tree as nested tuples: rule names, every meta attribute, token types, texts and
    positions (lark's own == compares tokens by text only)."""
    if isinstance(node, lark.Token):
        return ("token", node.type, str(node), node.start_pos, node.line, node.column,
                node.end_line, node.end_column, node.end_pos)  # fmt: skip
    if isinstance(node, lark.Tree):
        meta = tuple(sorted(vars(node.meta).items()))
        return (str(node.data), meta, tuple(shape(c) for c in node.children))
    return node


def _earley(text: str, start: str) -> Any:
    """Blark's own tree of ``text`` (kept on disk by content next to the parse cache)."""
    key = hashlib.sha256(
        "\0".join([blark.__version__, lark.__version__, start, text]).encode()
    ).hexdigest()
    cache = project._disk_cache_dir()
    path = cache / "earley-trees" / f"{key}.pickle" if cache is not None else None
    if path is not None and path.is_file():
        return pickle.loads(path.read_bytes())
    tree = shape(get_parser().earley.parse(text, start=start))
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(pickle.dumps(tree))
    return tree


def _sections(path: Path) -> Iterator[tuple[str, str, str]]:
    """(identifier, start rule, text as blark hands it to the parser) of every section."""
    for item in load_file_by_name(path):
        for part in getattr(item, "parts", [item]):
            code, line_map = part.get_code_and_line_map()
            for pre in project._PREPROCESSORS:
                code = pre(code)
            text = util.find_and_clean_comments(code, line_map=line_map)[1]
            yield part.identifier, part.grammar_rule, text


WHOLE = ("statement_list", "function_block_type_declaration", "function_block_method_declaration")


@pytest.mark.parametrize("rel", PLC)
def test_every_section_of_plc_is_read_fast_and_exactly(rel: str) -> None:
    fast = get_parser()
    for ident, start, text in _sections(REPO / rel):
        if start in WHOLE:  # read without Earley (the cold-load figures depend on it)
            whole = fast.try_fast(text, start) or fast.declaration_part(text, start)
            assert whole is not None, f"{ident}: left to Earley"
        assert shape(fast.parse(text, start=start)) == _earley(text, start), ident


BODY = """TEST('x'); s := 'it$'s $N'; b := TRUE OR_ELSE FALSE AND_THEN NOT b XOR c;
x := -1 + +2 * (3 - a) / 4 MOD 5 - -x; r := 1.5E-3 + 2E6 - LREAL#1.0 * REAL#2E3;
n := 16#FF_FF + 2#1010 + 8#17 + 10#9 + INT#5 + DINT#16#7FFF + 1_000;
t := T#1s500ms + TIME#-2h_30m + t#1.5S + T#5MS + TIME#1d2h3m4s5ms;
p^ := a[i, j + 1]^; q := a.b^; m.n.o := fb.out; aX[1].f := 3;
fb(IN := a <> b, PT := T#1S, Q => bDone, NOT ET => bX, X := , Y => , E);
f(); g := F_Max(a >= b, c <= d, e < f, g > h, i = j);
IF a THEN ELSIF b THEN x := 1; ELSIF c THEN ELSE END_IF

IF a THEN x := 2; END_IF;

CASE n OF
    0: ;
    1, 2..3, -4: x := 1; y := 2;
    cA, E_S.A, E_S#B: IF a THEN RETURN; END_IF
    cA..cB, E_S.C..E_S.D, -5..-1:
ELSE
    EXIT;
END_CASE;

FOR i := 1 TO 10 BY 2 DO CONTINUE; END_FOR
FOR st.i := F(1) TO n DO x := i; END_FOR;
WHILE x < 10 DO x := x + 1; END_WHILE
REPEAT x := x - 1; UNTIL x <= 0 END_REPEAT;

; x := 1; // a comment
{attribute 'x'} y := 1;
(* a block
   comment *) y := 2;
"""


def test_the_constructs_it_reads_give_earleys_trees() -> None:
    fast = get_parser()
    for part in BODY.split("\n\n"):
        tree = fast.try_fast(part, "statement_list")
        assert tree is not None
        assert shape(tree) == shape(fast.earley.parse(part, start="statement_list"))


@pytest.mark.parametrize(
    "text",
    [
        "a := 1;;",  # Earley shares runs of ; between statements in no fixed way
        "IF a THEN x := 1; END_IF;;",
        "lbl: x := 1; JMP lbl;",
        "x S= y; x R= y;",
        "p REF= q;",
        "{attribute 'x'}; x := 1;",  # a pragma's ;s are its own
        "x := %IX0.0;",
        's := "wide";',
        "d := D#2024-01-01; t := TOD#12:00;",
        "CASE b OF TRUE: x := 1; END_CASE",
        "x := f(1).y;",
        "x := f(1,);",
        "x := a := b;",
        "q := a^.b^; x := a[1]^.c;",  # Earley puts the ^ on either side of the . by context
        "x := 1 (* unterminated",
        "x := aä;",  # not ST: Earley's syntax error
        "x := a\xa0+ b;",
        "CASE x OF 16#10: a := 1; END_CASE",
    ],
)
def test_what_it_is_not_sure_of_goes_to_earley(text: str) -> None:
    fast = get_parser()
    assert fast.try_fast(text, "statement_list") is None
    try:
        want = shape(fast.earley.parse(text, start="statement_list"))
    except lark.LarkError as exc:
        with pytest.raises(type(exc)):
            fast.parse(text, start="statement_list")
        return
    assert shape(fast.parse(text, start="statement_list")) == want


DECLS = """FUNCTION_BLOCK PUBLIC FB_A EXTENDS Lib.FB_Base IMPLEMENTS I_A, I_B
VAR_INPUT
    a, b : INT;
    fK : LREAL := 1.5E3;                // a comment
    aX : ARRAY[1..3, 0..cN - 1] OF ST_P;
END_VAR
VAR_OUTPUT
    s : STRING(80) := 'x';
    w : WSTRING;
    {attribute 'hide'}
    h : INT;
    aA : ARRAY[1..2] OF ARRAY[1..2] OF BOOL;
END_VAR
VAR CONSTANT
    cN : UDINT := 16#10;
END_VAR
VAR_TEMP
    t : TIME := T#1S;
END_VAR
VAR_INST
END_VAR
END_FUNCTION_BLOCK"""
METHOD = """METHOD PRIVATE M_X : E_Reason
VAR_IN_OUT
    st : ST_X;
END_VAR
VAR_STAT RETAIN
    n : DINT := -1;
END_VAR
END_METHOD"""


@pytest.mark.parametrize(
    ("text", "start"),
    [(DECLS, "function_block_type_declaration"), (METHOD, "function_block_method_declaration")],
)
def test_declaration_parts_are_read_whole(text: str, start: str) -> None:
    fast = get_parser()
    tree = fast.declaration_part(text, start)
    assert tree is not None
    assert shape(tree) == shape(fast.earley.parse(text, start=start))


@pytest.mark.parametrize(
    "decl",
    ["p : POINTER TO INT;", "st : ST_X := (a := 1);", "a : ARRAY[1..2] OF INT := [1, 2];",
     "x AT %I* : BOOL;", "e : BOOL R_EDGE;", "f : Lib.T;"],
)  # fmt: skip
def test_other_declarations_are_masked_or_left_to_earley(decl: str) -> None:
    text = f"FUNCTION_BLOCK FB\nVAR_INPUT\n    a : INT;\n    {decl}\nEND_VAR\nEND_FUNCTION_BLOCK"
    fast = get_parser()
    start = "function_block_type_declaration"
    assert fast.declaration_part(text, start) is None
    assert shape(fast.parse(text, start=start)) == shape(fast.earley.parse(text, start=start))


def test_other_start_rules_are_earleys() -> None:
    fast = get_parser()
    text = "FUNCTION F : INT\nVAR_INPUT\n    a : INT;\nEND_VAR\nF := a;\nEND_FUNCTION\n"
    assert fast.try_fast(text, "function_declaration") is None
    assert isinstance(fast, FastParser)
    got = bparse.parse_source_code(text, parser=fast)
    assert shape(got.tree) == shape(bparse.parse_source_code(text).tree)


@pytest.mark.parametrize(
    ("impl", "line"),
    [("n := 1;\nn := (n + ;\n", 2), ("n := 1;\n\nIF n > 0 THEN\n    n := 2;\n", 4)],
)
def test_a_syntax_error_still_names_its_file_and_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, impl: str, line: int
) -> None:
    monkeypatch.setenv("SOFTPLC_CACHE_DIR", "off")
    proj = write_project(tmp_path / "p", Pou("PROGRAM MAIN\nVAR\n    n : INT;\nEND_VAR", impl))
    (path,) = sorted(proj.parent.rglob("MAIN.TcPOU"))
    lines = path.read_text().splitlines()
    first = next(i for i, t in enumerate(lines, 1) if t.endswith("n := 1;"))  # body line 1
    with pytest.raises(project.PlcLoadError) as err:
        project._parse_object_file(path)
    loc = err.value.location
    assert loc is not None and (loc.file, loc.line) == ("MAIN.TcPOU", first + line - 1)
    monkeypatch.setattr(FastParser, "try_fast", lambda *a: None)  # Earley alone: the same
    with pytest.raises(project.PlcLoadError) as plain:
        project._parse_object_file(path)
    assert str(plain.value) == str(err.value)


LIB_DIR = REPO / "fakes" / "softplc" / "lib"
LIB_TEXT = """FUNCTION F_A : INT
VAR_INPUT
    a : INT;
END_VAR
F_A := a * 2;
IF a > 0 THEN F_A := 1; END_IF
END_FUNCTION

FUNCTION_BLOCK FB_B
VAR_INPUT
    n : INT;
END_VAR
VAR
    lbl : INT;
END_VAR;
n := n + 1;
END_FUNCTION_BLOCK

METHOD M_C : BOOL
VAR_INPUT
    x : INT;
END_VAR
lbl: M_C := x > 0; JMP lbl;
END_METHOD

FUNCTION F_D : INT
VAR_INPUT
    a : INT;
END_VAR
    F_D := a; END_FUNCTION
"""


@pytest.mark.parametrize("name", sorted(p.name for p in LIB_DIR.glob("*.st")))
def test_library_texts_get_earleys_trees_with_their_bodies_read_fast(name: str) -> None:
    text = util.find_and_clean_comments((LIB_DIR / name).read_text(encoding="utf-8-sig"))[1]
    tree = get_parser().parse(text, start="iec_source")
    assert shape(tree) == _earley(text, "iec_source")


def test_only_bodies_with_certain_limits_are_cut_out() -> None:
    from fakes.softplc.bodies import body_spans

    spans = [LIB_TEXT[lo:hi].strip() for lo, hi in body_spans(LIB_TEXT)]
    # FB_B's END_VAR; and F_D's END_FUNCTION after code on its line are left to Earley
    assert spans == ["F_A := a * 2;\nIF a > 0 THEN F_A := 1; END_IF", "lbl: M_C := x > 0; JMP lbl;"]
    fast = get_parser()
    assert shape(fast.parse(LIB_TEXT, start="iec_source")) == shape(
        fast.earley.parse(LIB_TEXT, start="iec_source")
    )


def test_a_syntax_error_in_a_library_body_names_its_line() -> None:
    text = LIB_TEXT.replace("F_A := 1; END_IF", "F_A := 1;")  # END_IF missing on line 6
    res = bparse.parse_source_code(text, fn="lib.st", parser=get_parser())
    plain = bparse.parse_source_code(text, fn="lib.st")
    assert res.exception is not None and plain.exception is not None
    assert str(res.exception) == str(plain.exception)
    assert getattr(res.exception, "line", None) == getattr(plain.exception, "line", None)


def test_a_syntax_error_next_to_masked_declarations_is_earleys() -> None:
    text = DECLS.replace("    t : TIME := T#1S;", "    t : TIME := ;")  # no initial value
    start = "function_block_type_declaration"
    fast = get_parser()
    with pytest.raises(lark.LarkError) as ours:
        fast.parse(text, start=start)
    with pytest.raises(lark.LarkError) as theirs:
        fast.earley.parse(text, start=start)
    assert str(ours.value) == str(theirs.value)
