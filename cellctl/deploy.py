"""Deploy a boot project to a TwinCAT target over ADS, keeping a rollback copy and restoring it.

Touches the target's system service (AMS port 10000: state, write-control, the file service of
``drivers.ads_files`` on the boot-project root), its PLC (port 851: the cell's state and
``GVL_Ads.sVersion``, read only), and a local rollback folder. The steps, each of which ends the
deploy with a ``DeployError`` that says what failed and in what state it left the target:

1. TwinCAT must be in RUN or CONFIG; with a PLC program running, the cell must be IDLE or FAULT
   (a pass, or armed drives, are never interrupted);
2. the target's boot folder is downloaded into ``ROLLBACK_DIR/<target>-<UTC time>/`` with a
   manifest (the version then running), and leftovers of an interrupted deploy are removed;
3. every file is uploaded under a temporary name (``NAME.cellctl-new``) and read back; only when
   all arrived whole are they renamed over the old ones and the old files the new project lacks
   deleted, so TwinCAT never boots a half-written folder;
4. TwinCAT is switched to CONFIG (RECONFIG) and restarted into RUN (RESET), which loads it;
5. the PLC must run the manifest's version. A soft target (``python -m fakes serve``) that
   refused the program says why in ``softplc-load-error.txt`` on the boot-data root.
After a failure in 3-5 the previous boot project is put back the same way (and TwinCAT restarted
unless the previous program still runs), then checked.
"""

from __future__ import annotations

import contextlib
import hashlib
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import structlog

from cellctl.bootproject import MANIFEST_NAME, write_manifest
from cellctl.bootsource import TEMP_SUFFIX, BootSource
from cellctl.contract import CellClient
from cellctl.errors import CellError
from drivers.ads_files import PATH_BOOTDATA, PATH_BOOTPRJ, AdsFiles
from drivers.ads_session import SYSTEM_PORT, AdsAddress, AdsSession
from drivers.errors import AdsConnectionError, AdsError

log = structlog.get_logger(__name__)

ADS_RESET, ADS_RUN, ADS_STOP, ADS_CONFIG, ADS_RECONFIG = 2, 5, 6, 15, 16
STATE_NAMES = {1: "IDLE", 2: "RESET", 3: "INIT", 4: "START", 5: "RUN", 6: "STOP", 11: "ERROR",
               15: "CONFIG", 16: "RECONFIG"}  # fmt: skip
SAFE_CELL_STATES = ("IDLE", "FAULT")
LOAD_REPORT = "softplc-load-error.txt"
CONFIG_TIMEOUT_S = 30.0
POLL_S = 0.1


class DeployError(CellError):
    """The deploy was refused or failed; the message says what and where the target stands."""


class _InstallError(Exception):
    def __init__(self, message: str, *, touched: bool) -> None:
        super().__init__(message)
        self.touched = touched  # False: the boot folder on the target is as it was


@dataclass
class DeployResult:
    target: str
    version: str
    previous_version: str | None
    rollback_dir: str | None
    files: int
    size_bytes: int
    seconds: float = 0.0
    steps: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items() if k != "steps"}


def _state_name(state: int) -> str:
    return STATE_NAMES.get(state, str(state))


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


class Deployment:
    """One deploy to the target at ``address`` (its system service and PLC)."""

    def __init__(
        self,
        address: AdsAddress,
        *,
        name: str,
        rollback_root: Path,
        local_net_id: str | None = None,
        restart_timeout_s: float = 120.0,
        timeout_s: float = 5.0,
        progress: Callable[[str], None] | None = None,
    ) -> None:
        self.address = address
        self.name = name
        self.rollback_root = rollback_root
        self.local_net_id = local_net_id
        self.restart_timeout_s = restart_timeout_s
        self.timeout_s = timeout_s
        self._progress = progress or (lambda text: log.info(text, target=name))

    # ---- the procedure ---------------------------------------------------------------------------
    def run(self, source: BootSource) -> DeployResult:
        started = time.monotonic()
        try:
            system = AdsSession(self.address, ams_port=SYSTEM_PORT, local_net_id=self.local_net_id,
                                timeout_s=self.timeout_s, load_symbols=False)  # fmt: skip
            system.open()
        except AdsError as exc:
            raise DeployError(
                f"target {self.name}: its system service does not answer: {exc}"
            ) from None
        try:
            result = self._run(system, source)
        finally:
            system.close()
        result.seconds = round(time.monotonic() - started, 2)
        return result

    def _run(self, system: AdsSession, source: BootSource) -> DeployResult:
        state = system.read_state()[0]
        if state not in (ADS_RUN, ADS_CONFIG, ADS_STOP):
            raise DeployError(
                f"target {self.name}: TwinCAT is in {_state_name(state)}; a deploy needs RUN or "
                "CONFIG (wait for it to start, or check the target's event log)"
            )
        previous = self._check_cell() if state == ADS_RUN else None
        files = AdsFiles(system, PATH_BOOTPRJ)
        old, old_dirs = files.walk()
        stale = [f.path for f in old if f.path.endswith(TEMP_SUFFIX)]
        if source.kind == "sources" and any(f.path.lower() == "currentconfig.xml" for f in old):
            raise DeployError(
                f"target {self.name} boots a TwinCAT boot project (CurrentConfig.xml), not PLC "
                "sources: build it with scripts/build_boot.ps1 and deploy that folder"
            )
        self._progress(f"downloading the current boot project ({len(old) - len(stale)} files)")
        for path in stale:
            files.delete(path, missing_ok=True)
        snapshot = {f.path: files.read_file(f.path) for f in old if f.path not in stale}
        for f in old:
            if f.path in snapshot and len(snapshot[f.path]) != f.size:
                raise DeployError(f"downloading {f.path} gave {len(snapshot[f.path])} bytes, the "
                                  f"target lists {f.size}; nothing was changed")  # fmt: skip
        rollback = self._keep(snapshot, previous)
        AdsFiles(system, PATH_BOOTDATA).delete(LOAD_REPORT, missing_ok=True)
        kept = str(rollback) if rollback is not None else None
        result = DeployResult(self.name, source.version, previous, kept, len(source.files),
                              source.size_bytes)  # fmt: skip
        try:
            self._progress(f"uploading {len(source.files)} files ({source.size_bytes} bytes)")
            self._install(files, source.files, [f.path for f in old if f.path not in stale],
                          old_dirs)  # fmt: skip
            if previous is not None:  # still IDLE or FAULT? a pass may have started meanwhile
                try:
                    self._check_cell(note="")
                except DeployError as exc:
                    raise _InstallError(f"{exc}, TwinCAT was not restarted", touched=True) from None
            self._progress("restarting TwinCAT (CONFIG, then RUN)")
            self._restart(system)
            problem = self._verify(system, source.version)
        except _InstallError as exc:
            if not exc.touched:
                runs = " and its program runs on" if previous is not None else ""
                raise DeployError(
                    f"deploy to {self.name} failed: {exc}; the boot folder on the target is "
                    f"unchanged{runs}"
                ) from None
            problem = str(exc)
        except (AdsError, DeployError) as exc:
            problem = f"restarting TwinCAT failed: {exc}"
        except KeyboardInterrupt:  # never leave a half-replaced boot folder behind
            self._progress("interrupted; restoring the previous boot project")
            self._progress(self._restore(system, files, snapshot, previous, rollback))
            raise
        if problem is None:
            self._progress(f"running version {source.version}")
            return result
        self._progress(f"failed ({problem}); restoring the previous boot project")
        raise DeployError(f"deploy to {self.name} failed: {problem}; "
                          + self._restore(system, files, snapshot, previous, rollback))  # fmt: skip

    # ---- steps -----------------------------------------------------------------------------------
    def _check_cell(self, note: str = "; nothing was changed") -> str | None:
        """The running program's version, after checking that no pass runs (None: no PLC)."""
        try:
            with AdsSession(self.address, local_net_id=self.local_net_id,
                            timeout_s=self.timeout_s) as plc:  # fmt: skip
                client = CellClient(plc, plc.types)
                state, version = client.state(), client.version()
        except AdsConnectionError:
            return None  # TwinCAT runs no PLC on port 851: nothing can move
        except (AdsError, KeyError, ValueError) as exc:
            raise DeployError(
                f"target {self.name}: the running PLC program does not show the cell's state "
                f"({exc}); cannot tell whether it moves: switch TwinCAT to CONFIG and deploy again"
            ) from None
        if state not in SAFE_CELL_STATES:
            doing = "drives are armed: disarm" if state == "ARMED" else "a pass runs: let it end"
            raise DeployError(f"target {self.name} is {state} ({doing} first){note}")
        return version

    def _keep(self, snapshot: dict[str, bytes], version: str | None) -> Path | None:
        """Write the rollback copy locally (with a manifest of what ran); its folder."""
        if not snapshot:
            self._progress("the target has no boot project yet: no rollback copy")
            return None
        stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
        base = self.rollback_root / f"{re.sub(r'[^A-Za-z0-9._-]+', '_', self.name)}-{stamp}"
        folder, n = base, 1
        while folder.exists():
            n += 1
            folder = base.with_name(f"{base.name}-{n}")
        for rel, data in snapshot.items():
            path = folder / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
        if any(rel != MANIFEST_NAME for rel in snapshot):
            write_manifest(folder, version or "unknown", tool="cellctl deploy (rollback copy)")
        self._progress(f"rollback copy in {folder}")
        return folder

    def _install(
        self, files: AdsFiles, new: dict[str, bytes], old: list[str], old_dirs: list[str]
    ) -> None:
        """Temp names, read back, rename, delete what the new set lacks (see the module)."""
        written: list[str] = []
        try:
            for rel, data in new.items():
                written.append(rel + TEMP_SUFFIX)
                files.write_file(rel + TEMP_SUFFIX, data)
            for rel, data in new.items():
                back = files.read_file(rel + TEMP_SUFFIX)
                if _sha(back) != _sha(data):
                    raise DeployError(f"{rel}: the target holds {len(back)} bytes that differ "
                                      f"from the {len(data)} sent")  # fmt: skip
        except (AdsError, DeployError) as exc:
            for temp in written:
                with contextlib.suppress(AdsError):  # else removed by the next deploy
                    files.delete(temp, missing_ok=True)
            raise _InstallError(f"uploading failed: {exc}", touched=False) from None
        try:
            for rel in new:
                files.rename(rel + TEMP_SUFFIX, rel)
            for rel in old:
                if rel not in new:
                    files.delete(rel, missing_ok=True)
        except AdsError as exc:
            raise _InstallError(f"replacing the boot folder failed: {exc}", touched=True) from None
        for folder in sorted(old_dirs, key=lambda d: d.count("/"), reverse=True):
            if not any(rel.startswith(folder + "/") for rel in new):
                with contextlib.suppress(AdsError):  # not empty (the target's own files)
                    files.remove_dir(folder)

    def _wait_state(self, system: AdsSession, wanted: int, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        state = -1
        while time.monotonic() < deadline:
            try:
                state = system.read_state()[0]
            except AdsError:
                state = -1  # a restarting target may not answer for a moment
            if state == wanted:
                return
            time.sleep(POLL_S)
        raise DeployError(f"TwinCAT did not reach {_state_name(wanted)} within {timeout_s:g} s "
                          f"(state {_state_name(state)})")  # fmt: skip

    def _restart(self, system: AdsSession) -> None:
        system.write_control(ADS_RECONFIG)
        self._wait_state(system, ADS_CONFIG, CONFIG_TIMEOUT_S)
        system.write_control(ADS_RESET)
        self._wait_state(system, ADS_RUN, self.restart_timeout_s)

    def _load_report(self, system: AdsSession) -> str | None:
        try:
            text = AdsFiles(system, PATH_BOOTDATA).read_file(LOAD_REPORT)
        except AdsError:
            return None  # none (a real TwinCAT never writes one)
        return " ".join(text.decode("utf-8", errors="replace").split()) or None

    def _running_version(self) -> str | None:
        """``GVL_Ads.sVersion`` once port 851 answers (None if it never does)."""
        deadline = time.monotonic() + self.restart_timeout_s
        while True:
            try:
                with AdsSession(self.address, local_net_id=self.local_net_id,
                                timeout_s=self.timeout_s) as plc:  # fmt: skip
                    if plc.read_state()[0] == ADS_RUN:
                        return CellClient(plc, plc.types).version()
            except AdsConnectionError:
                pass
            if time.monotonic() > deadline:
                return None
            time.sleep(POLL_S * 5)

    def _verify(self, system: AdsSession, version: str) -> str | None:
        """What is wrong with the program running after a restart (None: ``version`` runs)."""
        report = self._load_report(system)
        if report is not None:
            return f"the target refused the new program: {report}"
        try:
            running = self._running_version()
        except (AdsError, KeyError, ValueError) as exc:
            return f"the new program does not offer GVL_Ads.sVersion ({exc})"
        if running is None:
            return "the PLC did not come up in RUN on port 851"
        if running != version:
            return f"the PLC runs version {running!r}, not the deployed {version!r}"
        return None

    def _restore(
        self,
        system: AdsSession,
        files: AdsFiles,
        snapshot: dict[str, bytes],
        previous: str | None,
        rollback: Path | None,
    ) -> str:
        """Put the previous boot project back; the sentence that says how that went."""
        copy = f" (rollback copy {rollback})" if rollback else ""
        try:
            now, now_dirs = files.walk()
            self._install(files, snapshot, [f.path for f in now], now_dirs)
            if (
                system.read_state()[0] == ADS_RUN
                and previous is not None
                and (self._running_version() == previous)
            ):
                return f"the previous boot project was put back{copy}; version {previous} runs on"
            self._restart(system)
            if previous is not None and self._verify(system, previous) is not None:
                raise DeployError(f"version {previous} does not run after the restart")
        except (AdsError, DeployError, _InstallError) as exc:
            redo = (f"deploy the rollback copy {rollback} with --allow-version-mismatch"
                    if rollback else "the target had no boot project to restore")  # fmt: skip
            return f"restoring the previous boot project failed too ({exc}); {redo}"
        return f"the previous boot project was restored{copy} and runs" + (
            f" (version {previous})" if previous else ""
        )
