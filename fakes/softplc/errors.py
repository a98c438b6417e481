"""Errors of the soft PLC: load-time (the project is rejected) and run-time (a cycle faulted)."""

from __future__ import annotations

from fakes.softplc.model import SourceLocation


class PlcLoadError(Exception):
    """The project cannot be loaded: a syntax or semantic error, or an unsupported construct.

    The message always names ``file:line``, the construct, and what to do about it.
    """

    def __init__(self, location: SourceLocation | None, construct: str, hint: str = "") -> None:
        where = str(location) if location is not None else "<project>"
        message = f"{where}: {construct}"
        if hint:
            message += f" ({hint})"
        super().__init__(message)
        self.location = location
        self.construct = construct
        self.hint = hint


class PlcRuntimeError(Exception):
    """A cycle faulted (TwinCAT would raise an exception and stop the PLC): e.g. an array index
    out of bounds, an integer division by zero, a dereference of an invalid reference."""

    def __init__(self, message: str, location: SourceLocation | None = None) -> None:
        where = f"{location}: " if location is not None else ""
        super().__init__(f"{where}{message}")
        self.location = location
