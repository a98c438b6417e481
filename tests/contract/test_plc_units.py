"""The cell's ST unit tests (TcUnit suites under plc/.../POUs/Tests/), one pytest case per TEST.

The project is loaded and every suite run to completion once, at collection, so that each ST test
shows up as its own case with the assertion messages on failure. The cases come from the same
``run_suites``/``cases`` as ``python -m fakes.softplc PROJECT --tcunit``; a DISABLED_ test is
reported as skipped, never as passed. A project that does not load
is a failing case (``load``), and so is a project in which no ST test ran (``no-tests``).
"""

from __future__ import annotations

from typing import Any

import pytest

from tests.conftest import PLC_PROJECT

MAX_CYCLES = 20_000  # 20 s of PLC time at 1 ms: the budget of the slowest multi-cycle test


def _outcomes() -> list[Any]:
    from fakes.softplc import tcunit

    try:
        from fakes.softplc import load_project

        rt = load_project(PLC_PROJECT)
        state = tcunit.run_suites(rt, MAX_CYCLES)
    except Exception as exc:
        failure = tcunit.Case("load", False, f"{PLC_PROJECT}: {type(exc).__name__}: {exc}")
        return [pytest.param(failure, id="load")]
    found = tcunit.cases(state, MAX_CYCLES)
    params = [pytest.param(c, id=c.id) for c in found]
    if not any(not c.id.endswith("::<suite>") for c in found):
        none = tcunit.Case(
            "no-tests",
            False,
            f"no ST test ran in {PLC_PROJECT} ({len(state.suites)} FB_TestSuite instances found; "
            "declare the suites in a PROGRAM and give each at least one TEST())",
        )
        params.append(pytest.param(none, id="no-tests"))
    return params


@pytest.mark.parametrize("case", _outcomes())
def test_st_unit(case: Any) -> None:
    if case.skipped:
        pytest.skip(f"{case.id}: {case.message}")
    if not case.passed:
        pytest.fail(f"{case.id}: {case.message}", pytrace=False)
