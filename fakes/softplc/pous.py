"""Compile-time records of POUs, methods, properties and global lists."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from fakes.softplc.declarations import DeclItem
from fakes.softplc.model import GlobalList, PouKind, PouType, SourceLocation, VarSection


@dataclass
class CallableInfo:
    """A FUNCTION, METHOD, property accessor or action: something with a Python signature."""

    name: str
    file: str
    loc: SourceLocation
    items: list[DeclItem]
    body: Any  # tf.StatementList or None
    ret_type: Any = None  # None: no return value
    pyname: str = ""
    impl: Any = None  # Python implementation from a library
    impl_ctx: bool = False
    owner: PouInfo | None = None
    kind: str = "function"  # function | method | get | set | action
    # a METHOD's VAR_INST: name as written -> the hidden member of the owner's instance
    inst_vars: dict[str, DeclItem] = field(default_factory=dict)

    @property
    def inputs(self) -> list[DeclItem]:
        return [d for d in self.items if d.var.section is VarSection.INPUT]

    @property
    def outputs(self) -> list[DeclItem]:
        return [d for d in self.items if d.var.section is VarSection.OUTPUT]

    @property
    def in_outs(self) -> list[DeclItem]:
        return [d for d in self.items if d.var.section is VarSection.IN_OUT]

    @property
    def returns_tuple(self) -> bool:
        return bool(self.outputs or self.in_outs)


@dataclass
class PropInfo:
    name: str
    type: Any
    getter: CallableInfo | None
    setter: CallableInfo | None
    owner: PouInfo


@dataclass
class PouInfo:
    name: str
    kind: PouKind
    file: str
    loc: SourceLocation
    items: list[DeclItem]
    body: Any
    model: PouType | None = None
    base: PouInfo | None = None
    func: CallableInfo | None = None  # for FUNCTIONs
    methods: dict[str, CallableInfo] = field(default_factory=dict)
    props: dict[str, PropInfo] = field(default_factory=dict)
    actions: dict[str, CallableInfo] = field(default_factory=dict)
    pyname: str = ""
    impl: Any = None  # Python body from a library
    impl_ctx: bool = False
    library: str | None = None
    interfaces: list[str] = field(default_factory=list)
    attributes: dict[str, str] = field(default_factory=dict)
    itf_bases: list[PouInfo] = field(default_factory=list)  # an INTERFACE's EXTENDS list

    def own_var(self, name: str) -> DeclItem | None:
        key = name.lower()
        for d in self.items:
            if d.var.name.lower() == key:
                return d
        return None

    def find_var(self, name: str) -> tuple[DeclItem, PouInfo] | None:
        cur: PouInfo | None = self
        while cur is not None:
            d = cur.own_var(name)
            if d is not None:
                return d, cur
            cur = cur.base
        return None

    def find_method(self, name: str) -> CallableInfo | None:
        cur: PouInfo | None = self
        key = name.lower()
        while cur is not None:
            if key in cur.methods:
                return cur.methods[key]
            cur = cur.base
        for itf in self.itf_bases:  # an interface inherits its bases' methods
            found = itf.find_method(name)
            if found is not None:
                return found
        return None

    def find_prop(self, name: str) -> PropInfo | None:
        cur: PouInfo | None = self
        key = name.lower()
        while cur is not None:
            if key in cur.props:
                return cur.props[key]
            cur = cur.base
        for itf in self.itf_bases:  # and their properties
            found = itf.find_prop(name)
            if found is not None:
                return found
        return None

    def find_action(self, name: str) -> CallableInfo | None:
        cur: PouInfo | None = self
        key = name.lower()
        while cur is not None:
            if key in cur.actions:
                return cur.actions[key]
            cur = cur.base
        return None

    def all_items(self) -> list[DeclItem]:
        chain: list[PouInfo] = []
        cur: PouInfo | None = self
        while cur is not None:
            chain.append(cur)
            cur = cur.base
        out: list[DeclItem] = []
        for p in reversed(chain):
            out.extend(p.items)
        return out


@dataclass
class GvlInfo:
    name: str
    file: str
    items: list[DeclItem]
    model: GlobalList
    pyname: str = ""
