"""Structured Text runtime: loads a TwinCAT PLC project, compiles it to Python, runs it.

``load_project(path) -> Runtime`` is the entry point. The pipeline:
``project`` (the .plcproj, its objects and tasks, parsed by blark; cached by content),
``compiler`` + ``declarations``/``resolve`` (types, constants and variables -> ``model``),
``codegen`` + ``exprs``/``operators``/``stmts``/``calls``/``builtins`` (type-checked Python source
for the whole project, one module), ``runtime`` (exec, tasks, values by path via ``access``,
the memory image from ``image``). ``library`` adds PLC libraries (ST declarations plus Python
implementations); ``lib/*.st`` holds the subsets of Tc2_Standard, Tc2_System, Tc2_Utilities,
Tc2_MC2, Tc2_EtherCAT, Tc3_Module and TcUnit (``stdlibs``, ``tcunit``, ``tcunit_arrays``);
``tcunit_run`` is the ``--tcunit`` runner of ``python -m fakes.softplc``; ``native`` compiles the
generated module with Cython (``load_project(..., backend="native")`` or $SOFTPLC_BACKEND),
after ``cython_src`` has translated it.
"""

from fakes.softplc.errors import PlcLoadError, PlcRuntimeError
from fakes.softplc.library import Library, register_library
from fakes.softplc.runtime import Runtime, load_project

__all__ = [
    "Library",
    "PlcLoadError",
    "PlcRuntimeError",
    "Runtime",
    "load_project",
    "register_library",
]
