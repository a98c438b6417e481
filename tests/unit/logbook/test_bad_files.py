"""Files a user might hand to the reader by mistake: each gets a LogError that says what to do."""

from __future__ import annotations

from pathlib import Path

import pytest
from mcap.reader import make_reader

from cellctl.errors import LogError
from cellctl.logbook import log_info, read_log, recover


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (None, "no such log"),
        (b"", "not an MCAP file"),
        (b"t_s,fz\n0,1\n", "not an MCAP file"),
        (b"\x89MCAP0\r\n", "truncated"),
        (b"\x89MCAP0\r\n\x01\xff\xff\xff\xff\xff\xff\xff\x7f", "truncated"),
    ],
)
def test_bad_files_are_refused_with_a_hint(
    tmp_path: Path, content: bytes | None, match: str
) -> None:
    path = tmp_path / "x.mcap"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(LogError, match=match):
        read_log(path)


def test_a_directory_is_no_log(tmp_path: Path) -> None:
    with pytest.raises(LogError, match="directory"):
        read_log(tmp_path)


def test_a_corrupt_chunk_is_counted_not_read(pass_log: Path, tmp_path: Path) -> None:
    with pass_log.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    chunk = summary.chunk_indexes[5]
    data = bytearray(pass_log.read_bytes())
    data[chunk.chunk_start_offset + chunk.chunk_length - 10] ^= 0xFF  # in its compressed records
    path = tmp_path / "flipped.mcap"
    path.write_bytes(bytes(data))
    with pytest.raises(LogError, match="CRC"):
        read_log(path)
    info = log_info(path)
    assert info["corrupt_chunks"] == 1
    assert info["samples"] < log_info(pass_log)["samples"]
    fixed = recover(path, tmp_path / "fixed.mcap")
    assert fixed["corrupt_chunks"] == 1 and read_log(fixed["output"]).complete


def test_a_truncated_log_is_readable_on_request(pass_log: Path, tmp_path: Path) -> None:
    data = pass_log.read_bytes()
    path = tmp_path / "cut.mcap"
    path.write_bytes(data[: len(data) - 100])
    log = read_log(path, allow_partial=True)
    assert not log.complete and log.samples.size > 0
