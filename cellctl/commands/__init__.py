"""The ``cellctl`` commands: one module per group, each with ``ORDER`` and ``register(subparsers)``.

A command module adds its sub-parsers with ``register`` and sets ``func`` on each: a function
``(args: argparse.Namespace) -> int`` that returns the exit status (0 ok, 1 the operation failed,
e.g. a fault or reject) and raises ``cellctl.errors.CellError`` for anything a user must fix (the
CLI prints it in one line and exits 2). ``--json`` output goes to stdout, nothing else does.
Modules are found in this package and registered by ``ORDER`` (their place in ``--help``).
"""

from __future__ import annotations

import importlib
import pkgutil
from types import ModuleType


def command_modules() -> list[ModuleType]:
    """Every command module of this package, in ``ORDER``."""
    modules = [
        importlib.import_module(f"{__name__}.{info.name}")
        for info in pkgutil.iter_modules(__path__)
        if not info.name.startswith("_")
    ]
    return sorted(modules, key=lambda m: (getattr(m, "ORDER", 100), m.__name__))
