"""The project compiler: declarations -> ProgramModel, then the whole project -> one Python module.

Phases: (1) register every type and POU name, (2) resolve declarations (struct members, enum
values, variables, inheritance, methods, properties), giving the ``ProgramModel``, (3) generate
Python source for every struct, function block, program, function and global list (``codegen``).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import blark.transform as tf

from fakes.softplc.calls import Calls
from fakes.softplc.declarations import (
    BIT,
    BIT_HINT,
    DeclItem,
    TypeTable,
    block_section,
    build_vars,
    loc_of,
    pack_mode,
    pou_vars,
    struct_or_fb_attrs,
)
from fakes.softplc.errors import PlcLoadError
from fakes.softplc.exprs import ExprGen
from fakes.softplc.model import (
    AliasType,
    DataType,
    ElementaryType,
    EnumType,
    GlobalList,
    PouKind,
    PouType,
    ProgramModel,
    SourceLocation,
    StructType,
    TaskConfig,
    VarSection,
)
from fakes.softplc.pous import CallableInfo, GvlInfo, PouInfo, PropInfo
from fakes.softplc.project import SourceUnit
from fakes.softplc.resolve import ResolveMixin
from fakes.softplc.typesys import INT, Ex, coerce

_KIND = {
    tf.FunctionBlock: PouKind.FUNCTION_BLOCK,
    tf.Program: PouKind.PROGRAM,
    tf.Function: PouKind.FUNCTION,
    tf.Interface: PouKind.INTERFACE,
}


class ProjectCompiler(ResolveMixin):
    def __init__(
        self, name: str, units: list[SourceUnit], tasks: list[TaskConfig], libs: dict[str, Any]
    ) -> None:
        self.name = name
        self.units = units
        self.tasks = tasks
        self.libs = libs  # lower library name -> Library
        self.types = TypeTable(set(libs))
        self.types.const_lookup = self._const_lookup
        self.pous: dict[str, PouInfo] = {}
        self.gvls: dict[str, GvlInfo] = {}
        self.global_vars: dict[str, list[tuple[GvlInfo, DeclItem]]] = {}
        self.enum_values: dict[str, list[tuple[EnumType, int]]] = {}
        self.local_consts: dict[str, DeclItem] = {}
        self._const_cache: dict[int, Any] = {}
        self._const_busy: set[int] = set()
        self.struct_units: dict[str, tuple[StructType, SourceUnit, Any]] = {}
        self.calls = Calls(self)
        self.layouts: Any = None
        self.referenced_names: set[str] = set()
        self.qualified_assigned: set[str] = set()
        self.missing_libs: list[str] = []  # referenced libraries the soft PLC does not have
        self.extra_names: dict[str, Any] = {}  # Python implementations the module refers to
        self.current_unit: SourceUnit | None = None  # being read, for internal-error reports

    def _each(self, units: list[SourceUnit]) -> Any:
        """The units in order, remembering the current one for internal-error reports."""
        for u in units:
            self.current_unit = u
            yield u

    # ==== phase 1 + 2: declarations =============================================================
    def build_model(self) -> ProgramModel:
        for u in self._each(self.units):
            self._register(u)
        for u in self._each(self.units):  # constants first: array bounds anywhere may use them
            if u.decl == "GVL":
                self._build_gvl(u, constants_only=True)
        for u in self._each(self.units):
            if isinstance(u.decl, tf.DataTypeDeclaration):
                self._fill_type(u)
        for u in self._each(self.units):
            if u.decl == "GVL":
                self._build_gvl(u)
        for u in self._each(self.units):
            if type(u.decl) in _KIND:
                self._build_pou(u)
        self.current_unit = None
        for info in self.pous.values():
            self._link_base(info)
        from fakes.softplc.scan import qualified_assignments, referenced_names

        bodies = [b for b in self._all_bodies() if b is not None]
        self.referenced_names = referenced_names(bodies)
        self.qualified_assigned = qualified_assignments(bodies)
        data_types: dict[str, DataType] = {}
        for key, t in self.types.types.items():
            if isinstance(t, (StructType, EnumType, AliasType, PouType)):
                data_types[getattr(t, "name", key)] = t
        programs = [p.model for p in self.pous.values() if p.kind is PouKind.PROGRAM and p.model]
        self.model = ProgramModel(
            name=self.name,
            data_types=data_types,
            globals=[g.model for g in self.gvls.values()],
            programs=programs,  # type: ignore[arg-type]
            tasks=self.tasks,
        )
        return self.model

    def _all_bodies(self) -> list[Any]:
        out: list[Any] = []
        for u in self.units:
            out.append(u.body)
            out.extend(b for _, b in u.methods)
            out.extend(b for _, b, _ in u.actions)
            for p in u.properties:
                out.extend((p.get_body, p.set_body))
        return out

    def _register(self, u: SourceUnit) -> None:
        d = u.decl
        if isinstance(d, tf.DataTypeDeclaration):
            decl = d.declaration
            loc = loc_of(u.file, decl)
            attrs = struct_or_fb_attrs(d, u.comments)
            name = str(decl.name)
            if isinstance(decl, (tf.StructureTypeDeclaration, tf.UnionTypeDeclaration)):
                st = StructType(
                    name,
                    [],
                    attributes=attrs,
                    location=loc,
                    pack_mode=pack_mode(attrs),
                    is_union=isinstance(decl, tf.UnionTypeDeclaration),
                )
                if decl.extends is not None:
                    st.extends = str(decl.extends.interfaces[0])
                self.types.add(name, st, loc)
            elif isinstance(decl, tf.EnumeratedTypeDeclaration):
                from fakes.softplc.model import ELEMENTARY

                et = EnumType(name, ELEMENTARY["INT"], {}, attributes=attrs, location=loc)
                self.types.add(name, et, loc)
            else:
                self.types.add(name, AliasType(name, INT, attributes=attrs, location=loc), loc)
            return
        kind = _KIND.get(type(d))
        if kind is None:
            return
        name = str(d.name)
        loc = loc_of(u.file, d)
        attrs = struct_or_fb_attrs(d, u.comments)
        info = PouInfo(
            name,
            kind,
            u.file,
            loc,
            [],
            getattr(d, "body", None) or u.body,
            library=u.library,
            attributes=attrs,
        )
        if u.body is not None:
            info.body = u.body
        if name.lower() in self.pous:
            raise PlcLoadError(loc, f"{kind.value} {name} is declared twice", "rename one")
        self.pous[name.lower()] = info
        info.pyname = ("F_" if kind is PouKind.FUNCTION else "C_") + name
        if kind is not PouKind.FUNCTION:
            pt = PouType(name, kind, [], attributes=attrs, location=loc, pack_mode=pack_mode(attrs))
            ext = getattr(d, "extends", None)
            if ext is not None and kind is not PouKind.INTERFACE:
                pt.extends = str(ext.interfaces[0])
            impl = getattr(d, "implements", None)
            if impl is not None:
                pt.implements = [str(i) for i in impl.interfaces]
            if kind is PouKind.INTERFACE and ext is not None:
                pt.implements = [str(i) for i in ext.interfaces]
            info.model = pt
            info.interfaces = list(pt.implements)
            self.types.add(name, pt, loc)
        lib = self.libs.get((u.library or "").lower())
        if lib is not None:
            impl_fn = lib.impl_for(name)
            if impl_fn is not None:
                info.impl = impl_fn
                info.impl_ctx = lib.wants_context(name)

    def _fill_type(self, u: SourceUnit) -> None:
        decl = u.decl.declaration
        t = self.types.types[str(decl.name).lower()]
        loc = loc_of(u.file, decl)
        if isinstance(t, StructType):
            items: list[Any] = list(decl.declarations)
            decls = build_vars(items, VarSection.LOCAL, False, self.types, u.file, u.comments)
            _no_duplicates(decls, t.name)
            t.members = [d.var for d in decls]
            self.struct_units[t.name.lower()] = (t, u, decls)
            if t.extends and not isinstance(self.types.types.get(t.extends.lower()), StructType):
                raise PlcLoadError(loc, f"{t.name} EXTENDS {t.extends}, not a STRUCT", "")
        elif isinstance(t, EnumType):
            spec = decl.init.spec
            if spec.type_name is not None:
                base = self.types.named(str(spec.type_name), loc)
                if not isinstance(base, ElementaryType) or base.kind.value not in (
                    "signed",
                    "unsigned",
                ):
                    raise PlcLoadError(loc, f"enum base type {spec.type_name}", "use an integer")
                t.base = base
            nxt = 0
            for ev in spec.values or []:
                if ev.value is not None:
                    nxt = self.types.const_int(ev.value, loc)
                t.values[str(ev.name)] = nxt
                self.enum_values.setdefault(str(ev.name).lower(), []).append((t, nxt))
                nxt += 1
            if decl.init.value is not None:
                t.attributes.setdefault("__init", str(decl.init.value.name))
        elif isinstance(t, AliasType):
            if isinstance(decl, (tf.SimpleTypeDeclaration, tf.ArrayTypeDeclaration)):
                t.target = self.types.spec(decl.init, loc)  # type: ignore[assignment]
            elif isinstance(decl, tf.StringTypeDeclaration):
                t.target = self.types.spec(decl.string_type, loc)  # type: ignore[assignment]
            elif isinstance(decl, tf.SubrangeTypeDeclaration):
                t.target = self.types.spec(decl.init, loc)  # type: ignore[assignment]
            else:
                raise PlcLoadError(loc, f"type declaration {type(decl).__name__}", "")

    def _build_gvl(self, u: SourceUnit, constants_only: bool = False) -> None:
        items: list[DeclItem] = []
        attrs: dict[str, str] = {}
        for block in u.gvl_blocks:
            attrs.update(struct_or_fb_attrs(block, u.comments))
        for block in u.gvl_blocks:
            section, constant = block_section(block)
            if constants_only and not constant:
                continue
            items.extend(build_vars(block.items, section, constant, self.types, u.file, u.comments))
        loc = loc_of(u.file, u.gvl_blocks[0]) if u.gvl_blocks else SourceLocation(u.file, 0)
        _no_duplicates(items, u.name)
        model = GlobalList(u.name, [d.var for d in items], "qualified_only" in attrs, attrs, loc)
        info = GvlInfo(u.name, u.file, items, model, pyname=f"G_{u.name}")
        old = self.gvls.get(u.name.lower())
        if old is not None:
            if old.file != u.file or constants_only:
                raise PlcLoadError(loc, f"global variable list {u.name} is declared twice", "")
            for d in old.items:  # the constants-only pass: replaced by the full list
                entries = self.global_vars.get(d.var.name.lower(), [])
                entries[:] = [e for e in entries if e[0] is not old]
        self.gvls[u.name.lower()] = info
        for d in items:
            self.global_vars.setdefault(d.var.name.lower(), []).append((info, d))

    def _decl_blocks(self, decls: list[Any], file: str, comments: dict[int, list[str]]) -> Any:
        consts = [b for b in decls or [] if block_section(b)[1]]
        saved = dict(self.local_consts)
        for d in pou_vars(consts, self.types, file, comments):
            self.local_consts[d.var.name.lower()] = d
        try:
            return pou_vars(decls, self.types, file, comments)
        finally:
            self.local_consts = saved

    def _build_pou(self, u: SourceUnit) -> None:
        d = u.decl
        info = self.pous[str(d.name).lower()]
        info.items = self._decl_blocks(d.declarations, u.file, u.comments)
        _no_duplicates(info.items, info.name)
        for it in info.items:
            if it.var.section is VarSection.INST:
                raise PlcLoadError(it.var.source, "VAR_INST", "declare the variable in the FB")
        if info.kind is PouKind.FUNCTION:
            _no_bits(info.items, f"FUNCTION {info.name}")
            ret = self.types.spec(d.return_type, info.loc) if d.return_type is not None else None
            if ret is BIT:
                raise PlcLoadError(info.loc, f"FUNCTION {info.name} : BIT", BIT_HINT)
            fn = CallableInfo(
                info.name,
                u.file,
                info.loc,
                info.items,
                info.body,
                ret,
                pyname=info.pyname,
                impl=info.impl,
                impl_ctx=info.impl_ctx,
            )
            info.func = fn
            return
        assert info.model is not None
        info.model.vars = [it.var for it in info.items]
        lib = self.libs.get((u.library or "").lower())
        for mdecl, mbody in u.methods:
            mname = str(mdecl.name)
            loc = loc_of(u.file, mdecl)
            items = self._decl_blocks(mdecl.declarations, u.file, u.comments)
            _no_bits(items, f"METHOD {info.name}.{mname}")
            ret = self.types.spec(mdecl.return_type, loc) if mdecl.return_type is not None else None
            if ret is BIT:
                raise PlcLoadError(loc, f"METHOD {info.name}.{mname} : BIT", BIT_HINT)
            ci = CallableInfo(
                mname,
                u.file,
                loc,
                [d for d in items if d.var.section is not VarSection.INST],
                mbody,
                ret,
                pyname=f"_m_{mname.lower()}",
                owner=info,
                kind="method",
            )
            for d in items:
                if d.var.section is VarSection.INST:
                    # kept per instance (TwinCAT allocates them in the FB), initialised once; the
                    # hidden name has a double underscore, which no ST identifier can have
                    hidden = DeclItem(replace(d.var, name=f"{mname}__{d.var.name}"), d.init_node)
                    ci.inst_vars[d.var.name.lower()] = hidden
                    info.items.append(hidden)
                    info.model.vars.append(hidden.var)
            if lib is not None:
                impl = lib.functions.get(f"{info.name}.{mname}".lower())
                if impl is not None:
                    ci.impl = impl
                    ci.impl_ctx = lib.wants_context(f"{info.name}.{mname}")
            info.methods[mname.lower()] = ci
            info.model.methods.append(mname)
        for pu in u.properties:
            loc = pu.location or info.loc
            ptype = self.types.spec(pu.decl.return_type, loc)
            getter = self._property_part(u, info, pu, loc, ptype, "get")
            setter = self._property_part(u, info, pu, loc, None, "set")
            info.props[pu.name.lower()] = PropInfo(pu.name, ptype, getter, setter, info)
            info.model.properties.append(pu.name)
        for aname, abody, aloc in u.actions:
            info.actions[aname.lower()] = CallableInfo(
                aname,
                u.file,
                aloc,
                [],
                abody,
                None,
                pyname=f"_a_{aname.lower()}",
                owner=info,
                kind="action",
            )

    def _property_part(
        self, u: SourceUnit, info: PouInfo, pu: Any, loc: SourceLocation, ret: Any, kind: str
    ) -> CallableInfo | None:
        """A property's Get or Set (``kind``) as a callable; None when the property lacks it."""
        decl, body = getattr(pu, f"{kind}_decl"), getattr(pu, f"{kind}_body")
        if body is None and decl is None:
            return None
        items = self._decl_blocks(decl.declarations if decl else [], u.file, u.comments)
        _no_bits(items, f"PROPERTY {info.name}.{pu.name}")
        return CallableInfo(
            pu.name,
            u.file,
            loc,
            items,
            body,
            ret,
            pyname=f"_p{kind[0]}_{pu.name.lower()}",
            owner=info,
            kind=kind,
        )

    def _link_base(self, info: PouInfo) -> None:
        if info.kind is PouKind.INTERFACE:
            self._link_interface(info)
            return
        if info.model is None or not info.model.extends:
            return
        ext = info.model.extends
        if "." in ext and ext.split(".")[0].lower() in self.libs:
            ext = ext.split(".", 1)[1]
        base = self.pous.get(ext.lower())
        if base is None:
            hint = "declare it"
            if "." in info.model.extends:
                hint = f"reference the library {info.model.extends.split('.')[0]} in the .plcproj"
            raise PlcLoadError(
                info.loc, f"{info.name} EXTENDS {info.model.extends}, which is not declared", hint
            )
        if base.kind is not PouKind.FUNCTION_BLOCK:
            raise PlcLoadError(
                info.loc,
                f"{info.name} EXTENDS {info.model.extends}, which is not a FUNCTION_BLOCK",
                "",
            )
        info.base = base
        for d in info.items:
            if base.find_var(d.var.name) is not None:
                raise PlcLoadError(d.var.source, f"{info.name}.{d.var.name} is already declared "
                                   f"in the base {base.name}", "rename it")  # fmt: skip
        info.model.extends = base.name
        depth = 0
        cur: PouInfo | None = base
        while cur is not None:
            if cur is info or depth > 32:
                raise PlcLoadError(info.loc, f"{info.name} inherits from itself", "")
            cur = (
                cur.base
                if cur.base
                else (
                    self.pous.get(cur.model.extends.lower())
                    if cur.model and cur.model.extends
                    else None
                )
            )
            depth += 1

    def _link_interface(self, info: PouInfo) -> None:
        """INTERFACE I EXTENDS J, K: I's members include J's and K's (methods and properties)."""
        for name in info.interfaces:
            key = name.split(".", 1)[1] if name.split(".")[0].lower() in self.libs else name
            base = self.pous.get(key.lower())
            if base is None or base.kind is not PouKind.INTERFACE:
                what = "not declared" if base is None else "not an INTERFACE"
                raise PlcLoadError(info.loc, f"{info.name} EXTENDS {name}, which is {what}",
                                   "declare the interface or reference its library")  # fmt: skip
            if base is info or info in base.itf_bases:
                raise PlcLoadError(info.loc, f"{info.name} inherits from itself", "")
            info.itf_bases.append(base)

    def stmts_assign_tmpl(self, g: ExprGen, place: Ex, t: Any, node: Any) -> str:
        from fakes.softplc.stmts import assign_template

        src = Ex("{}", t)
        g_check = getattr(g, "check_writable", None)
        if g_check is not None:
            g_check(place, node)
        code = coerce(src, place.type, g.loc(node), f"output binding to {node}", self.pous)
        if place.extra.get("prop") is not None and place.store is not None:
            return place.store.replace("{}", code, 1)  # a property takes the value whole
        return assign_template(g, place, place.type, node).replace("{}", code, 1)

    def size_of(self, t: Any, node: Any, g: ExprGen) -> int:
        from fakes.softplc.layout import Layouts

        if self.layouts is None:
            self.layouts = Layouts(self.model)
        try:
            return int(self.layouts.size_align(t)[0])
        except Exception as exc:
            raise g.err(node, f"SIZEOF of {getattr(t, 'name', t)}: {exc}", "") from exc

    def return_code(self, ctx: Any) -> str:
        from fakes.softplc.codegen import return_stmt

        return return_stmt(ctx)

    def init_code(self, d: DeclItem, g: ExprGen) -> str:
        from fakes.softplc.codegen import init_code

        return init_code(self, g, d.var.type, d.init_node, d.var.source)


def _no_bits(items: list[DeclItem], owner: str) -> None:
    """BIT packs members of a STRUCT or FUNCTION_BLOCK; a FUNCTION's or METHOD's variables are
    not members of anything (TwinCAT rejects BIT there)."""
    for d in items:
        if d.var.type is BIT:
            raise PlcLoadError(d.var.source, f"{owner}: {d.var.name} : BIT", BIT_HINT)


def _no_duplicates(items: list[DeclItem], owner: str) -> None:
    seen: dict[str, DeclItem] = {}
    for d in items:
        key = d.var.name.lower()
        if key in seen:
            raise PlcLoadError(d.var.source, f"{owner}.{d.var.name} is declared twice",
                               f"the first declaration is at {seen[key].var.source}")  # fmt: skip
        seen[key] = d
