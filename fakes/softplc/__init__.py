"""Structured Text runtime: loads a TwinCAT PLC project, compiles it to Python, runs it."""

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
