"""PLC libraries: ST declarations plus optional Python implementations.

A TwinCAT project references libraries with ``<PlaceholderReference Include="Tc2_Standard">``.
The soft PLC resolves each reference by name (case-insensitively) to a ``Library``: ST text that
declares its types, global lists, FUNCTIONs and FUNCTION_BLOCKs (with or without bodies), and
Python callables for the POUs whose bodies are not written in ST.

Example (a function and a function block implemented in Python)::

    from fakes.softplc.library import Library, register_library

    lib = Library("My_Lib", sources=[("my_lib.st", '''
    FUNCTION F_Twice : DINT
    VAR_INPUT
        nIn : DINT;
    END_VAR
    END_FUNCTION

    FUNCTION_BLOCK FB_Count
    VAR_INPUT
        bStep : BOOL;
    END_VAR
    VAR_OUTPUT
        nCount : UDINT;
    END_VAR
    END_FUNCTION_BLOCK
    ''')])

    @lib.function("F_Twice")
    def _twice(n_in: int) -> int:      # inputs positionally, in declaration order
        return 2 * n_in                # the compiler wraps the result to DINT

    @lib.function_block("FB_Count", context=True)
    def _count(ctx, inst) -> None:     # ctx: the Runtime (time_ns, cycle_count, ...)
        if inst.bStep:
            inst.nCount += 1

    register_library(lib)              # or: load_project(path, libraries=[lib])

Calling conventions of the Python side:
- FUNCTION: called with the VAR_INPUT then VAR_IN_OUT values positionally, returns the function
  value; when the function declares VAR_OUTPUT or VAR_IN_OUT variables it returns a tuple
  ``(value, *outputs, *in_outs)`` in declaration order. Values follow ``model.py``'s
  representation; inputs declared ``ANY`` receive whatever value the caller passes.
- FUNCTION_BLOCK body: called with the instance (attributes named as declared) after the
  caller's inputs are stored; it sets outputs on the instance.
- METHOD of a library FB: register as ``"FB_Name.Method"``; called with the instance and the
  inputs, returns like a FUNCTION.
- ``context=True`` passes the running ``Runtime`` first (``time_ns``, ``cycle_count``,
  ``current_task_index``, ``library_state(name)`` -> a dict kept per runtime and library).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

PyImpl = Callable[..., Any]


@dataclass
class Library:
    """One PLC library: ST declaration text plus Python implementations by POU name."""

    name: str
    sources: list[tuple[str, str]] = field(default_factory=list)  # (file name, ST text)
    functions: dict[str, PyImpl] = field(default_factory=dict)  # FUNCTION / "FB.Method"
    function_blocks: dict[str, PyImpl] = field(default_factory=dict)  # FB bodies
    context: set[str] = field(default_factory=set)  # names whose callable takes the Runtime
    aliases: list[str] = field(default_factory=list)  # other names the library answers to

    def function(self, name: str, *, context: bool = False) -> Callable[[PyImpl], PyImpl]:
        """Decorator: the Python implementation of FUNCTION ``name`` (or ``"FB.Method"``)."""

        def deco(fn: PyImpl) -> PyImpl:
            self.functions[name.lower()] = fn
            if context:
                self.context.add(name.lower())
            return fn

        return deco

    def function_block(self, name: str, *, context: bool = False) -> Callable[[PyImpl], PyImpl]:
        """Decorator: the Python body of FUNCTION_BLOCK ``name``."""

        def deco(fn: PyImpl) -> PyImpl:
            self.function_blocks[name.lower()] = fn
            if context:
                self.context.add(name.lower())
            return fn

        return deco

    def add_source_file(self, path: str | Path) -> None:
        p = Path(path)
        self.sources.append((p.name, p.read_text(encoding="utf-8")))

    def impl_for(self, name: str) -> PyImpl | None:
        key = name.lower()
        return self.functions.get(key) or self.function_blocks.get(key)

    def wants_context(self, name: str) -> bool:
        return name.lower() in self.context


LibraryFactory = Callable[[], Library]
_REGISTRY: dict[str, Library | LibraryFactory] = {}


def register_library(lib: Library | LibraryFactory, name: str | None = None) -> None:
    """Make a library available to every ``load_project`` by its name (and aliases).

    Pass a factory (a callable returning a new ``Library``) when the library keeps Python state
    that must not be shared between runtimes.
    """
    if isinstance(lib, Library):
        names = [lib.name, *lib.aliases]
    else:
        if name is None:
            name = lib().name
        names = [name]
    for n in names:
        _REGISTRY[n.lower()] = lib


def resolve_library(name: str) -> Library | None:
    """A fresh or shared Library for a placeholder name, or None when none is registered."""
    entry = _REGISTRY.get(name.lower())
    if entry is None:
        return None
    return entry if isinstance(entry, Library) else entry()


def registered_names() -> list[str]:
    return sorted(_REGISTRY)
