"""The TcUnit runner: run every suite of a loaded project, print a summary, write JUnit XML.

``python -m fakes.softplc PROJECT.plcproj --tcunit [--junit FILE] [--max-cycles N]`` lands here.
The XML follows TcUnit's own xUnit publisher (what TcUnit-Runner hands to CI): one ``testsuite``
per FB_TestSuite instance, one ``testcase`` per TEST with ``status`` PASS/FAIL/SKIP, a
``failure`` element carrying the assertion message, and a ``skipped`` element for DISABLED_
tests. Touches only the file named by ``--junit``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fakes.softplc.tcunit import TcUnitState, TestResult, run_suites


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


def _unfinished_message(suite_broken: bool, errors: list[str], max_cycles: int) -> str:
    if suite_broken:
        return "the suite stopped with a run-time error: " + "; ".join(errors)
    return f"did not call TEST_FINISHED() within {max_cycles} cycles"


def test_failure(test: TestResult, suite: Any, max_cycles: int) -> str | None:
    """Why ``test`` failed (its assertion messages, or why it never finished), else None."""
    if test.skipped or test.passed:
        return None
    if test.failures:
        return "\n".join(test.failures)
    return _unfinished_message(suite.broken, suite.errors, max_cycles)


def suite_problems(suite: Any) -> list[str]:
    problems = list(suite.errors)
    if not suite.tests and not suite.broken:
        problems.append("the suite ran no TEST()")
    return problems


def totals(st: TcUnitState) -> Totals:
    tests = [t for s, _ in st.suites for t in s.tests.values()]
    skipped = sum(1 for t in tests if t.skipped)
    passed = sum(1 for t in tests if t.passed)
    return Totals(
        tests=len(tests),
        passed=passed,
        failed=len(tests) - passed - skipped,
        skipped=skipped,
        suite_errors=sum(1 for s, _ in st.suites if suite_problems(s)),
    )


def report_lines(st: TcUnitState, max_cycles: int) -> list[str]:
    """The failures with their messages, then ``tests: N, passed: P, failed: F, skipped: S``."""
    lines: list[str] = []
    for suite, _ in st.suites:
        for problem in suite_problems(suite):
            lines.append(f"SUITE ERROR {suite.path}: {problem}")
        for test in suite.tests.values():
            why = test_failure(test, suite, max_cycles)
            if why is not None:
                lines.append(f"FAILED {suite.path}::{test.name}")
                lines.extend(f"    {line}" for line in why.splitlines())
    t = totals(st)
    lines.append(
        f"tests: {t.tests}, passed: {t.passed}, failed: {t.failed}, skipped: {t.skipped}"
        f" ({len(st.suites)} suites, {st.cycles} cycles)"
    )
    if t.suite_errors:
        lines.append(f"suites with errors: {t.suite_errors}")
    return lines


def junit_xml(st: TcUnitState, max_cycles: int) -> str:
    t = totals(st)
    root = ET.Element(
        "testsuites",
        {"disabled": str(t.skipped), "failures": str(t.failed), "tests": str(t.tests), "time": "0"},
    )
    for ident, (suite, _) in enumerate(st.suites):
        tests = list(suite.tests.values())
        failed = [x for x in tests if test_failure(x, suite, max_cycles) is not None]
        el = ET.SubElement(
            root,
            "testsuite",
            {
                "id": str(ident),
                "name": suite.path,
                "tests": str(len(tests)),
                "failures": str(len(failed)),
                "skipped": str(sum(1 for x in tests if x.skipped)),
                "time": "0",
            },
        )
        problems = suite_problems(suite)
        if problems:
            ET.SubElement(el, "system-err").text = "\n".join(problems)
        for test in tests:
            why = test_failure(test, suite, max_cycles)
            status = "SKIP" if test.skipped else ("FAIL" if why is not None else "PASS")
            case = ET.SubElement(
                el,
                "testcase",
                {"name": test.name, "classname": suite.path, "time": "0", "status": status},
            )
            if test.skipped:
                ET.SubElement(case, "skipped", {"message": "disabled (DISABLED_ prefix)"})
            elif why is not None:
                kind = "FAIL" if test.failures else "UNFINISHED"
                ET.SubElement(case, "failure", {"message": why, "type": kind})
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def run_and_report(rt: Any, max_cycles: int, junit: Path | None) -> tuple[Totals, list[str]]:
    """Run the suites of ``rt``; write ``junit`` if given; the totals and the report lines."""
    st = run_suites(rt, max_cycles)
    if junit is not None:
        junit.write_text(junit_xml(st, max_cycles), encoding="utf-8")
    return totals(st), report_lines(st, max_cycles)
