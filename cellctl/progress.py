"""Progress of a pass or a recording: a rewritten line on a terminal, plain log lines otherwise."""

from __future__ import annotations

import sys
import time
from collections.abc import Mapping
from typing import Any, TextIO

import structlog

from cellctl.stream import SampleStream

log = structlog.get_logger(__name__)
PLAIN_PERIOD_S = 1.0


def status_line(status: Mapping[str, Any], stream: SampleStream | None, elapsed_s: float) -> str:
    """``APPROACH  z 42.10 mm  Fn 0.12 N  k 19163 N/m  3.2 s  samples 3201  lost 0``."""
    parts = [
        f"{status.get('eState', '?'):<9}",
        f"z {float(status.get('fPosZ', 0.0)) * 1e3:8.2f} mm",
        f"Fn {float(status.get('fForceNormal', 0.0)):6.2f} N",
        f"k {float(status.get('fStiffness', 0.0)):7.0f} N/m",
        f"{elapsed_s:6.1f} s",
    ]
    if stream is not None:
        parts += [f"samples {stream.received}", f"lost {stream.lost}"]
    if status.get("eFault", "NONE") != "NONE":
        parts.append(f"fault {status['eFault']}")
    return "  ".join(parts)


class TerminalProgress:
    """A status line rewritten in place on a TTY; a log line a second when piped."""

    def __init__(self, out: TextIO | None = None) -> None:
        self.out = out or sys.stderr
        self.tty = self.out.isatty()
        self._last_plain = 0.0
        self._width = 0

    def update(
        self, status: Mapping[str, Any], stream: SampleStream | None, elapsed_s: float
    ) -> None:
        line = status_line(status, stream, elapsed_s)
        if self.tty:
            self.out.write("\r" + line.ljust(self._width))
            self.out.flush()
            self._width = len(line)
            return
        now = time.monotonic()
        if now - self._last_plain >= PLAIN_PERIOD_S:
            self._last_plain = now
            log.info("progress", status=line)

    def done(self) -> None:
        if self.tty and self._width:
            self.out.write("\n")
            self.out.flush()
