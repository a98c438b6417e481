"""Structured Text runtime: loads a TwinCAT PLC project, compiles it to Python, runs it."""
