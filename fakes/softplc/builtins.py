"""The IEC/TwinCAT standard functions and conversions, compiled inline where possible."""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from fakes.softplc.declarations import AnyType
from fakes.softplc.model import (
    ELEMENTARY,
    ELEMENTARY_ALIASES,
    ArrayType,
    ElementaryKind,
    ReferenceType,
    StringType,
)
from fakes.softplc.operators import once, pure
from fakes.softplc.typesys import (
    BOOL,
    DINT,
    INT,
    LREAL,
    LTIME,
    NOCONST,
    REAL,
    TIME,
    Ex,
    int_bits,
    is_bool,
    is_float,
    is_int,
    is_intlike,
    is_num,
    is_string,
    is_time,
    result_int_type,
    unalias,
    value_range,
    wrap_code,
)

if TYPE_CHECKING:
    from fakes.softplc.exprs import ExprGen

Handler = Callable[["ExprGen", list[Ex], Any], Ex]
BUILTINS: dict[str, Handler] = {}


def builtin(*names: str) -> Callable[[Handler], Handler]:
    def deco(fn: Handler) -> Handler:
        for n in names:
            BUILTINS[n] = fn
        return fn

    return deco


def _nargs(g: ExprGen, args: list[Ex], n: int, node: Any, name: str) -> None:
    if len(args) != n:
        raise g.err(node, f"{name} takes {n} argument(s), got {len(args)}", "")


def _num_arg(g: ExprGen, a: Ex, node: Any, name: str) -> None:
    if not is_num(a.type):
        raise g.err(node, f"{name} of {getattr(a.type, 'name', a.type)}", "needs a number")


def _float_type(a: Ex) -> Any:
    return REAL if unalias(a.type) is REAL else LREAL


_MATH = {
    "SQRT": "_sqrt",
    "EXP": "_exp",
    "LN": "_ln",
    "LOG": "_log10",
    "SIN": "_sin",
    "COS": "_cos",
    "TAN": "_tan",
    "ASIN": "_asin",
    "ACOS": "_acos",
    "ATAN": "_atan",
}


def _math(name: str) -> Handler:
    def h(g: ExprGen, args: list[Ex], node: Any) -> Ex:
        _nargs(g, args, 1, node, name)
        _num_arg(g, args[0], node, name)
        t = _float_type(args[0])
        if name == "SQRT":  # _sqrt inline: NaN below zero, as TwinCAT's SQRT gives
            first, x = once(g.ctx, args[0].code, pure(args[0].code))
            code = f"(_msqrt({x}) if {first} >= 0 else _nan)"
        else:
            code = f"{_MATH[name]}({args[0].code})"
        return Ex(f"_f32({code})" if t is REAL else code, t)

    return h


for _n in _MATH:
    BUILTINS[_n] = _math(_n)


@builtin("ATAN2")
def _atan2(g: ExprGen, args: list[Ex], node: Any) -> Ex:
    _nargs(g, args, 2, node, "ATAN2")
    return Ex(f"_atan2({args[0].code}, {args[1].code})", LREAL)


@builtin("ABS")
def _abs(g: ExprGen, args: list[Ex], node: Any) -> Ex:
    _nargs(g, args, 1, node, "ABS")
    a = args[0]
    _num_arg(g, a, node, "ABS")
    return Ex(f"abs({a.code})", a.type, lit=a.lit, exact=not is_int(a.type))


@builtin("EXPT")
def _expt(g: ExprGen, args: list[Ex], node: Any) -> Ex:
    _nargs(g, args, 2, node, "EXPT")
    for a in args:
        _num_arg(g, a, node, "EXPT")
    t = REAL if unalias(args[0].type) is REAL else LREAL
    code = f"_expt({args[0].code}, {args[1].code})"
    return Ex(f"_f32({code})" if t is REAL else code, t)


def _common(g: ExprGen, args: list[Ex], node: Any, name: str) -> Any:
    t = args[0]
    out = args[0].type
    for a in args[1:]:
        if is_float(out) or is_float(a.type):
            out = LREAL if LREAL in (unalias(out), unalias(a.type)) else REAL
        elif is_intlike(out) and is_intlike(a.type):
            out = result_int_type(t, a)
        elif (is_time(out) and unalias(out) is unalias(a.type)) or (
            is_string(out) and is_string(a.type)
        ):
            pass
        else:
            raise g.err(node, f"{name} of {out.name} and {a.type.name}", "")
        t = Ex("", out)
    return out


@builtin("MIN", "MAX")
def _minmax(g: ExprGen, args: list[Ex], node: Any) -> Ex:
    if len(args) < 2:
        raise g.err(node, "MIN/MAX need at least two arguments", "")
    t = _common(g, args, node, "MIN/MAX")
    fn = "min" if "MIN" in str(node.name).upper() else "max"
    if len(args) == 2:
        code = _min_max(g, fn, args[0].code, args[1].code)
    else:
        code = f"{fn}({', '.join(a.code for a in args)})"
    return Ex(
        code,
        t,
        lit=all(a.lit for a in args),
        exact=all(a.exact for a in args),
    )


def _min_max(g: ExprGen, fn: str, a: str, b: str) -> str:
    """``min(a, b)`` / ``max(a, b)`` inline, deciding as the builtins do: max is b exactly when
    a < b (so a NaN a stays), min is b exactly when a > b; a is evaluated before b, each once."""
    reuse = pure(a) and pure(b)
    a1, a2 = once(g.ctx, a, reuse)
    b1, b2 = once(g.ctx, b, reuse)
    return f"({b2} if {a1} {'>' if fn == 'min' else '<'} {b1} else {a2})"


@builtin("LIMIT")
def _limit(g: ExprGen, args: list[Ex], node: Any) -> Ex:
    _nargs(g, args, 3, node, "LIMIT")
    mn, val, mx = args
    t = _common(g, args, node, "LIMIT")
    code = _min_max(g, "min", _min_max(g, "max", val.code, mn.code), mx.code)
    return Ex(code, t, exact=all(a.exact for a in args))


@builtin("SEL")
def _sel(g: ExprGen, args: list[Ex], node: Any) -> Ex:
    _nargs(g, args, 3, node, "SEL")
    if not is_bool(args[0].type):
        raise g.err(node, "SEL selector must be BOOL", "")
    t = _common(g, args[1:], node, "SEL")
    return Ex(
        f"({args[2].code} if {args[0].code} else {args[1].code})",
        t,
        exact=args[1].exact and args[2].exact,
    )


@builtin("MUX")
def _mux(g: ExprGen, args: list[Ex], node: Any) -> Ex:
    if len(args) < 2:
        raise g.err(node, "MUX needs a selector and values", "")
    if not is_intlike(args[0].type):
        raise g.err(node, "MUX selector must be an integer", "")
    t = _common(g, args[1:], node, "MUX")
    vals = ", ".join(a.code for a in args[1:])
    return Ex(
        f"({vals},)[_ix({args[0].code}, 0, {len(args) - 2})]",
        t,
        exact=all(a.exact for a in args[1:]),
    )


def _shift(name: str) -> Handler:
    def h(g: ExprGen, args: list[Ex], node: Any) -> Ex:
        _nargs(g, args, 2, node, name)
        a, n = args
        if not is_int(a.type) or not is_intlike(n.type):
            raise g.err(node, f"{name} needs an integer/bit-string value and an integer count", "")
        et = int_bits(a.type)
        bits = et.bits
        mask = (1 << bits) - 1
        signed = et.kind is ElementaryKind.SIGNED
        src = f"({a.code} & {mask:#x})" if signed else a.code
        if name == "SHL":
            code = f"(({src} << {n.code}) & {mask:#x})"
        elif name == "SHR":
            code = f"({src} >> {n.code})"
        elif name == "ROL":
            code = f"_rol({src}, {n.code}, {bits})"
        else:
            code = f"_ror({src}, {n.code}, {bits})"
        if signed:
            return Ex(wrap_code(code, et), a.type)
        return Ex(code, a.type)

    return h


for _n in ("SHL", "SHR", "ROL", "ROR"):
    BUILTINS[_n] = _shift(_n)


def _str_arg(g: ExprGen, a: Ex, node: Any, name: str) -> None:
    if not is_string(a.type):
        raise g.err(node, f"{name} needs STRING arguments", "")


@builtin("CONCAT")
def _concat(g: ExprGen, args: list[Ex], node: Any) -> Ex:
    if len(args) < 2:
        raise g.err(node, "CONCAT needs two strings", "")
    for a in args:
        _str_arg(g, a, node, "CONCAT")
    total = sum(unalias(a.type).length for a in args)
    code = "(" + " + ".join(a.code for a in args) + ")"
    if total > 255:
        code = f"{code}[:255]"
    return Ex(code, StringType(min(total, 255)))


@builtin("LEN")
def _len(g: ExprGen, args: list[Ex], node: Any) -> Ex:
    _nargs(g, args, 1, node, "LEN")
    _str_arg(g, args[0], node, "LEN")
    return Ex(f"len({args[0].code})", INT)


@builtin("LEFT", "RIGHT")
def _leftright(g: ExprGen, args: list[Ex], node: Any) -> Ex:
    _nargs(g, args, 2, node, "LEFT/RIGHT")
    _str_arg(g, args[0], node, "LEFT/RIGHT")
    fn = "_left" if str(node.name).upper() == "LEFT" else "_right"
    return Ex(f"{fn}({args[0].code}, {args[1].code})", args[0].type)


@builtin("MID")
def _mid(g: ExprGen, args: list[Ex], node: Any) -> Ex:
    _nargs(g, args, 3, node, "MID")
    _str_arg(g, args[0], node, "MID")
    return Ex(f"_mid({args[0].code}, {args[1].code}, {args[2].code})", args[0].type)


@builtin("FIND")
def _find(g: ExprGen, args: list[Ex], node: Any) -> Ex:
    _nargs(g, args, 2, node, "FIND")
    for a in args:
        _str_arg(g, a, node, "FIND")
    return Ex(f"({args[0].code}.find({args[1].code}) + 1)", INT)


@builtin("INSERT")
def _insert(g: ExprGen, args: list[Ex], node: Any) -> Ex:
    _nargs(g, args, 3, node, "INSERT")
    return Ex(f"_insert({args[0].code}, {args[1].code}, {args[2].code})", StringType(255))


@builtin("DELETE")
def _delete(g: ExprGen, args: list[Ex], node: Any) -> Ex:
    _nargs(g, args, 3, node, "DELETE")
    return Ex(f"_delete({args[0].code}, {args[1].code}, {args[2].code})", args[0].type)


@builtin("REPLACE")
def _replace(g: ExprGen, args: list[Ex], node: Any) -> Ex:
    _nargs(g, args, 4, node, "REPLACE")
    a = ", ".join(x.code for x in args)
    return Ex(f"_replace({a})", StringType(255))


# Tc2_Standard's WSTRING functions: the STRING functions' behaviour on WSTRING(255) values
# (the same parameters); a STRING variable needs STRING_TO_WSTRING first, as in TwinCAT
_WIDE_STRING_ARGS = {"WLEN": 1, "WLEFT": 1, "WRIGHT": 1, "WMID": 1, "WCONCAT": 2, "WINSERT": 2,
                     "WDELETE": 1, "WREPLACE": 2, "WFIND": 2}  # fmt: skip


def _wide(name: str) -> Handler:
    narrow = name[1:]

    def h(g: ExprGen, args: list[Ex], node: Any) -> Ex:
        for a in args[: _WIDE_STRING_ARGS[name]]:
            t = unalias(a.type)
            if not is_string(t):
                raise g.err(node, f"{name} needs WSTRING arguments", "")
            if not t.wide and a.const is NOCONST:
                raise g.err(node, f"{name} of a STRING", f"use {narrow} or STRING_TO_WSTRING")
        if narrow in ("LEFT", "RIGHT"):  # the narrow handler picks its helper by the name
            _nargs(g, args, 2, node, name)
            fn = "_left" if narrow == "LEFT" else "_right"
            ex = Ex(f"{fn}({args[0].code}, {args[1].code})", args[0].type)
        else:
            if name == "WCONCAT" and len(args) != 2:
                raise g.err(node, f"WCONCAT takes 2 argument(s), got {len(args)}", "")
            ex = BUILTINS[narrow](g, args, node)
        if is_string(ex.type):
            keeps = narrow in ("LEFT", "RIGHT", "MID", "DELETE")  # at most the argument's length
            length = unalias(ex.type).length if keeps else 255
            ex = Ex(ex.code, StringType(length, wide=True))
        return ex

    return h


@builtin("SIZEOF")
def _sizeof(g: ExprGen, args: list[Ex], node: Any) -> Ex:
    _nargs(g, args, 1, node, "SIZEOF")
    size = g.pc.size_of(args[0].type, node, g)
    return Ex(repr(size), ELEMENTARY["UDINT"], const=size)


@builtin("LOWER_BOUND", "UPPER_BOUND")
def _bound(g: ExprGen, args: list[Ex], node: Any) -> Ex:
    """LOWER_BOUND(arr, dim) / UPPER_BOUND(arr, dim): the declared bounds, a DINT constant."""
    name = str(node.name).upper()
    _nargs(g, args, 2, node, name)
    from fakes.softplc.model import OpenArrayType

    t = unalias(args[0].type)
    if not isinstance(t, (ArrayType, OpenArrayType)):
        raise g.err(node, f"{name} of a {getattr(t, 'name', t)}", "pass an array")
    ndims = t.ndims if isinstance(t, OpenArrayType) else len(t.dims)
    dim = args[1].const
    if isinstance(dim, bool) or not isinstance(dim, int) or not 1 <= dim <= ndims:
        raise g.err(node, f"{name} dimension {args[1].code}", f"a constant 1..{ndims}")
    side = 0 if name == "LOWER_BOUND" else 1
    if isinstance(t, OpenArrayType):  # ARRAY[*]: the bounds the caller's array has
        return Ex(f"{args[0].code}.dims[{dim - 1}][{side}]", ELEMENTARY["DINT"])
    v = t.dims[dim - 1][side]
    return Ex(repr(v), ELEMENTARY["DINT"], const=v)


@builtin("TIME", "LTIME")
def _now(g: ExprGen, args: list[Ex], node: Any) -> Ex:
    """TIME() / LTIME(): the time at the start of the task cycle, ms (32 bit) / ns (64 bit)."""
    _nargs(g, args, 0, node, str(node.name).upper())
    if str(node.name).upper() == "TIME":
        return Ex("((_rt.task_start_ns // 1000000) & 0xFFFFFFFF)", TIME)
    return Ex("(_rt.task_start_ns & 0xFFFFFFFFFFFFFFFF)", LTIME)


@builtin("TRUNC", "TRUNC_INT")
def _trunc(g: ExprGen, args: list[Ex], node: Any) -> Ex:
    _nargs(g, args, 1, node, "TRUNC")
    _num_arg(g, args[0], node, "TRUNC")
    t = INT if str(node.name).upper() == "TRUNC_INT" else DINT
    return Ex(wrap_code(f"int({args[0].code})", t), t)


def _ref_of(g: ExprGen, a: Ex, node: Any, name: str) -> str:
    if a.kind == "this":
        return "self"
    t = unalias(a.type)
    holder = a.extra.get("ref_holder")
    if holder is not None and not _scalar(t):
        return a.code
    if holder is not None:
        return str(holder.code)
    if not _scalar(t):
        return a.code
    ref = a.extra.get("ref")
    if ref is None:
        raise g.err(
            node,
            f"{name} of {getattr(node, 'name', '')} argument that is not a variable "
            "of an instance, a GVL or an array/struct element",
            "locals of FUNCTIONs and METHODs cannot be referenced here; "
            "move the variable into the FB or a GVL",
        )
    return str(ref)


def _scalar(t: Any) -> bool:
    from fakes.softplc.typesys import is_aggregate, is_interface

    return not (is_aggregate(t) or is_interface(t))


@builtin("ADR")
def _adr(g: ExprGen, args: list[Ex], node: Any) -> Ex:
    from fakes.softplc.model import PointerType

    _nargs(g, args, 1, node, "ADR")
    code = _ref_of(g, args[0], node, "ADR")
    return Ex(code, PointerType(args[0].type), kind="adr")


@builtin("REF")
def _ref(g: ExprGen, args: list[Ex], node: Any) -> Ex:
    _nargs(g, args, 1, node, "REF")
    code = _ref_of(g, args[0], node, "REF")
    return Ex(code, ReferenceType(args[0].type), kind="value")


def _whole_object(g: ExprGen, a: Ex, n: Ex, node: Any, name: str) -> Any:
    """The target type of ``ADR(x)`` when ``n`` is SIZEOF(x): only whole-object memory
    operations have a meaning on the soft PLC's Python objects."""
    from fakes.softplc.model import PointerType

    pt = unalias(a.type)
    if a.kind != "adr" or not isinstance(pt, PointerType):
        raise g.err(node, f"{name} of something other than ADR(variable)",
                    f"write {name}(ADR(x), ..., SIZEOF(x))")  # fmt: skip
    size = g.pc.size_of(pt.target, node, g)
    if n.const is NOCONST or n.const != size:
        raise g.err(node, f"{name} of {n.code} bytes of a {size}-byte variable",
                    "only whole variables (SIZEOF(x)) can be copied or cleared here")  # fmt: skip
    return pt.target


@builtin("MEMSET")
def _memset(g: ExprGen, args: list[Ex], node: Any) -> Ex:
    _nargs(g, args, 3, node, "MEMSET")
    t = _whole_object(g, args[0], args[2], node, "MEMSET")
    if args[1].const != 0:
        raise g.err(node, "MEMSET with a fill byte other than 0", "assign the values instead")
    if _scalar(t):
        zero = (
            "False" if is_bool(t) else ("0.0" if is_float(t) else ("''" if is_string(t) else "0"))
        )
        return Ex(f"({args[0].code}.set({zero}) or 1)", ELEMENTARY["UDINT"])
    return Ex(f"_zero({args[0].code})", ELEMENTARY["UDINT"])


@builtin("MEMCPY", "MEMMOVE")
def _memcpy(g: ExprGen, args: list[Ex], node: Any) -> Ex:
    from fakes.softplc.typesys import same_type

    _nargs(g, args, 3, node, "MEMCPY")
    t = _whole_object(g, args[0], args[2], node, "MEMCPY")
    src = unalias(args[1].type)
    if args[1].kind != "adr" or not same_type(getattr(src, "target", None), t):
        raise g.err(node, "MEMCPY between variables of different types",
                    "assign the variable instead (dst := src)")  # fmt: skip
    if _scalar(t):
        return Ex(f"({args[0].code}.set({args[1].code}.get()) or 1)", ELEMENTARY["UDINT"])
    if isinstance(unalias(t), ArrayType):
        return Ex(f"(_deep_set({args[0].code}, {args[1].code}) or 1)", ELEMENTARY["UDINT"])
    return Ex(f"({args[0].code}._set({args[1].code}) or 1)", ELEMENTARY["UDINT"])


@builtin("__ISVALIDREF")
def _isvalid(g: ExprGen, args: list[Ex], node: Any) -> Ex:
    _nargs(g, args, 1, node, "__ISVALIDREF")
    from fakes.softplc.model import VarSection

    a = args[0]
    holder = a.extra.get("ref_holder")
    if holder is not None:
        return Ex(f"({holder.code} is not None)", BOOL)
    decl = a.decl
    if decl is not None and decl.section is VarSection.IN_OUT:
        if a.extra.get("local"):  # a FUNCTION's or METHOD's: every call must pass a variable
            return Ex("True", BOOL, const=True)
        if a.extra.get("inside"):  # an FB's: bound by a call, unset before the first one
            return Ex(f"(self.{decl.name} is not None)", BOOL)
    raise g.err(node, "__ISVALIDREF of something that is not a REFERENCE or VAR_IN_OUT", "")


_TYPE_NAMES = "|".join(
    sorted([*ELEMENTARY, *ELEMENTARY_ALIASES, "STRING", "WSTRING"], key=len, reverse=True)
)
_CONV_RE = re.compile(rf"^(?:({_TYPE_NAMES})_)?TO_({_TYPE_NAMES})$")


def conversion(name: str) -> Callable[[ExprGen, Ex, Any], Ex] | None:
    m = _CONV_RE.match(name.upper())
    if m is None:
        return None
    src_name, dst_name = m.group(1), m.group(2)
    dst: Any = (
        StringType(255, wide=dst_name == "WSTRING")
        if dst_name in ("STRING", "WSTRING")
        else ELEMENTARY[ELEMENTARY_ALIASES.get(dst_name, dst_name)]
    )

    def conv(g: ExprGen, a: Ex, node: Any) -> Ex:
        if src_name is not None:
            _check_src(g, a, src_name, node, name)
        return convert(g, a, dst, node)

    return conv


def _check_src(g: ExprGen, a: Ex, src: str, node: Any, name: str) -> None:
    src = ELEMENTARY_ALIASES.get(src, src)
    st = unalias(a.type)
    if src in ("STRING", "WSTRING"):
        ok = is_string(st) and st.wide == (src == "WSTRING")
    elif src == "BOOL":
        ok = is_bool(st)
    else:
        want = ELEMENTARY[src]
        if want.kind in (ElementaryKind.SIGNED, ElementaryKind.UNSIGNED):
            ok = is_intlike(st)
        elif want.kind is ElementaryKind.FLOAT:
            ok = is_num(st)
        else:
            ok = is_time(st)
    if not ok and not isinstance(st, AnyType):
        raise g.err(node, f"{name} of a {getattr(st, 'name', st)} value", f"use {st.name}_TO_...")


def convert(g: ExprGen, a: Ex, dst: Any, node: Any) -> Ex:
    s = unalias(a.type)
    if isinstance(dst, StringType):
        return Ex(f"_to_string({a.code}, {_kind_tag(s)!r})", dst)
    k = dst.kind
    if k in (ElementaryKind.SIGNED, ElementaryKind.UNSIGNED):
        if is_string(s):
            return Ex(wrap_code(f"_str_to_int({a.code})", dst), dst)
        if is_bool(s):
            return Ex(f"(1 if {a.code} else 0)", dst)
        if is_float(s):
            return Ex(wrap_code(f"_round_half_away({a.code})", dst), dst)
        rng, srng = value_range(dst), value_range(s)
        if a.const is not NOCONST and rng and rng[0] <= a.const <= rng[1]:
            return Ex(repr(a.const), dst, const=a.const)
        if a.exact and rng and srng and rng[0] <= srng[0] and srng[1] <= rng[1]:
            return Ex(a.code, dst)
        return Ex(wrap_code(a.code, dst), dst)
    if k is ElementaryKind.FLOAT:
        if is_string(s):
            code = f"_str_to_float({a.code})"
        elif is_float(s):
            code = a.code
        else:
            code = f"float({a.code})"
        if dst is REAL and not (unalias(s) is REAL and a.exact):
            code = f"_f32({code})"
        return Ex(code, dst)
    if dst is BOOL:
        if is_string(s):
            return Ex(f"_str_to_bool({a.code})", BOOL)
        if is_bool(s):
            return a
        return Ex(f"({a.code} != 0)", BOOL)
    # TIME, LTIME, DATE, DT, TOD
    if unalias(s) is TIME and dst is LTIME:
        return Ex(f"({a.code} * 1000000)", dst)
    if unalias(s) is LTIME and dst is TIME:
        return Ex(wrap_code(f"({a.code} // 1000000)", dst), dst)
    if is_float(s):
        return Ex(wrap_code(f"_round_half_away({a.code})", dst), dst)
    if is_string(s):
        return Ex(wrap_code(f"_str_to_int({a.code})", dst), dst)
    if is_bool(s):
        return Ex(f"(1 if {a.code} else 0)", dst)
    return Ex(wrap_code(a.code, dst), dst)


def _kind_tag(t: Any) -> str:
    if is_bool(t):
        return "BOOL"
    if is_float(t):
        return "REAL" if t is REAL else "LREAL"
    if t is TIME:
        return "TIME"
    if t is LTIME:
        return "LTIME"
    if is_string(t):
        return "STRING"
    if isinstance(t, ArrayType):
        return "ARRAY"
    return "INT"


for _n in _WIDE_STRING_ARGS:
    BUILTINS[_n] = _wide(_n)
