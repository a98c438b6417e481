"""The TcUnit runner: run every suite of a loaded project, print a summary, write JUnit XML.

``python -m fakes.softplc PROJECT.plcproj --tcunit [--junit FILE] [--max-cycles N]`` lands here.
The XML follows TcUnit's own xUnit publisher (what TcUnit-Runner hands to CI): one ``testsuite``
per FB_TestSuite instance, one ``testcase`` per TEST with ``status`` PASS/FAIL/SKIP, a
``failure`` element carrying the assertion message, and a ``skipped`` element for DISABLED_
tests. The pytest contract suite (tests/contract/test_plc_units.py) goes through the same
``run_suites`` and ``cases``. Touches only the file named by ``--junit``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fakes.softplc.tcunit import SUITE_CASE, Case, TcUnitState, cases, run_suites


@dataclass(frozen=True)
class Totals:
    tests: int
    passed: int
    failed: int
    skipped: int
    suite_errors: int  # suites with a misuse or run-time error, or that ran no TEST()

    @property
    def ok(self) -> bool:
        return self.failed == 0 and self.suite_errors == 0 and self.tests > 0


def _is_suite_case(c: Case) -> bool:
    return c.id.endswith(SUITE_CASE)


def totals(found: list[Case]) -> Totals:
    tests = [c for c in found if not _is_suite_case(c)]
    skipped = sum(1 for c in tests if c.skipped)
    passed = sum(1 for c in tests if c.passed)
    return Totals(len(tests), passed, len(tests) - passed - skipped, skipped,
                  sum(1 for c in found if _is_suite_case(c)))  # fmt: skip


def report_lines(st: TcUnitState, found: list[Case]) -> list[str]:
    """The failures with their messages, then ``tests: N, passed: P, failed: F, skipped: S``."""
    lines: list[str] = []
    for c in found:
        if c.passed or c.skipped:
            continue
        lines.append(f"{'SUITE ERROR' if _is_suite_case(c) else 'FAILED'} {c.id}")
        lines.extend(f"    {line}" for line in c.message.splitlines())
    t = totals(found)
    lines.append(
        f"tests: {t.tests}, passed: {t.passed}, failed: {t.failed}, skipped: {t.skipped}"
        f" ({len(st.suites)} suites, {st.cycles} cycles)"
    )
    if t.suite_errors:
        lines.append(f"suites with errors: {t.suite_errors}")
    return lines


def junit_xml(st: TcUnitState, found: list[Case]) -> str:
    t = totals(found)
    root = ET.Element(
        "testsuites",
        {"disabled": str(t.skipped), "failures": str(t.failed), "tests": str(t.tests), "time": "0"},
    )
    for ident, (suite, _) in enumerate(st.suites):
        prefix = f"{suite.path}::"
        mine = [c for c in found if c.id.startswith(prefix)]
        tests = [c for c in mine if not _is_suite_case(c)]
        el = ET.SubElement(
            root,
            "testsuite",
            {
                "id": str(ident),
                "name": suite.path,
                "tests": str(len(tests)),
                "failures": str(sum(1 for c in tests if not c.passed and not c.skipped)),
                "skipped": str(sum(1 for c in tests if c.skipped)),
                "time": "0",
            },
        )
        for c in mine:
            if _is_suite_case(c):
                ET.SubElement(el, "system-err").text = c.message
                continue
            status = "SKIP" if c.skipped else ("PASS" if c.passed else "FAIL")
            case = ET.SubElement(
                el,
                "testcase",
                {"name": c.id[len(prefix) :], "classname": suite.path, "time": "0",
                 "status": status},
            )  # fmt: skip
            if c.skipped:
                ET.SubElement(case, "skipped", {"message": "disabled (DISABLED_ prefix)"})
            elif not c.passed:
                ET.SubElement(case, "failure", {"message": c.message, "type": "FAIL"})
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def run_and_report(rt: Any, max_cycles: int, junit: Path | None) -> tuple[Totals, list[str]]:
    """Run the suites of ``rt``; write ``junit`` if given; the totals and the report lines."""
    st = run_suites(rt, max_cycles)
    found = cases(st, max_cycles)
    if junit is not None:
        junit.write_text(junit_xml(st, found), encoding="utf-8")
    return totals(found), report_lines(st, found)
