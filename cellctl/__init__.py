"""Supervisor of the machining cell: parameters, modes, passes, streams, logs, deploy."""
