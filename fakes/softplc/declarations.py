"""From blark declarations to the program model: type resolution, constants, variable lists."""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import blark.transform as tf

from fakes.softplc.errors import PlcLoadError
from fakes.softplc.literals import literal_value
from fakes.softplc.model import (
    ELEMENTARY,
    ELEMENTARY_ALIASES,
    AliasType,
    ArrayType,
    DataType,
    ElementaryKind,
    ElementaryType,
    EnumType,
    OpenArrayType,
    PointerType,
    PouType,
    ReferenceType,
    SourceLocation,
    StringType,
    StructType,
    VarDecl,
    VarSection,
)


class AnyType:
    """``ANY`` (and ANY_NUM, ...) in library declarations: accepts a value of any type."""

    name = "ANY"


ANY = AnyType()
_ANY_NAMES = {"ANY", "ANY_NUM", "ANY_REAL", "ANY_INT", "ANY_BIT", "ANY_ELEMENTARY", "ANY_STRING"}


class NotConstant(Exception):
    """An expression that cannot be evaluated at load time."""


@dataclass
class DeclItem:
    """A declared variable plus what the code generator needs beyond the model record."""

    var: VarDecl
    init_node: Any  # blark initial-value node (expression, array/struct initialiser) or None


@dataclass
class FbInitArgs:
    """``fb : FB_X(a, b := 2)``: the arguments of FB_X's FB_init beyond bInitRetains and
    bInCopyCode, as blark nodes (InputParameterAssignment)."""

    params: list[Any]


def loc_of(file: str, node: Any) -> SourceLocation:
    meta = getattr(node, "meta", None)
    return SourceLocation(file, int(getattr(meta, "line", 0) or 0))


def pragma_attributes(texts: list[str]) -> dict[str, str]:
    """``{attribute 'name' := 'value'}`` pragmas -> {name: value}."""
    attrs: dict[str, str] = {}
    for t in texts:
        m = re.match(r"\{\s*attribute\s+'([^']+)'\s*(?::=\s*'([^']*)')?\s*\}", t.strip())
        if m:
            attrs[m.group(1)] = m.group(2) or ""
    return attrs


def comment_text(texts: list[str]) -> str:
    out = []
    for t in texts:
        s = t.strip()
        if s.startswith("//"):
            out.append(s[2:].strip())
        elif s.startswith("(*") and s.endswith("*)"):
            out.append(s[2:-2].strip())
    return " ".join(out)


def meta_comments(node: Any) -> list[str]:
    meta = getattr(node, "meta", None)
    return [str(c) for c in (getattr(meta, "comments", None) or [])]


# TwinCAT's BIT: a BOOL that takes one bit of a STRUCT or FUNCTION_BLOCK, consecutive ones
# packed into bytes (InfoSys "BIT"); the layout tells it apart from BOOL by identity
BIT = AliasType("BIT", ELEMENTARY["BOOL"], comment="one bit of a STRUCT or FUNCTION_BLOCK")
BIT_SECTIONS = frozenset({VarSection.LOCAL, VarSection.INPUT, VarSection.OUTPUT})
BIT_HINT = (
    "BIT is allowed only for single members of a STRUCT or variables of a FUNCTION_BLOCK "
    "(TwinCAT packs consecutive ones into bytes); use BOOL here"
)


class TypeTable:
    """Resolves type names and specifications to model types, case-insensitively."""

    def __init__(self, library_names: set[str]) -> None:
        self.types: dict[str, DataType] = {}
        self.library_names = {n.lower() for n in library_names}
        self.const_lookup: Callable[[str, str | None], Any] | None = None
        self.missing_libs: list[str] = []  # referenced libraries nobody provides

    def add(self, name: str, t: DataType, loc: SourceLocation | None) -> None:
        key = name.lower()
        if key in self.types:
            raise PlcLoadError(loc, f"type {name} is declared twice", "rename one of them")
        self.types[key] = t

    def named(self, name: str, loc: SourceLocation | None) -> DataType | AnyType:
        raw = str(name)
        up = raw.upper()
        if "." in raw:
            ns, _, rest = raw.partition(".")
            if ns.lower() in self.library_names or ns.upper() in ("TC2_STANDARD", "TC2_SYSTEM"):
                return self.named(rest, loc)
        up = ELEMENTARY_ALIASES.get(up, up)
        if up == "BIT":
            return BIT
        if up in ELEMENTARY:
            return ELEMENTARY[up]
        if up in ("STRING", "WSTRING"):
            return StringType(80, wide=up == "WSTRING")
        if up in _ANY_NAMES:
            return ANY
        if up in ("WCHAR", "CHAR", "LDATE", "LDT", "LTOD", "__UXINT", "__XINT"):
            raise PlcLoadError(loc, f"type {raw} is not supported by the soft PLC", "use STRING")
        t = self.types.get(raw.lower())
        if t is None:
            from fakes.softplc.libnames import missing_library_hint

            lib_hint = missing_library_hint(raw)
            if lib_hint is not None:
                raise PlcLoadError(loc, f"unknown type {raw}", lib_hint)
            hint = "declare it in a DUT or check the library references"
            if self.missing_libs:
                hint += f" (the soft PLC lacks {', '.join(self.missing_libs)})"
            raise PlcLoadError(loc, f"unknown type {raw}", hint)
        return t

    def const_int(self, node: Any, loc: SourceLocation) -> int:
        v = self.const_value(node, loc)
        if isinstance(v, bool) or not isinstance(v, int):
            raise PlcLoadError(loc, f"{node} is not an integer constant", "use a literal")
        return v

    def const_value(self, node: Any, loc: SourceLocation) -> Any:
        try:
            return const_eval(node, self.const_lookup)
        except NotConstant as exc:
            from fakes.softplc.libnames import missing_library_hint

            lib_hint = missing_library_hint(str(exc))
            if lib_hint is not None:  # a library's constant, e.g. an array bound
                raise PlcLoadError(loc, f"unknown name {exc}", lib_hint) from exc
            raise PlcLoadError(
                loc, f"{node} is not a constant expression ({exc})", "use literals or CONSTANTs"
            ) from exc

    def spec(self, node: Any, loc: SourceLocation) -> DataType | AnyType:
        """Resolve any blark type specification / initialisation node to a type."""
        if isinstance(node, (tf.TypeInitialization, tf.StringTypeInitialization)):
            return self.spec(node.spec, loc)
        if isinstance(node, tf.SimpleSpecification):
            return self.spec(node.type, loc)
        if isinstance(node, tf.StringTypeSpecification):
            kind = str(node.type_name).upper()
            if kind not in ("STRING", "WSTRING"):
                raise PlcLoadError(loc, f"{node.type_name} is not supported", "use STRING")
            if node.length is None:
                return StringType(80, wide=kind == "WSTRING")
            ln = node.length.length
            inner = getattr(ln, "expr", None) or getattr(ln, "expression", None) or ln
            return StringType(self.const_int(inner, loc), wide=kind == "WSTRING")
        if isinstance(node, tf.IndirectSimpleSpecification):
            target = self.spec(node.type, loc)
            return self._indirect(node.indirection, target, loc)
        if isinstance(node, tf.DataType):
            target = self.spec(node.type_name, loc)
            return self._indirect(node.indirection, target, loc)
        if isinstance(node, (tf.SubrangeTypeInitialization,)):
            return self._indirect(node.indirection, self.spec(node.spec, loc), loc)
        if isinstance(node, tf.SubrangeSpecification):
            return self.named(str(node.type_name), loc)
        if isinstance(node, tf.ArrayTypeInitialization):
            return self._indirect(node.indirection, self.spec(node.spec, loc), loc)
        if isinstance(node, tf.ArraySpecification):
            dims: list[tuple[int, int]] = []
            if not any(isinstance(sr, tf.PartialSubrange) for sr in node.subranges):
                elem0 = self.spec(node.type, loc)
                if isinstance(elem0, AnyType):
                    raise PlcLoadError(loc, "ARRAY[*] OF ANY", "give a concrete element type")
                return OpenArrayType(elem0, len(node.subranges))
            for sr in node.subranges:
                if not isinstance(sr, tf.PartialSubrange):
                    raise PlcLoadError(loc, "ARRAY with both * and bounds", "give all bounds")
                lo, hi = self.const_int(sr.start, loc), self.const_int(sr.stop, loc)
                if hi < lo:
                    raise PlcLoadError(loc, f"array bounds {lo}..{hi} are reversed", "")
                dims.append((lo, hi))
            elem = self.spec(node.type, loc)
            if isinstance(elem, AnyType):
                raise PlcLoadError(loc, "ARRAY OF ANY", "give a concrete element type")
            if elem is BIT:
                raise PlcLoadError(loc, "ARRAY OF BIT", BIT_HINT)
            return ArrayType(elem, dims)
        if isinstance(node, tf.InitializedStructure):
            return self.named(str(node.name), loc)
        if isinstance(node, tf.EnumeratedTypeInitialization):
            if node.spec.values:
                raise PlcLoadError(loc, "inline enumeration", "declare the ENUM as a DUT")
            return self._indirect(node.indirection, self.named(str(node.spec.type_name), loc), loc)
        if isinstance(node, tf.FunctionCall):
            raise PlcLoadError(loc, "FB instance with FB_init arguments", "not supported")
        if hasattr(node, "type") and isinstance(node, str):
            return self.named(str(node), loc)
        if isinstance(node, str):
            return self.named(node, loc)
        raise PlcLoadError(loc, f"unsupported type specification {type(node).__name__}", "")

    def _indirect(
        self, ind: Any, target: DataType | AnyType, loc: SourceLocation
    ) -> DataType | AnyType:
        if ind is None or not ind.is_indirect:
            return target
        if isinstance(target, AnyType):
            raise PlcLoadError(loc, "POINTER/REFERENCE TO ANY", "not supported")
        if target is BIT:
            raise PlcLoadError(loc, "POINTER/REFERENCE TO BIT", BIT_HINT)
        t: DataType = target
        for _ in range(ind.pointer_depth):
            t = PointerType(t)
        if ind.reference:
            t = ReferenceType(t)
        return t


SIZEOF_QUALIFIER = "__SIZEOF__"


def const_eval(node: Any, lookup: Callable[[str, str | None], Any] | None) -> Any:
    """Evaluate a constant expression (literals, operators, CONSTANT variables, enum values)."""
    if isinstance(node, tf.Literal):
        return literal_value(node)[0]
    if isinstance(node, (tf.ParenthesizedExpression,)):
        return const_eval(node.expr, lookup)
    if isinstance(node, tf.UnaryOperation):
        v = const_eval(node.expr, lookup)
        op = str(node.op).upper()
        if op == "-":
            return -v
        if op == "NOT":
            return (not v) if isinstance(v, bool) else ~v
        return v
    if isinstance(node, tf.BinaryOperation):
        a, b = const_eval(node.left, lookup), const_eval(node.right, lookup)
        op = str(node.op).upper()
        if isinstance(a, bool) or isinstance(b, bool):
            if op in ("AND", "AND_THEN"):
                return a and b
            if op in ("OR", "OR_ELSE"):
                return a or b
            if op == "XOR":
                return a != b
        return _binop(op, a, b)
    if isinstance(node, tf.SimpleVariable) and lookup is not None:
        return lookup(str(node.name), None)
    if (
        isinstance(node, tf.MultiElementVariable)
        and lookup is not None
        and len(node.elements) == 1
        and isinstance(node.elements[0], tf.FieldSelector)
    ):
        return lookup(str(node.elements[0].field.name), str(node.name.name))
    if (
        isinstance(node, tf.FunctionCall)
        and str(node.name).upper() == "SIZEOF"
        and len(node.parameters) == 1
        and lookup is not None
    ):  # SIZEOF(type) in a constant: asked of the lookup as the pseudo-qualifier __SIZEOF__
        arg = node.parameters[0].value
        if isinstance(arg, tf.SimpleVariable):
            return lookup(str(arg.name), SIZEOF_QUALIFIER)
    if isinstance(node, tf.EnumeratedValue) and lookup is not None:
        name = str(node.name)
        if "." in name:
            q, _, n = name.rpartition(".")
            return lookup(n, q)
        return lookup(name, str(node.type_name) if node.type_name else None)
    raise NotConstant(type(node).__name__)


def _binop(op: str, a: Any, b: Any) -> Any:
    if op == "+":
        return a + b
    if op == "-":
        return a - b
    if op == "*":
        return a * b
    if op == "/":
        if isinstance(a, int) and isinstance(b, int):
            if b == 0:
                raise NotConstant("division by zero")
            q = abs(a) // abs(b)
            return q if (a >= 0) == (b >= 0) else -q
        return a / b
    if op == "MOD":
        r = abs(a) % abs(b)
        return r if a >= 0 else -r
    if op == "AND":
        return a & b
    if op == "OR":
        return a | b
    if op == "XOR":
        return a ^ b
    cmp = {
        "=": a == b,
        "<>": a != b,
        "<": a < b,
        ">": a > b,
        "<=": a <= b,
        ">=": a >= b,
    }
    if op in cmp:
        return cmp[op]
    raise NotConstant(op)


def int_range(t: ElementaryType) -> tuple[int, int]:
    if t.kind is ElementaryKind.SIGNED:
        h = 1 << (t.bits - 1)
        return -h, h - 1
    return 0, (1 << t.bits) - 1


SECTION_OF = {
    "VAR_INPUT": VarSection.INPUT,
    "VAR_OUTPUT": VarSection.OUTPUT,
    "VAR_IN_OUT": VarSection.IN_OUT,
    "VAR": VarSection.LOCAL,
    "VAR_TEMP": VarSection.TEMP,
    "VAR_STAT": VarSection.STAT,
    "VAR_GLOBAL": VarSection.GLOBAL,
    "VAR_INST": VarSection.INST,
    "VAR_EXTERNAL": VarSection.GLOBAL,
}


def item_parts(item: Any) -> tuple[list[tuple[str, str | None]], Any, Any]:
    """(names with locations, type node, initial value node) of one declaration item."""
    names: list[tuple[str, str | None]]
    if isinstance(item, tf.GlobalVariableDeclaration):
        loc = item.spec.location
        names = [(str(v), str(loc.value) if loc is not None else None) for v in item.spec.variables]
        init = item.init
    elif isinstance(item, tf.FunctionBlockNameDeclaration):
        return [(str(v), None) for v in item.variables], str(item.spec), item.init
    elif isinstance(item, (tf.IncompleteLocatedVariableDeclaration, tf.LocatedVariableDeclaration)):
        loc = item.location
        names = [(str(item.name.name), str(getattr(loc, "value", loc)))]
        init = item.init
    elif isinstance(item, tf.UnionElementDeclaration):  # a type, never an initial value
        return [(str(item.name), None)], item.spec, None
    elif isinstance(item, tf.EdgeDeclaration):
        raise PlcLoadError(None, "R_EDGE/F_EDGE input declarations", "use R_TRIG/F_TRIG")
    else:
        names = []
        for dv in item.variables:
            loc = dv.location
            names.append((str(dv.variable.name), str(loc.value) if loc is not None else None))
        init = item.init
    if isinstance(init, tf.InitializedStructure):
        return names, init, init.init
    if isinstance(init, tf.FunctionCall):  # fb : FB_X(3): arguments for FB_X's FB_init
        params = list(init.parameters or [])  # FB_X() has none: a plain instance
        return names, init, FbInitArgs(params) if params else None
    params = [p for p in getattr(getattr(init, "spec", None), "init_parameters", None) or [] if p]
    if params:  # (blark reads FB_X() as one None parameter: a plain instance)
        return names, init, FbInitArgs(params)
    value = getattr(init, "value", None)
    return names, init, value


def build_vars(
    block_items: list[Any],
    section: VarSection,
    constant: bool,
    types: TypeTable,
    file: str,
    comments: dict[int, list[str]],
) -> list[DeclItem]:
    out: list[DeclItem] = []
    for item in block_items:
        loc = loc_of(file, item)
        try:
            names, tnode, init = item_parts(item)
        except PlcLoadError as exc:
            raise PlcLoadError(loc, exc.construct, exc.hint) from exc
        t = types.spec(tnode, loc)
        if t is BIT and section not in BIT_SECTIONS:
            raise PlcLoadError(loc, f"{names[0][0]} : BIT in {section.value}", BIT_HINT)
        texts = meta_comments(item) + comments.get(loc.line, [])
        attrs = pragma_attributes(texts)
        comment = comment_text(comments.get(loc.line, []) or meta_comments(item))
        for name, at in names:
            var = VarDecl(
                name=name,
                type=t,  # type: ignore[arg-type]  # ANY only in library signatures
                section=section,
                constant=constant,
                location=at,
                comment=comment,
                attributes=dict(attrs),
                source=loc,
            )
            if isinstance(t, OpenArrayType) and section is not VarSection.IN_OUT:
                raise PlcLoadError(loc, f"{name} : {t.name} outside VAR_IN_OUT",
                                   "ARRAY[*] is for VAR_IN_OUT parameters")  # fmt: skip
            out.append(DeclItem(var, init))
    return out


def block_section(block: Any) -> tuple[VarSection, bool]:
    header = block.block_header
    attrs = getattr(block, "attrs", None)
    constant = bool(attrs is not None and "CONSTANT" in str(attrs).upper())
    if isinstance(block, tf.GlobalVariableDeclarations):
        return VarSection.GLOBAL, constant
    return SECTION_OF.get(header, VarSection.LOCAL), constant


def pou_vars(
    decls: list[Any], types: TypeTable, file: str, comments: dict[int, list[str]]
) -> list[DeclItem]:
    out: list[DeclItem] = []
    for block in decls or []:
        section, constant = block_section(block)
        if isinstance(block, tf.ExternalVariableDeclarations):
            continue  # VAR_EXTERNAL only re-declares globals that are visible anyway
        if isinstance(block, tf.AccessDeclarations):
            raise PlcLoadError(loc_of(file, block), "VAR_ACCESS", "not supported")
        out.extend(build_vars(block.items, section, constant, types, file, comments))
    return out


def struct_or_fb_attrs(node: Any, comments: dict[int, list[str]]) -> dict[str, str]:
    """The pragmas blark attaches to a declaration (those written just before it)."""
    del comments
    return pragma_attributes(meta_comments(node))


def pack_mode(attrs: dict[str, str]) -> int | None:
    v = attrs.get("pack_mode")
    return int(v) if v and v.strip().isdigit() else None


__all__ = [
    "ANY",
    "AliasType",
    "AnyType",
    "DeclItem",
    "EnumType",
    "NotConstant",
    "PouType",
    "StructType",
    "TypeTable",
    "block_section",
    "build_vars",
    "const_eval",
    "int_range",
    "loc_of",
    "pack_mode",
    "pou_vars",
]
