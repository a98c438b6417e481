"""Every ST test suite in POUs/Tests runs: listed in the .plcproj and declared in PRG_Tests.

A TcUnit suite is a function block that extends FB_TestSuite; TcUnit runs the instances it finds,
so a suite file that is not compiled, or a suite type that no program instantiates, never runs
and its tests vanish without a failure. The suite files are read here as text (the XML and the
declaration line), independently of the soft PLC; the instances are the ones the soft PLC's
TcUnit harness finds in the loaded project, i.e. the suites that actually run.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

from tests.conftest import PLC_PROJECT

TESTS_DIR = PLC_PROJECT.parent / "POUs" / "Tests"
_SUITE_DECL = re.compile(
    r"^\s*FUNCTION_BLOCK\s+(\w+)\s+EXTENDS\s+(?:TcUnit\.)?FB_TestSuite\b", re.M
)


def _suite_types() -> dict[str, str]:
    """Suite type name -> file name, for every .TcPOU under POUs/Tests."""
    found: dict[str, str] = {}
    for path in sorted(TESTS_DIR.glob("*.TcPOU")):
        decl = ET.parse(path).getroot().find("POU/Declaration")
        m = _SUITE_DECL.search(decl.text or "") if decl is not None else None
        if m is not None:
            found[m.group(1)] = path.name
    return found


def test_the_tests_folder_has_suites() -> None:
    suites = _suite_types()
    assert len(suites) >= 15, f"only {sorted(suites)} found in {TESTS_DIR}"
    assert all(name.endswith("_Test") for name in suites), sorted(suites)


def test_every_suite_file_is_compiled() -> None:
    text = PLC_PROJECT.read_text()
    listed = set(re.findall(r'<Compile Include="POUs\\Tests\\(\w+\.TcPOU)"', text))
    missing = sorted(set(_suite_types().values()) - listed)
    assert not missing, f"not listed in {PLC_PROJECT.name} (add a <Compile Include>): {missing}"


def test_every_suite_is_declared_in_prg_tests() -> None:
    prg = ET.parse(TESTS_DIR / "PRG_Tests.TcPOU").getroot().find("POU/Declaration")
    assert prg is not None and prg.text
    declared = set(re.findall(r"^\s*\w+\s*:\s*(\w+)\s*;", prg.text, re.M))
    missing = sorted(set(_suite_types()) - declared)
    assert not missing, f"suites no program instantiates (declare them in PRG_Tests): {missing}"


def test_every_suite_is_found_and_run_by_tcunit() -> None:
    from fakes.softplc import load_project, tcunit

    rt = load_project(PLC_PROJECT)
    state = tcunit.run_suites(rt, 20_000)
    ran = {s.type_name.upper(): s for s, _ in state.suites}
    for name in _suite_types():
        suite = ran.get(name.upper())
        assert suite is not None, f"{name}: no instance found by TcUnit"
        assert suite.tests, f"{name}: its body calls no TEST()"
        assert all(t.finished for t in suite.tests.values()), f"{name}: a test never finished"
