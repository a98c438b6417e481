"""The Foxglove layout: built with foxglove-sdk's layout types, and naming only real fields."""

from __future__ import annotations

import json
import re

from cellctl.logbook import messages
from cellctl.logbook.layout import foxglove_layout
from cellctl.samples import SAMPLE_DTYPE
from tests.conftest import REPO

LAYOUT = REPO / "config" / "foxglove" / "cell.json"


def test_the_committed_layout_is_the_generated_one() -> None:
    assert LAYOUT.read_text() == foxglove_layout(), (
        "regenerate: python -m cellctl.logbook.layout > config/foxglove/cell.json"
    )


def test_every_path_names_a_channel_and_a_field_it_has() -> None:
    text = LAYOUT.read_text()
    layout = json.loads(text)
    assert layout["version"] == 1
    paths = re.findall(r'"value": "(/cell/[a-z]+)\.([a-z_]+)"', text)
    assert len(paths) >= 8
    topics = {c.topic for c in messages.CHANNELS}
    state_fields = {"cycle", "t_s", "state", "state_name", "contact"}
    for topic, field in paths:
        assert topic in topics
        fields = set(SAMPLE_DTYPE.names or ()) if topic == "/cell/samples" else state_fields
        assert field in fields, f"{topic}.{field}"
    panels = set(re.findall(r'"panelType": "([A-Za-z0-9]+)"', text))
    assert panels == {"Plot", "StateTransitions", "ThreeDee", "Log"}
