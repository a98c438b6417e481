"""TcUnit-compatible unit tests in Structured Text: the library's Python side and a harness.

The ST side (``lib/tcunit.st``) declares TcUnit's names: FB_TestSuite with its Assert methods,
TEST, TEST_ORDERED, TEST_FINISHED, TEST_FINISHED_NAMED, IS_TEST_FINISHED, RUN and
RUN_IN_SEQUENCE. A project references it as TcUnit (``<PlaceholderReference Include="TcUnit">``),
exactly as it references the real library on TwinCAT, so the same suites run on both.

Semantics kept from TcUnit: ``RUN()`` calls the body of every FB_TestSuite instance whose tests
have not all finished, once per cycle; ``TEST('name')`` makes that test current (declaring it on
first use); assertions count and record failures of the current test until ``TEST_FINISHED()``;
after that the test's assertions are ignored, so a test may span many cycles. The harness
(``run_suites``) drives a loaded runtime cycle by cycle until every test has finished or a cycle
budget runs out, and reports each test.
If no task calls ``TcUnit.RUN()`` the harness does it after each cycle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fakes.softplc.library import Library, register_library
from fakes.softplc.model import ArrayType, PouKind, PouType, ProgramModel, VarSection

LIBRARY_NAME = "TcUnit"
ST_SOURCE = Path(__file__).parent / "lib" / "tcunit.st"
SUITE_BASE = "FB_TESTSUITE"
DISABLED_PREFIX = "DISABLED_"
SUITE_CASE = "::<suite>"  # the id suffix of a suite-level problem
_STATE_KEY = "tcunit"

_FLOAT_TYPES = ("LREAL", "REAL")
_EXACT_TYPES = (
    "DINT", "INT", "SINT", "LINT", "UDINT", "UINT", "USINT", "ULINT",
    "BYTE", "WORD", "DWORD", "LWORD", "BOOL", "TIME", "LTIME", "STRING",
)  # fmt: skip


@dataclass
class TestResult:
    suite: str  # instance path of the suite, e.g. "PRG_TEST.fbPid_Test"
    name: str
    finished: bool = False
    asserts: int = 0
    failures: list[str] = field(default_factory=list)
    cycles: int = 0  # cycles in which TEST() ran while the test was unfinished
    skipped: bool = False  # named DISABLED_...: TcUnit neither runs its asserts nor waits for it

    @property
    def passed(self) -> bool:
        return self.finished and not self.failures and not self.skipped


@dataclass
class SuiteResult:
    path: str
    type_name: str
    tests: dict[str, TestResult] = field(default_factory=dict)  # by name, in order of first TEST
    errors: list[str] = field(default_factory=list)  # misuse or a run-time error in the suite
    broken: bool = False  # raised an exception: no longer called
    called_this_cycle: set[str] = field(default_factory=set)  # TEST names, to spot duplicates


@dataclass
class TcUnitState:
    suites: list[tuple[SuiteResult, Any]] = field(default_factory=list)
    by_instance: dict[int, SuiteResult] = field(default_factory=dict)
    current: SuiteResult | None = None
    current_test: TestResult | None = None
    run_calls: int = 0
    cycles: int = 0

    def all_finished(self) -> bool:
        return all(
            s.broken or (s.tests and all(t.finished for t in s.tests.values()))
            for s, _ in self.suites
        )


class TcUnitError(Exception):
    """The harness cannot run: no runtime support, or a misuse it cannot attribute to a test."""


# --- suite discovery -----------------------------------------------------------------------------


def _is_suite(model: ProgramModel, pou: PouType) -> bool:
    by_name = {k.upper(): v for k, v in model.data_types.items()}
    seen = 0
    while pou.extends and seen < 32:
        base = pou.extends.split(".")[-1].upper()
        if base == SUITE_BASE:
            return True
        nxt = by_name.get(base) or by_name.get(pou.extends.upper())
        if not isinstance(nxt, PouType):
            return False
        pou, seen = nxt, seen + 1
    return False


def find_suites(model: ProgramModel, instances: dict[str, Any]) -> list[tuple[str, str, Any]]:
    """Every FB_TestSuite instance in programs, GVLs and FB members: (path, type name, object)."""
    found: list[tuple[str, str, Any]] = []

    def visit(path: str, t: Any, obj: Any, depth: int) -> None:
        if depth > 16 or obj is None:
            return
        if isinstance(t, ArrayType):
            for i, element in enumerate(obj):
                visit(f"{path}[{i}]", t.element, element, depth + 1)
            return
        if not isinstance(t, PouType) or t.kind is not PouKind.FUNCTION_BLOCK:
            return
        if _is_suite(model, t):
            found.append((path, t.name, obj))
            return
        for d in t.vars:
            if d.section in (VarSection.LOCAL, VarSection.INPUT, VarSection.OUTPUT):
                visit(f"{path}.{d.name}", d.type, getattr(obj, d.name, None), depth + 1)

    owners: list[tuple[str, list[Any]]] = [(g.name, g.vars) for g in model.globals]
    owners += [(p.name, p.vars) for p in model.programs]
    by_owner = {k.upper(): v for k, v in instances.items()}
    for owner, decls in owners:
        holder = by_owner.get(owner.upper())
        for d in decls:
            if d.section in (VarSection.TEMP, VarSection.IN_OUT) or holder is None:
                continue
            visit(f"{owner}.{d.name}", d.type, getattr(holder, d.name, None), 0)
    return found


# --- the library's Python side -------------------------------------------------------------------


def state_of(rt: Any) -> TcUnitState:
    store = rt.library_state(LIBRARY_NAME)
    st: TcUnitState | None = store.get(_STATE_KEY)
    if st is None:
        st = TcUnitState()
        for path, type_name, obj in find_suites(rt.model, rt.instances):
            result = SuiteResult(path, type_name)
            st.suites.append((result, obj))
            st.by_instance[id(obj)] = result
        store[_STATE_KEY] = st
    return st


def _call_suites(rt: Any, st: TcUnitState, only_first_unfinished: bool = False) -> None:
    st.run_calls += 1
    for suite, obj in st.suites:
        if suite.broken:
            continue
        # as TcUnit's runner: a suite whose tests have all finished is not called again, so a
        # test task that keeps calling RUN() costs next to nothing once the tests are done
        if suite.tests and all(t.finished for t in suite.tests.values()):
            continue
        st.current, st.current_test = suite, None
        suite.called_this_cycle.clear()
        try:
            obj._body()
        except Exception as exc:  # a run-time error in ST: the suite stops, its tests fail
            suite.errors.append(f"run-time error: {_describe(rt, exc)}")
            suite.broken = True
        finally:
            st.current, st.current_test = None, None
        if only_first_unfinished:
            break


def _describe(rt: Any, exc: Exception) -> str:
    """The error with its ST file:line when the runtime can map the Python frame back."""
    text = f"{type(exc).__name__}: {exc}"
    locate = getattr(rt, "_locate", None)
    if callable(locate):
        try:
            return str(locate(exc, text))
        except Exception:  # locating is a courtesy; the original error is still reported
            return text
    return text


def _run(rt: Any) -> bool:
    st = state_of(rt)
    if st.current is None:  # a suite calling RUN() again must not recurse
        _call_suites(rt, st)
    return True


def _run_in_sequence(rt: Any) -> bool:
    st = state_of(rt)
    if st.current is None:
        _call_suites(rt, st, only_first_unfinished=True)
    return True


def _current_suite(st: TcUnitState, what: str) -> SuiteResult:
    if st.current is None:
        raise TcUnitError(f"{what} called outside a test suite run by TcUnit.RUN()")
    return st.current


def _test(rt: Any, name: str) -> bool:
    st = state_of(rt)
    suite = _current_suite(st, f"TEST('{name}')")
    name = name.strip()
    if name in suite.called_this_cycle:
        note = f"TEST('{name}') is declared twice in one cycle: test names must be unique"
        if note not in suite.errors:
            suite.errors.append(note)
    suite.called_this_cycle.add(name)
    test = suite.tests.get(name)
    if test is None:
        test = suite.tests[name] = TestResult(suite.path, name)
        if name.upper().startswith(DISABLED_PREFIX):  # TcUnit: skipped, counted as finished
            test.skipped = test.finished = True
    if not test.finished:
        test.cycles += 1
    st.current_test = test
    return True


def _test_ordered(rt: Any, name: str) -> bool:
    """TRUE when every test declared before this one in the suite has finished (TcUnit order)."""
    _test(rt, name)
    st = state_of(rt)
    suite = _current_suite(st, "TEST_ORDERED")
    for other in suite.tests.values():
        if other.name == name.strip():
            return True
        if not other.finished:
            return False
    return True


def _finish(rt: Any, name: str | None = None) -> bool:
    st = state_of(rt)
    suite = _current_suite(st, "TEST_FINISHED")
    test = st.current_test if name is None else suite.tests.get(name.strip())
    if test is None:
        suite.errors.append(f"TEST_FINISHED for {name or 'no current test'}: no such TEST")
        return False
    test.finished = True
    return True


def _is_finished(rt: Any, name: str) -> bool:
    st = state_of(rt)
    test = _current_suite(st, "IS_TEST_FINISHED").tests.get(name.strip())
    return bool(test and test.finished)


def _record(rt: Any, inst: Any, ok: bool, detail: str, message: str) -> None:
    st = state_of(rt)
    suite = st.by_instance.get(id(inst)) or st.current
    test = st.current_test
    if suite is None or test is None or test.suite != suite.path:
        where = suite.path if suite else "?"
        note = f"assertion outside TEST() in {where}: {detail}, MSG: {message}"
        if suite is not None and note not in suite.errors:
            suite.errors.append(note)
        return
    if test.finished:
        return
    test.asserts += 1
    if not ok:
        text = f"{detail}, MSG: {message}"
        if text not in test.failures:
            test.failures.append(text)


def _members(o: Any) -> dict[str, Any] | None:
    """Public attributes of a struct/FB value (generated classes use __slots__), else None."""
    names: list[str] = []
    for klass in type(o).__mro__:
        slots = klass.__dict__.get("__slots__", ())
        names += [slots] if isinstance(slots, str) else list(slots)
    if hasattr(o, "__dict__"):
        names += list(vars(o))
    public = [n for n in dict.fromkeys(names) if not n.startswith("_") and hasattr(o, n)]
    return {n: getattr(o, n) for n in public} if public else None


def _equal(a: Any, b: Any) -> bool:
    """Value equality across the runtime's representations (objects compare member by member)."""
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, (bool, int, float, str)) or isinstance(b, (bool, int, float, str)):
        return bool(a == b)
    ma, mb = _members(a), _members(b)
    if ma is not None and mb is not None:
        return ma.keys() == mb.keys() and all(_equal(ma[k], mb[k]) for k in ma)
    return bool(a == b)


def _show(v: Any) -> str:
    if isinstance(v, bool):
        return "TRUE" if v else "FALSE"
    if isinstance(v, str):
        return f"'{v}'"
    return repr(v)


def make_library() -> Library:
    """A fresh TcUnit library (its state lives in the runtime, not here)."""
    lib = Library(LIBRARY_NAME)
    lib.add_source_file(ST_SOURCE)
    lib.function("TEST", context=True)(_test)
    lib.function("TEST_ORDERED", context=True)(_test_ordered)
    lib.function("TEST_FINISHED", context=True)(lambda rt: _finish(rt))
    lib.function("TEST_FINISHED_NAMED", context=True)(_finish)
    lib.function("IS_TEST_FINISHED", context=True)(_is_finished)
    lib.function("RUN", context=True)(_run)
    lib.function("RUN_IN_SEQUENCE", context=True)(_run_in_sequence)

    def float_assert(rt: Any, inst: Any, exp: float, act: float, delta: float, msg: str) -> None:
        ok = not (math.isnan(exp) or math.isnan(act)) and abs(exp - act) <= delta
        _record(rt, inst, ok, f"EXP: {exp!r}, ACT: {act!r}, DELTA: {delta!r}", msg)

    def exact_assert(rt: Any, inst: Any, exp: Any, act: Any, msg: str) -> None:
        _record(rt, inst, exp == act, f"EXP: {_show(exp)}, ACT: {_show(act)}", msg)

    def any_assert(rt: Any, inst: Any, exp: Any, act: Any, msg: str) -> None:
        _record(rt, inst, _equal(exp, act), f"EXP: {_show(exp)}, ACT: {_show(act)}", msg)

    lib.function("FB_TestSuite.AssertEquals", context=True)(any_assert)
    for t in _FLOAT_TYPES:
        lib.function(f"FB_TestSuite.AssertEquals_{t}", context=True)(float_assert)
    for t in _EXACT_TYPES:
        lib.function(f"FB_TestSuite.AssertEquals_{t}", context=True)(exact_assert)
    lib.function("FB_TestSuite.AssertTrue", context=True)(
        lambda rt, inst, cond, msg: _record(rt, inst, bool(cond), "EXP: TRUE, ACT: FALSE", msg)
    )
    lib.function("FB_TestSuite.AssertFalse", context=True)(
        lambda rt, inst, cond, msg: _record(rt, inst, not cond, "EXP: FALSE, ACT: TRUE", msg)
    )
    from fakes.softplc import tcunit_arrays

    tcunit_arrays.install(lib, _record)
    return lib


register_library(make_library, name=LIBRARY_NAME)


# --- the harness ---------------------------------------------------------------------------------


def run_suites(rt: Any, max_cycles: int = 20_000) -> TcUnitState:
    """Run ``rt`` until every test suite's tests have finished, at most ``max_cycles`` cycles."""
    if not hasattr(rt, "library_state"):
        raise TcUnitError("the runtime offers no library_state(); cannot keep TcUnit results")
    st = state_of(rt)
    for suite, obj in st.suites:
        if not callable(getattr(obj, "_body", None)):
            raise TcUnitError(f"test suite {suite.path} has no callable body in this runtime")
    while st.cycles < max_cycles:
        before = st.run_calls
        rt.run(1)
        st.cycles += 1
        if st.run_calls == before:
            _call_suites(rt, st)
        if st.suites and st.all_finished():
            break
    return st


@dataclass(frozen=True)
class Case:
    """One reportable outcome: a test, or a suite-level problem."""

    id: str
    passed: bool
    message: str
    skipped: bool = False


def cases(st: TcUnitState, max_cycles: int) -> list[Case]:
    out: list[Case] = []
    for suite, _ in st.suites:
        problems = list(suite.errors)
        if not suite.tests and not suite.broken:
            problems.append("the suite ran no TEST()")
        if problems:
            out.append(Case(f"{suite.path}{SUITE_CASE}", False, "\n".join(problems)))
        for test in suite.tests.values():
            if test.skipped:
                out.append(Case(f"{suite.path}::{test.name}", False, "disabled", skipped=True))
            elif test.passed:
                out.append(Case(f"{suite.path}::{test.name}", True, f"{test.asserts} asserts"))
            elif test.failures:
                out.append(Case(f"{suite.path}::{test.name}", False, "\n".join(test.failures)))
            else:
                msg = f"did not call TEST_FINISHED() within {max_cycles} cycles"
                if suite.broken:
                    msg = "the suite stopped with a run-time error: " + "; ".join(suite.errors)
                out.append(Case(f"{suite.path}::{test.name}", False, msg))
    return out
