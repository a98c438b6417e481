"""Writing measured values into ``config/cell.yaml``, keeping the file as people wrote it.

``set_target_fields`` replaces (or adds) ``key: value`` lines inside one target's block of the
file, leaving every other line, comment and the order as they are, then checks the result before
it replaces the file: the edited text must read back with exactly the new values and must load as
a cell configuration (``cellctl.config``); only then is it written, through a temporary file and
a rename, so a failure leaves the old file whole. Touches only that file (and its temporary).
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from cellctl.config import load_cell_config
from cellctl.errors import ConfigError

_TARGETS = re.compile(r"^targets:\s*(#.*)?$")
_KEY = re.compile(r"^(?P<indent>\s+)(?P<key>[A-Za-z0-9_.-]+):(?P<rest>.*?)(?P<comment>\s+#.*)?$")


def yaml_value(value: Any) -> str:
    """A scalar or a flat list in YAML flow style (numbers as Python writes them)."""
    if isinstance(value, list | tuple):
        return "[" + ", ".join(yaml_value(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    return str(value)


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip(" "))


def _is_content(line: str) -> bool:
    stripped = line.strip()
    return bool(stripped) and not stripped.startswith("#")


def _block(lines: list[str], target: str, path: Path) -> tuple[int, int, int]:
    """(first line, end line, key indentation) of the target's block under ``targets:``."""
    start = next((i for i, line in enumerate(lines) if _TARGETS.match(line)), None)
    if start is None:
        raise ConfigError(f"{path}: no 'targets:' section to write into")
    head = None
    child_indent = None
    for i in range(start + 1, len(lines)):
        line = lines[i]
        if not _is_content(line):
            continue
        if _indent(line) == 0:
            break
        if child_indent is None:
            child_indent = _indent(line)
        m = _KEY.match(line.rstrip("\n"))
        if m and _indent(line) == child_indent and m["key"] == target:
            if m["rest"].strip():
                raise ConfigError(
                    f"{path}: targets.{target} is written on one line; write its fields one per "
                    "line (block style) so they can be updated"
                )
            head = i
            break
    if head is None or child_indent is None:
        raise ConfigError(
            f"{path}: no target {target!r} in it to write the measurement into "
            f"(add targets.{target} first; see the comments at the top of config/cell.yaml)"
        )
    end = head + 1
    key_indent = child_indent + 2
    found_indent = False
    for i in range(head + 1, len(lines)):
        if not _is_content(lines[i]):
            continue
        if _indent(lines[i]) <= child_indent:
            break
        if not found_indent:
            key_indent, found_indent = _indent(lines[i]), True
        end = i + 1
    return head, end, key_indent


def updated_text(text: str, target: str, values: Mapping[str, Any], path: Path) -> str:
    """``text`` with ``values`` set in ``targets.<target>`` (comments and order kept)."""
    lines = text.splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines[-1] += "\n"
    head, end, key_indent = _block(lines, target, path)
    pending = dict(values)
    for i in range(head + 1, end):
        m = _KEY.match(lines[i].rstrip("\n"))
        if m and _indent(lines[i]) == key_indent and m["key"] in pending:
            value = yaml_value(pending.pop(m["key"]))
            lines[i] = f"{m['indent']}{m['key']}: {value}{m['comment'] or ''}\n"
    added = [f"{' ' * key_indent}{k}: {yaml_value(v)}\n" for k, v in pending.items()]
    return "".join(lines[:end] + added + lines[end:])


def set_target_fields(path: Path, target: str, values: Mapping[str, Any]) -> None:
    """Set ``values`` in ``targets.<target>`` of the cell configuration file ``path``."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read it: {exc.strerror or exc}") from None
    new = updated_text(text, target, values, path)
    data = yaml.safe_load(new)
    written = (data.get("targets") or {}).get(target) or {}
    for key, value in values.items():
        want = list(value) if isinstance(value, tuple) else value
        if written.get(key) != want:
            raise ConfigError(f"{path}: could not set targets.{target}.{key} (the file's layout)")
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.write_text(new, encoding="utf-8")
        load_cell_config(tmp)  # the whole file still loads, with the new values checked
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
