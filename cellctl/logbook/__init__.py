"""The MCAP logbook: what a pass or a recording leaves behind, readable by Foxglove as is.

``LogWriter`` writes sample rows (``cellctl.samples.SAMPLE_DTYPE``), events and diagnostics;
``read_log``, ``log_info`` and ``recover`` read them back. Any ``LogSink`` (the writer, the live
view, a ``Tee`` of both) takes the same calls. See ``writer``, ``reader`` and ``messages``.
"""

from cellctl.logbook.reader import Event, LogData, log_info, read_log, recover, sample_gaps
from cellctl.logbook.writer import LogSink, LogWriter, Tee

__all__ = [
    "Event",
    "LogData",
    "LogSink",
    "LogWriter",
    "Tee",
    "log_info",
    "read_log",
    "recover",
    "sample_gaps",
]
