"""The supervisor's errors: one root, subclasses a caller can tell apart, actionable messages.

Every error that reaches the command line is a ``CellError``: the CLI prints its message as one
line on stderr and exits with status 2 (``--debug`` shows the traceback). Anything else is a bug.
"""

from __future__ import annotations


class CellError(Exception):
    """Root of the supervisor's errors; the message says what is wrong and what to do."""


class UserError(CellError):
    """Bad input from the user: arguments, files, configuration."""


class ConfigError(UserError):
    """A configuration file (cell.yaml, a preset) is missing or malformed."""


class LogError(UserError):
    """An MCAP log cannot be read, written or recovered."""
