"""scripts/build_boot.ps1 (Windows, cannot run here) and cellctl/bootproject.py share one format.

The script is checked for the same manifest name, format tag, version pattern and entry keys as
the Python side, so that a change on one side without the other fails here.
"""

from __future__ import annotations

import re

from cellctl import bootproject
from tests.conftest import REPO

SCRIPT = (REPO / "scripts" / "build_boot.ps1").read_text(encoding="utf-8")


def test_same_manifest_name_and_format() -> None:
    assert f'"{bootproject.MANIFEST_NAME}"' in SCRIPT
    assert f'format          = "{bootproject.FORMAT}"' in SCRIPT


def test_same_version_pattern() -> None:
    m = re.search(r"'\(\?m\)(.*?)'\)", SCRIPT)
    assert m, "the script's sVersion pattern is not where this test expects it"
    ps_pattern = m.group(1).replace("''", "'")  # PowerShell doubles ' inside '...'
    assert ps_pattern == bootproject._VERSION_DECL.pattern


def test_same_entry_keys_and_path_rules() -> None:
    for key in ("path", "size", "sha256", "project", "project_version", "created_utc", "tool"):
        assert re.search(rf"^\s*{key}\s+=", SCRIPT, re.M), f"the script writes no {key}"
    assert ".Replace('\\', '/')" in SCRIPT  # "/"-separated paths
    assert ".ToLowerInvariant()" in SCRIPT  # lower-case hex digests
    assert "UTF8Encoding $false" in SCRIPT  # UTF-8 (the reader also accepts a BOM)
