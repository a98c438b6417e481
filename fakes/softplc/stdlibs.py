"""The libraries every project gets: Tc2_Standard and Tc2_System (ST text in ``lib/``)."""

from __future__ import annotations

from importlib import resources
from typing import Any

from fakes.softplc.library import Library


def _lib_text(name: str) -> str:
    return resources.files("fakes.softplc").joinpath("lib", name).read_text(encoding="utf-8")


def _task_index(rt: Any) -> int:
    return int(rt.current_task_index)


def builtin_libraries() -> list[Library]:
    std = Library(
        "Tc2_Standard",
        sources=[("tc2_standard.st", _lib_text("tc2_standard.st"))],
        aliases=["Standard"],
    )
    system = Library("Tc2_System", sources=[("tc2_system.st", _lib_text("tc2_system.st"))])
    system.function("GETCURTASKINDEXEX", context=True)(_task_index)
    return [std, system]
