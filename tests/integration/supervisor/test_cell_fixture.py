"""The shared served cell is handed to each test IDLE, whatever the test before left it in.

Two tests that both start by checking IDLE and both leave the cell in FAULT (an E-stop pressed
and released: the fault stays latched until a reset): whichever runs second, in any order,
sees the fixture's reset of the first one's fault. A fault whose condition is still present
cannot be reset, and the reset says so.
"""

from __future__ import annotations

import pytest

from tests.integration.supervisor.conftest import (
    Cell,
    ServedCell,
    back_to_idle,
    status,
    wait_for_state,
)

pytestmark = pytest.mark.slow


def _leave_in_fault(cell: Cell) -> None:
    if not isinstance(cell, ServedCell):
        pytest.skip("injects an E-stop into the simulated cell")
    assert status(cell)["state"] == "IDLE"
    cell.inject("estop")
    assert wait_for_state(cell, ("FAULT",), 10)["fault"] == "ESTOP"
    cell.inject("clear-faults")  # the E-stop released: the fault stays latched
    s = status(cell)
    assert (s["state"], s["fault"]) == ("FAULT", "ESTOP")


def test_a_fault_left_by_one_test(cell: Cell) -> None:
    _leave_in_fault(cell)


def test_is_reset_before_the_next(cell: Cell) -> None:
    _leave_in_fault(cell)


def test_a_fault_whose_condition_stays_is_not_reset(cell: Cell) -> None:
    if not isinstance(cell, ServedCell):
        pytest.skip("injects an E-stop into the simulated cell")
    cell.inject("estop")
    assert wait_for_state(cell, ("FAULT",), 10)["fault"] == "ESTOP"
    with pytest.raises(AssertionError, match=r"stays in FAULT \(fault ESTOP\).*CONDITION_ACTIVE"):
        back_to_idle(cell)
    cell.inject("clear-faults")
    assert back_to_idle(cell)["state"] == "IDLE"
