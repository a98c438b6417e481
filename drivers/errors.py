"""The drivers' errors: device-level failures with the device's own code.

The supervisor's CLI prints them as one line like its own errors; ``code`` is the ADS result
code (or 0 where the failure is not an ADS one).
"""

from __future__ import annotations


class DeviceError(Exception):
    """Root of the drivers' errors; the message says what failed and what to check."""

    def __init__(self, message: str, code: int = 0) -> None:
        super().__init__(message)
        self.code = code


class AdsError(DeviceError):
    """The target refused a request, or a name or value does not fit the PLC's declarations."""


class AdsConnectionError(AdsError):
    """The link to the target is down: connection refused or dropped, timeout, no route."""
