"""The ST mutation script counts a mutant as equivalent only from the section that lists them.

A survivor described elsewhere in docs/mutation.md ("What is left open", with its reason in
parentheses and a colon) must stay a survivor, or the score hides it.
"""

from __future__ import annotations

from pathlib import Path

from scripts.mutate_plc import EQUIVALENTS_DOC, equivalents

DOC = """# Mutation testing

What is left open:

- `FB_A:drop-stmt:0123abcd` (a statement dropped): it shows only in a corner.

### Equivalent ST mutants

- `FB_B:compare:89abcdef`: `>=` for `>`: the two agree at every reachable value.
- `FB_C:const:fedcba98`: a constant no code path reads.
- `FB_D:negate:00000000` (with a remark): not the listed form, so not counted.

## The Python packages

- `FB_E:logic:11111111`: a line of another section.
"""


def test_only_the_equivalent_section_counts(tmp_path: Path) -> None:
    doc = tmp_path / "mutation.md"
    doc.write_text(DOC)
    assert equivalents(doc) == {
        "FB_B:compare:89abcdef": "`>=` for `>`: the two agree at every reachable value.",
        "FB_C:const:fedcba98": "a constant no code path reads.",
    }


def test_a_doc_without_the_section_lists_none(tmp_path: Path) -> None:
    doc = tmp_path / "mutation.md"
    doc.write_text("# Mutation testing\n\n- `FB_B:compare:89abcdef`: a reason.\n")
    assert equivalents(doc) == {}
    assert equivalents(tmp_path / "missing.md") == {}


def test_the_project_doc_lists_its_equivalents() -> None:
    listed = equivalents(EQUIVALENTS_DOC)
    assert len(listed) >= 100
    assert all(reason.strip() for reason in listed.values())
