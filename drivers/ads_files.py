"""The ADS file service of a TwinCAT system service (AMS port 10000): files on the target.

TwinCAT's system service lets an ADS client open, read, write, close, delete, rename and list
files on the target (index groups SYSTEMSERVICE_FOPEN 120, FCLOSE 121, FREAD 122, FWRITE 123,
FDELETE 131, FRENAME 132, FFILEFIND 133, RMDIR 139; ``fakes.ads.files`` documents the requests).
Names are relative to a path root (2: the boot project folder, ``C:\\TwinCAT\\3.1\\Boot`` on a
CX) and sent with Windows separators. Built on an ``AdsSession`` opened on port 10000 without
symbols; knows nothing about boot projects or the cell. Every failure is the session's
``AdsError`` (with the ADS code), its message naming the file.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from drivers.ads_session import AdsSession
from drivers.errors import AdsError

FOPEN, FCLOSE, FREAD, FWRITE = 120, 121, 122, 123
FDELETE, FRENAME, FFILEFIND, RMDIR = 131, 132, 133, 139
FOPEN_READ, FOPEN_WRITE, FOPEN_BINARY, FOPEN_ENSURE_DIR = 0x01, 0x02, 0x10, 0x40
FOPEN_OVERWRITE = 0x100
PATH_GENERIC, PATH_BOOTPRJ, PATH_BOOTDATA = 1, 2, 3
NOT_FOUND = 0x70C  # ADSERR_DEVICE_NOTFOUND: no such file, or the end of a listing
FIND_DATA_BYTES = 324  # TcFileFindData: u32 handle + WIN32_FIND_DATA
FILE_ATTRIBUTE_DIRECTORY = 0x10
CHUNK_BYTES = 60 * 1024  # one FREAD/FWRITE; well inside any AMS frame limit
MAX_ENTRIES = 20_000  # bound on a listing (a loop in the target's answers cannot run away)


@dataclass(frozen=True)
class FileEntry:
    path: str  # relative to the listed folder, "/"-separated
    size: int


def _wire(name: str) -> bytes:
    return name.replace("/", "\\").encode("latin-1") + b"\0"


class AdsFiles:
    """Files below one path root of a target, through its system service session."""

    def __init__(self, session: AdsSession, root: int = PATH_BOOTPRJ) -> None:
        self.session = session
        self.root = root

    def _call(self, group: int, offset: int, read_size: int, data: bytes, what: str) -> bytes:
        try:
            return self.session.read_write_bytes(group, offset, read_size, data)
        except AdsError as exc:
            raise type(exc)(f"{what}: {exc}", exc.code) from exc

    # ---- whole files -----------------------------------------------------------------------------
    def read_file(self, name: str) -> bytes:
        flags = (self.root << 16) | FOPEN_READ | FOPEN_BINARY
        raw = self._call(FOPEN, flags, 4, _wire(name), f"opening {name} on the target")
        handle = struct.unpack("<I", raw)[0]
        parts: list[bytes] = []
        try:
            while chunk := self._call(FREAD, handle, CHUNK_BYTES, b"", f"reading {name}"):
                parts.append(chunk)
        finally:
            self._close(handle, name)
        return b"".join(parts)

    def write_file(self, name: str, data: bytes) -> None:
        """Create or replace ``name`` with ``data`` (its directories are created)."""
        flags = (self.root << 16) | FOPEN_WRITE | FOPEN_BINARY | FOPEN_ENSURE_DIR
        raw = self._call(FOPEN, flags, 4, _wire(name), f"creating {name} on the target")
        handle = struct.unpack("<I", raw)[0]
        try:
            for start in range(0, len(data), CHUNK_BYTES):
                part = data[start : start + CHUNK_BYTES]
                self._call(FWRITE, handle, 0, part, f"writing {name} at byte {start}")
        finally:
            self._close(handle, name)

    def _close(self, handle: int, name: str) -> None:
        self._call(FCLOSE, handle, 0, b"", f"closing {name}")

    def delete(self, name: str, *, missing_ok: bool = False) -> None:
        try:
            self._call(FDELETE, self.root << 16, 0, _wire(name), f"deleting {name}")
        except AdsError as exc:
            if not (missing_ok and exc.code == NOT_FOUND):
                raise

    def rename(self, old: str, new: str) -> None:
        """Rename ``old`` to ``new``, replacing ``new`` (its directory is created)."""
        flags = (self.root << 16) | FOPEN_OVERWRITE | FOPEN_ENSURE_DIR
        data = _wire(old) + _wire(new)
        self._call(FRENAME, flags, 0, data, f"renaming {old} to {new}")

    def remove_dir(self, name: str) -> None:
        self._call(RMDIR, self.root, 0, _wire(name), f"removing the folder {name}")

    # ---- listing ---------------------------------------------------------------------------------
    def _entries(self, folder: str) -> list[tuple[str, bool, int]]:
        """(name, is directory, size) of the entries of one folder ("" the root); [] when the
        folder does not exist."""
        pattern = f"{folder}/*" if folder else "*"
        out: list[tuple[str, bool, int]] = []
        try:
            raw = self._call(FFILEFIND, self.root, FIND_DATA_BYTES, _wire(pattern),
                             f"listing {folder or 'the boot folder'}")  # fmt: skip
        except AdsError as exc:
            if exc.code == NOT_FOUND:
                return out
            raise
        while True:
            handle, attributes = struct.unpack_from("<II", raw, 0)
            size_high, size_low = struct.unpack_from("<II", raw, 32)
            name = raw[48 : 48 + 260].split(b"\0", 1)[0].decode("latin-1")
            if name not in (".", ".."):
                is_dir = bool(attributes & FILE_ATTRIBUTE_DIRECTORY)
                out.append((name, is_dir, (size_high << 32) | size_low))
            if len(out) > MAX_ENTRIES:
                raise AdsError(f"listing {folder}: more than {MAX_ENTRIES} entries", 0x705)
            try:
                raw = self._call(FFILEFIND, handle, FIND_DATA_BYTES, b"", f"listing {folder}")
            except AdsError as exc:
                if exc.code == NOT_FOUND:  # the end of the listing
                    return out
                raise

    def walk(self, folder: str = "") -> tuple[list[FileEntry], list[str]]:
        """Every file below ``folder`` (paths relative to it) and every subfolder, deepest
        last; both empty when it does not exist."""
        files: list[FileEntry] = []
        dirs: list[str] = []
        pending = [""]
        while pending:
            rel = pending.pop(0)
            full = f"{folder}/{rel}".strip("/") if folder else rel
            for name, is_dir, size in self._entries(full):
                child = f"{rel}/{name}" if rel else name
                if is_dir:
                    dirs.append(child)
                    pending.append(child)
                else:
                    files.append(FileEntry(child, size))
                if len(files) + len(dirs) > MAX_ENTRIES:
                    raise AdsError(f"listing {folder}: more than {MAX_ENTRIES} entries", 0x705)
        return sorted(files, key=lambda f: f.path), dirs
