"""TcUnit harness logic, driven by a stand-in runtime whose suite bodies call the library."""

from __future__ import annotations

from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

import pytest

from fakes.softplc.model import GlobalList, PouKind, PouType, ProgramModel, VarDecl
from fakes.softplc.tcunit import cases, find_suites, make_library, run_suites, state_of
from tests.unit.softplc.image_models import E, arr, fb

LIB = make_library()


def call(name: str, rt: Any, *args: Any) -> Any:
    impl = LIB.impl_for(name)
    assert impl is not None, name
    return impl(rt, *args)


class Suite:
    """A suite instance whose body is a Python function of (runtime, self, cycle)."""

    def __init__(self, rt: FakeRuntime, body: Callable[[Any, Any, int], None]) -> None:
        self.rt, self.body, self.calls = rt, body, 0

    def _body(self) -> None:
        self.calls += 1
        self.body(self.rt, self, self.rt.cycle_count)


class FakeRuntime:
    def __init__(self, model: ProgramModel, instances: dict[str, Any]) -> None:
        self.model, self.instances = model, instances
        self.cycle_count = 0
        self.task_body: Callable[[], None] | None = None
        self._lib_state: dict[str, dict[str, Any]] = {}

    def library_state(self, name: str) -> dict[str, Any]:
        return self._lib_state.setdefault(name, {})

    def run(self, cycles: int = 1) -> None:
        for _ in range(cycles):
            self.cycle_count += 1
            if self.task_body is not None:
                self.task_body()


def setup(bodies: dict[str, Callable[[Any, Any, int], None]]) -> FakeRuntime:
    suite_types = {
        n: PouType(f"FB_{n}", PouKind.FUNCTION_BLOCK, [], extends="TcUnit.FB_TestSuite")
        for n in bodies
    }
    decls = [VarDecl(f"fb{n}", t) for n, t in suite_types.items()]
    prg = PouType("PRG_TEST", PouKind.PROGRAM, decls)
    model = ProgramModel("T", dict(suite_types), [], [prg], [])
    rt = FakeRuntime(model, {})
    suites = {f"fb{n}": Suite(rt, b) for n, b in bodies.items()}
    rt.instances["PRG_TEST"] = SimpleNamespace(**suites)
    return rt


def assert_lreal(rt: Any, inst: Any, exp: float, act: float, delta: float, msg: str) -> None:
    call("FB_TestSuite.AssertEquals_LREAL", rt, inst, exp, act, delta, msg)


def by_id(rt: Any, max_cycles: int = 100) -> dict[str, Any]:
    st = run_suites(rt, max_cycles)
    return {c.id: c for c in cases(st, max_cycles)}


def test_passing_and_failing_assertions_are_reported_per_test() -> None:
    def body(rt: Any, me: Any, cycle: int) -> None:
        call("TEST", rt, "Passes")
        assert_lreal(rt, me, 1.0, 1.0 + 1e-12, 1e-9, "close enough")
        call("FB_TestSuite.AssertEquals_DINT", rt, me, 5, 5, "same")
        call("FB_TestSuite.AssertTrue", rt, me, True, "true")
        call("TEST_FINISHED", rt)
        call("TEST", rt, "Fails")
        assert_lreal(rt, me, 2.0, 2.5, 0.1, "fOut after one step")
        call("FB_TestSuite.AssertEquals_STRING", rt, me, "abc", "abd", "name")
        call("TEST_FINISHED", rt)

    got = by_id(setup({"Calc": body}))
    assert set(got) == {"PRG_TEST.fbCalc::Passes", "PRG_TEST.fbCalc::Fails"}
    assert got["PRG_TEST.fbCalc::Passes"].passed
    fail = got["PRG_TEST.fbCalc::Fails"]
    assert not fail.passed
    assert "EXP: 2.0, ACT: 2.5, DELTA: 0.1, MSG: fOut after one step" in fail.message
    assert "EXP: 'abc', ACT: 'abd', MSG: name" in fail.message


def test_a_multi_cycle_test_ends_at_test_finished_and_later_asserts_are_ignored() -> None:
    def body(rt: Any, me: Any, cycle: int) -> None:
        call("TEST", rt, "Slow")
        call("FB_TestSuite.AssertFalse", rt, me, cycle > 3, "after finishing this would fail")
        if cycle == 3:
            call("TEST_FINISHED", rt)

    rt = setup({"Slow": body})
    st = run_suites(rt, 100)
    test = st.suites[0][0].tests["Slow"]
    assert test.passed and test.asserts == 3 and test.cycles == 3
    assert st.cycles == 3  # the harness stops once every test finished


def test_a_test_that_never_finishes_fails_with_the_budget() -> None:
    def body(rt: Any, me: Any, cycle: int) -> None:
        call("TEST", rt, "Forever")

    got = by_id(setup({"Hang": body}), max_cycles=7)
    assert got["PRG_TEST.fbHang::Forever"].message == (
        "did not call TEST_FINISHED() within 7 cycles"
    )


def test_run_called_by_a_task_is_not_doubled_by_the_harness() -> None:
    def body(rt: Any, me: Any, cycle: int) -> None:
        call("TEST", rt, "Once")
        if cycle == 2:
            call("TEST_FINISHED", rt)

    rt = setup({"A": body})
    rt.task_body = lambda: call("RUN", rt)
    run_suites(rt, 10)
    assert rt.instances["PRG_TEST"].fbA.calls == 2


def test_a_run_time_error_stops_the_suite_and_fails_its_tests() -> None:
    def body(rt: Any, me: Any, cycle: int) -> None:
        call("TEST", rt, "Boom")
        if cycle == 2:
            raise ZeroDivisionError("integer division by zero")

    got = by_id(setup({"Err": body}))
    assert "ZeroDivisionError" in got["PRG_TEST.fbErr::<suite>"].message
    assert "run-time error" in got["PRG_TEST.fbErr::Boom"].message


def test_misuse_is_reported_on_the_suite() -> None:
    def no_test(rt: Any, me: Any, cycle: int) -> None:
        call("FB_TestSuite.AssertTrue", rt, me, False, "orphan")

    got = by_id(setup({"Orphan": no_test}), max_cycles=3)
    message = got["PRG_TEST.fbOrphan::<suite>"].message
    assert "assertion outside TEST()" in message and "the suite ran no TEST()" in message


def test_test_ordered_waits_for_the_earlier_tests() -> None:
    seen: list[tuple[int, bool]] = []

    def body(rt: Any, me: Any, cycle: int) -> None:
        if call("TEST_ORDERED", rt, "First") and cycle == 2:
            call("TEST_FINISHED", rt)
        second = call("TEST_ORDERED", rt, "Second")
        seen.append((cycle, second))
        if second:
            call("TEST_FINISHED", rt)

    assert all(c.passed for c in by_id(setup({"Ord": body})).values())
    assert seen == [(1, False), (2, True)]


def test_tcunit_functions_outside_a_suite_raise() -> None:
    rt = setup({})
    state_of(rt)
    with pytest.raises(Exception, match="outside a test suite"):
        call("TEST", rt, "x")


def test_suites_are_found_in_arrays_nested_fbs_and_gvls() -> None:
    suite = PouType("FB_S", PouKind.FUNCTION_BLOCK, [], extends="FB_Base")
    base = PouType("FB_Base", PouKind.FUNCTION_BLOCK, [], extends="FB_TestSuite")
    holder = fb("FB_Holder", VarDecl("fbInner", suite), VarDecl("n", E["INT"]))
    gvl = GlobalList("GVL_T", [VarDecl("aSuites", arr(suite, 1, 2))])
    prg = PouType("PRG", PouKind.PROGRAM, [VarDecl("fbHolder", holder)])
    types = {"FB_S": suite, "FB_Base": base, "FB_Holder": holder}
    model = ProgramModel("T", types, [gvl], [prg], [])  # type: ignore[arg-type]
    a, b, c = object(), object(), object()
    inst = {
        "GVL_T": SimpleNamespace(aSuites=[a, b]),
        "PRG": SimpleNamespace(fbHolder=SimpleNamespace(fbInner=c, n=0)),
    }
    found = find_suites(model, inst)
    assert [(p, o) for p, _, o in found] == [
        ("GVL_T.aSuites[0]", a), ("GVL_T.aSuites[1]", b), ("PRG.fbHolder.fbInner", c),
    ]  # fmt: skip


def test_duplicate_test_names_in_one_cycle_are_reported() -> None:
    def body(rt: Any, me: Any, cycle: int) -> None:
        call("TEST", rt, "Same")
        call("TEST_FINISHED", rt)
        call("TEST", rt, "Same")
        call("TEST_FINISHED", rt)

    got = by_id(setup({"Dup": body}))
    assert "declared twice" in got["PRG_TEST.fbDup::<suite>"].message


class Slotted:
    __slots__ = ("a", "b")

    def __init__(self, a: Any, b: Any) -> None:
        self.a, self.b = a, b


def test_generic_assert_equals_compares_structs_member_by_member() -> None:
    def body(rt: Any, me: Any, cycle: int) -> None:
        call("TEST", rt, "Equal")
        same = Slotted(1, [2.0, 3.0])
        call("FB_TestSuite.AssertEquals", rt, me, same, Slotted(1, [2.0, 3.0]), "")
        call("TEST_FINISHED", rt)
        call("TEST", rt, "Differ")
        call("FB_TestSuite.AssertEquals", rt, me, Slotted(1, [2.0]), Slotted(1, [2.5]), "deep")
        call("TEST_FINISHED", rt)

    got = by_id(setup({"Any": body}))
    assert got["PRG_TEST.fbAny::Equal"].passed
    assert not got["PRG_TEST.fbAny::Differ"].passed


def test_run_calls_a_suite_only_until_its_tests_have_finished() -> None:
    """As TcUnit's runner: a test task that keeps calling RUN() runs the finished suites no more."""

    def quick(rt: Any, me: Any, cycle: int) -> None:
        call("TEST", rt, "Quick")
        call("TEST_FINISHED", rt)

    def slow(rt: Any, me: Any, cycle: int) -> None:
        call("TEST", rt, "Slow")
        if cycle == 3:
            call("TEST_FINISHED", rt)

    rt = setup({"Quick": quick, "Slow": slow})
    rt.task_body = lambda: call("RUN", rt)
    rt.run(10)
    prg = rt.instances["PRG_TEST"]
    assert (prg.fbQuick.calls, prg.fbSlow.calls) == (1, 3)
    assert state_of(rt).all_finished()
