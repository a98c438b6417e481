"""Builds small TwinCAT projects (.plcproj + TcPOU/TcDUT/TcGVL/TcIO/TcTTO) from ST snippets."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from pathlib import Path

from fakes.softplc import Runtime, load_project

_ids = itertools.count(1)


def _guid() -> str:
    return f"{{{next(_ids):08x}-0000-4000-8000-{next(_ids):012x}}}"


def _cdata(text: str) -> str:
    return "<![CDATA[" + text.strip("\n") + "\n]]>"


@dataclass
class Pou:
    """A POU: ``decl`` is the declaration part (header + VAR blocks), ``impl`` the body."""

    decl: str
    impl: str = ""
    methods: list[tuple[str, str]] = field(default_factory=list)
    props: list[tuple[str, str | None, str | None]] = field(default_factory=list)  # decl,get,set
    actions: list[tuple[str, str]] = field(default_factory=list)

    @property
    def name(self) -> str:
        return self.decl.split()[1].rstrip(":")


@dataclass
class Dut:
    text: str

    @property
    def name(self) -> str:
        words = self.text.replace(":", " ").split()
        return words[words.index("TYPE") + 1]


@dataclass
class Gvl:
    name: str
    text: str


@dataclass
class Itf:
    decl: str
    methods: list[str] = field(default_factory=list)
    props: list[str] = field(default_factory=list)  # PROPERTY declarations, each with a Get

    @property
    def name(self) -> str:
        return self.decl.split()[1]


def _pou_xml(p: Pou) -> str:
    parts = [
        f'  <POU Name="{p.name}" Id="{_guid()}" SpecialFunc="None">',
        f"    <Declaration>{_cdata(p.decl)}</Declaration>",
        f"    <Implementation><ST>{_cdata(p.impl)}</ST></Implementation>",
    ]
    for decl, impl in p.methods:
        mname = decl.split()[1].rstrip(":")
        parts += [
            f'    <Method Name="{mname}" Id="{_guid()}">',
            f"      <Declaration>{_cdata(decl)}</Declaration>",
            f"      <Implementation><ST>{_cdata(impl)}</ST></Implementation>",
            "    </Method>",
        ]
    for decl, get, set_ in p.props:
        pname = decl.split()[1].rstrip(":")
        parts += [
            f'    <Property Name="{pname}" Id="{_guid()}">',
            f"      <Declaration>{_cdata(decl)}</Declaration>",
        ]
        if get is not None:
            parts += [
                f'      <Get Name="Get" Id="{_guid()}">',
                f"        <Declaration>{_cdata('VAR' + chr(10) + 'END_VAR')}</Declaration>",
                f"        <Implementation><ST>{_cdata(get)}</ST></Implementation>",
                "      </Get>",
            ]
        if set_ is not None:
            parts += [
                f'      <Set Name="Set" Id="{_guid()}">',
                f"        <Declaration>{_cdata('VAR' + chr(10) + 'END_VAR')}</Declaration>",
                f"        <Implementation><ST>{_cdata(set_)}</ST></Implementation>",
                "      </Set>",
            ]
        parts.append("    </Property>")
    for aname, impl in p.actions:
        parts += [
            f'    <Action Name="{aname}" Id="{_guid()}">',
            f"      <Implementation><ST>{_cdata(impl)}</ST></Implementation>",
            "    </Action>",
        ]
    parts.append("  </POU>")
    return "\n".join(parts)


def _wrap(inner: str) -> str:
    return (
        '<?xml version="1.0" encoding="utf-8"?>\n'
        '<TcPlcObject Version="1.1.0.1" ProductVersion="3.1.4024.12">\n'
        f"{inner}\n</TcPlcObject>\n"
    )


def write_project(
    root: Path,
    *objects: Pou | Dut | Gvl | Itf,
    tasks: list[tuple[str, int, list[str]]] | None = None,
    libraries: list[str] | None = None,
    name: str = "TestPlc",
) -> Path:
    """Write the objects and a .plcproj listing them (Windows paths); returns the .plcproj."""
    root.mkdir(parents=True, exist_ok=True)
    includes: list[str] = []
    for obj in objects:
        if isinstance(obj, Pou):
            rel, xml = f"POUs\\{obj.name}.TcPOU", _pou_xml(obj)
        elif isinstance(obj, Dut):
            rel = f"DUTs\\{obj.name}.TcDUT"
            xml = (
                f'  <DUT Name="{obj.name}" Id="{_guid()}">\n'
                f"    <Declaration>{_cdata(obj.text)}</Declaration>\n  </DUT>"
            )
        elif isinstance(obj, Gvl):
            rel = f"GVLs\\{obj.name}.TcGVL"
            xml = (
                f'  <GVL Name="{obj.name}" Id="{_guid()}">\n'
                f"    <Declaration>{_cdata(obj.text)}</Declaration>\n  </GVL>"
            )
        else:
            rel = f"POUs\\{obj.name}.TcIO"
            ms = "".join(
                f'\n    <Method Name="{m.split()[1].rstrip(":")}" Id="{_guid()}">'
                f"\n      <Declaration>{_cdata(m)}</Declaration>\n    </Method>"
                for m in obj.methods
            )
            ms += "".join(
                f'\n    <Property Name="{p.split()[1].rstrip(":")}" Id="{_guid()}">'
                f"\n      <Declaration>{_cdata(p)}</Declaration>"
                f'\n      <Get Name="Get" Id="{_guid()}"><Declaration>{_cdata("")}</Declaration>'
                "</Get>\n    </Property>"
                for p in obj.props
            )
            xml = (
                f'  <Itf Name="{obj.name}" Id="{_guid()}">\n'
                f"    <Declaration>{_cdata(obj.decl)}</Declaration>{ms}\n  </Itf>"
            )
        path = root / Path(*rel.split("\\"))
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(_wrap(xml), encoding="utf-8")
        includes.append(rel)
    for tname, cycle_us, progs in tasks or [("PlcTask", 1000, ["MAIN"])]:
        calls = "".join(f"\n    <PouCall><Name>{p}</Name></PouCall>" for p in progs)
        (root / f"{tname}.TcTTO").write_text(
            _wrap(
                f'  <Task Name="{tname}" Id="{_guid()}">\n    <CycleTime>{cycle_us}</CycleTime>\n'
                f"    <Priority>20</Priority>{calls}\n  </Task>"
            ),
            encoding="utf-8",
        )
        includes.append(f"{tname}.TcTTO")
    items = "\n".join(
        f'    <Compile Include="{inc}">\n      <SubType>Code</SubType>\n    </Compile>'
        for inc in includes
    )
    libs = "\n".join(
        f'    <PlaceholderReference Include="{lib}"><DefaultResolution>{lib}, * (Beckhoff '
        f"Automation GmbH)</DefaultResolution></PlaceholderReference>"
        for lib in libraries or ["Tc2_Standard", "Tc2_System"]
    )
    proj = root / f"{name}.plcproj"
    proj.write_text(
        f"""<?xml version="1.0" encoding="utf-8"?>
<Project DefaultTargets="Build" xmlns="http://schemas.microsoft.com/developer/msbuild/2003">
  <PropertyGroup>
    <Name>{name}</Name>
    <ProjectGuid>{_guid()}</ProjectGuid>
  </PropertyGroup>
  <ItemGroup>
{items}
  </ItemGroup>
  <ItemGroup>
{libs}
  </ItemGroup>
</Project>
""",
        encoding="utf-8",
    )
    return proj


def run_main(
    root: Path, decl: str, impl: str, *extra: Pou | Dut | Gvl | Itf, cycles: int = 1
) -> Runtime:
    """A project with PROGRAM MAIN (``decl`` holds just the VAR blocks) run for ``cycles``."""
    main = Pou("PROGRAM MAIN\n" + decl, impl)
    rt = load_project(write_project(root, main, *extra))
    rt.run(cycles)
    return rt
