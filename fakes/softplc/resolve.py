"""Constants and name resolution of the project compiler (a mixin of ``ProjectCompiler``)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from fakes.softplc.declarations import (
    SIZEOF_QUALIFIER,
    DeclItem,
    NotConstant,
    TypeTable,
    const_eval,
)
from fakes.softplc.errors import PlcLoadError
from fakes.softplc.model import ElementaryType, EnumType, PouKind, PouType, StructType
from fakes.softplc.pous import GvlInfo, PouInfo
from fakes.softplc.typesys import NOCONST, Ex, derives_from, unalias

if TYPE_CHECKING:
    from fakes.softplc.exprs import ExprGen


class ResolveMixin:
    """Compile-time constants and the lookup of global names, GVL members and struct members."""

    types: TypeTable
    pous: dict[str, PouInfo]
    gvls: dict[str, GvlInfo]
    global_vars: dict[str, list[tuple[GvlInfo, DeclItem]]]
    enum_values: dict[str, list[tuple[EnumType, int]]]
    local_consts: dict[str, DeclItem]
    libs: dict[str, Any]
    missing_libs: list[str]
    struct_units: dict[str, Any]
    _const_cache: dict[int, Any]
    _const_busy: set[int]

    # ==== constants ==============================================================================
    def const_of(self, d: DeclItem) -> Any:
        if not d.var.constant or d.init_node is None:
            return NOCONST if d.init_node is not None or not d.var.constant else self._default(d)
        key = id(d)
        if key in self._const_cache:
            return self._const_cache[key]
        if key in self._const_busy:
            raise PlcLoadError(d.var.source, f"constant {d.var.name} depends on itself", "")
        self._const_busy.add(key)
        try:
            try:
                v = const_eval(d.init_node, self._const_lookup)
            except (NotConstant, PlcLoadError, TypeError):
                v = NOCONST
            if v is not NOCONST:
                v = self._const_convert(v, d)
        finally:
            self._const_busy.discard(key)
        self._const_cache[key] = v
        if v is not NOCONST and not isinstance(v, (list, dict)):
            d.var.initial = v
        return v

    def _default(self, d: DeclItem) -> Any:
        t = unalias(d.var.type)
        if isinstance(t, ElementaryType):
            return False if t.name == "BOOL" else (0.0 if t.kind.value == "float" else 0)
        return NOCONST

    def _const_convert(self, v: Any, d: DeclItem) -> Any:
        from fakes.softplc.f32 import round_f32
        from fakes.softplc.typesys import is_float, wrap_value

        t = unalias(d.var.type)
        if is_float(t) and isinstance(v, (int, float)) and not isinstance(v, bool):
            return round_f32(float(v)) if t.name == "REAL" else float(v)
        if (
            isinstance(t, (ElementaryType, EnumType))
            and isinstance(v, int)
            and not isinstance(v, bool)
        ):
            if isinstance(t, ElementaryType) and t.kind.value in ("signed", "unsigned"):
                return wrap_value(v, t)
            return v
        if isinstance(t, (ElementaryType, EnumType)) or isinstance(v, str):
            return v
        return NOCONST

    def _const_lookup(self, name: str, qual: str | None) -> Any:
        key = name.lower()
        if qual == SIZEOF_QUALIFIER:
            return self._const_sizeof(name)
        if qual is not None:
            q = qual.lower()
            t = self.types.types.get(q)
            if isinstance(t, EnumType):
                for k, v in t.values.items():
                    if k.lower() == key:
                        return v
                raise NotConstant(f"{qual}.{name}")
            g = self.gvls.get(q)
            if g is not None:
                for d in g.items:
                    if d.var.name.lower() == key and d.var.constant:
                        v = self.const_of(d)
                        if v is NOCONST:
                            raise NotConstant(name)
                        return v
            raise NotConstant(f"{qual}.{name}")
        d0 = self.local_consts.get(key)
        if d0 is not None:
            v = self.const_of(d0)
            if v is not NOCONST:
                return v
        for _gvl, d in self.global_vars.get(key, []):
            if d.var.constant:
                v = self.const_of(d)
                if v is not NOCONST:
                    return v
        for et, val in self.enum_values.get(key, []):
            if "qualified_only" not in et.attributes:
                return val
        raise NotConstant(name)

    def _const_sizeof(self, name: str) -> int:
        """SIZEOF(type) while declarations are read: types whose size needs no layout."""
        from fakes.softplc.model import StringType

        try:
            t = unalias(self.types.named(name, None))
        except PlcLoadError:
            raise NotConstant(f"SIZEOF({name}) of a variable") from None
        if isinstance(t, EnumType):
            t = t.base
        if isinstance(t, ElementaryType):
            return t.size
        if isinstance(t, StringType):
            return t.length + 1
        raise NotConstant(f"SIZEOF({name}) of a STRUCT or FB in a declaration")

    # ==== name resolution used by the expression compiler ======================================
    def user_function(self, name: str) -> PouInfo | None:
        p = self.pous.get(name.lower())
        return p if p is not None and p.kind is PouKind.FUNCTION else None

    def global_name(self, g: ExprGen, name: str, node: Any) -> Ex:
        key = name.lower()
        cands = [(gi, d) for gi, d in self.global_vars.get(key, []) if not gi.model.qualified_only]
        if len(cands) > 1:
            raise g.err(
                node,
                f"{name} is declared in several global lists "
                f"({', '.join(c[0].name for c in cands)})",
                "qualify it: GVL.name",
            )
        if cands:
            gi, d = cands[0]
            return self.gvl_var_ex(g, gi, d)
        gvl = self.gvls.get(key)
        if gvl is not None:
            return Ex(gvl.pyname, None, kind="ns_gvl", extra={"gvl": gvl})
        pou = self.pous.get(key)
        if pou is not None:
            if pou.kind is PouKind.PROGRAM:
                return Ex(
                    f"P_{pou.name}", pou.model, kind="place", extra={"inside": True}, decl=None
                )
            return Ex(pou.pyname, None, kind="pou", extra={"pou": pou})
        t = self.types.types.get(key)
        if isinstance(t, EnumType):
            return Ex(name, t, kind="ns_enum", extra={"enum": t})
        if key in self.libs:
            return Ex(name, None, kind="ns_lib")
        vals = [
            (et, v)
            for et, v in self.enum_values.get(key, [])
            if "qualified_only" not in et.attributes
        ]
        if vals:
            et, v = vals[0]
            return Ex(repr(v), et, const=v)
        quals = [gi.name for gi, _ in self.global_vars.get(key, [])]
        if quals:
            raise g.err(
                node,
                f"{name} must be qualified",
                f"write {quals[0]}.{name} (the list has {{attribute 'qualified_only'}})",
            )
        qenum = [et.name for et, _ in self.enum_values.get(key, [])]
        if qenum:
            raise g.err(node, f"{name} must be qualified", f"write {qenum[0]}.{name}")
        from fakes.softplc.libnames import missing_library_hint

        lib_hint = missing_library_hint(name)
        if lib_hint is not None:
            raise g.err(node, f"unknown name {name}", lib_hint)
        missing = [n for n in self.missing_libs]
        hint = "declare it"
        if missing:
            hint += f" (the project references {', '.join(missing)}, which the soft PLC lacks)"
        raise g.err(node, f"undeclared name {name}", hint)

    def gvl_var_ex(self, g: ExprGen, gi: GvlInfo, d: DeclItem) -> Ex:
        var = d.var
        if var.constant:
            cv = self.const_of(d)
            if cv is not NOCONST:
                return Ex(repr(cv), var.type, const=cv, decl=var)
        code = g.ctx.alias(f"{gi.pyname}.{var.name}", var.type, f"g_{gi.name}_{var.name}")
        ex = Ex(
            code,
            var.type,
            store=f"{code} = {{}}",
            decl=var,
            kind="place",
            extra={"ref": f"_AttrRef({gi.pyname}, {var.name!r})"},
        )
        return g.auto_deref(ex)

    def gvl_member(self, g: ExprGen, gi: GvlInfo, name: str, node: Any) -> Ex:
        for d in gi.items:
            if d.var.name.lower() == name.lower():
                return self.gvl_var_ex(g, gi, d)
        raise g.err(node, f"{gi.name} has no variable {name}", "")

    def struct_member(self, t: StructType, name: str) -> Any:
        cur: StructType | None = t
        while cur is not None:
            for m in cur.members:
                if m.name.lower() == name.lower():
                    return m
            nxt = self.types.types.get(cur.extends.lower()) if cur.extends else None
            cur = nxt if isinstance(nxt, StructType) else None
        return None

    def struct_members_all(self, t: StructType) -> list[DeclItem]:
        chain: list[StructType] = []
        cur: StructType | None = t
        while cur is not None:
            chain.append(cur)
            nxt = self.types.types.get(cur.extends.lower()) if cur.extends else None
            cur = nxt if isinstance(nxt, StructType) else None
        out: list[DeclItem] = []
        for s in reversed(chain):
            out.extend(self.struct_units[s.name.lower()][2])
        return out

    def is_same_or_derived(self, a: PouInfo, b: PouInfo) -> bool:
        cur: PouInfo | None = a
        while cur is not None:
            if cur is b:
                return True
            cur = cur.base
        return False

    def derives(self, s: Any, t: Any) -> bool:
        return isinstance(unalias(s), PouType) and derives_from(s, t, self.pous)
