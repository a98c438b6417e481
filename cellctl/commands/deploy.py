"""``cellctl deploy BOOT_DIR``: put a boot project on a target, with a rollback copy and restore.

The procedure is ``cellctl.deploy``; this module parses the arguments, checks the folder
(``cellctl.bootsource``), resolves the target (a simulated one is started for the command) and
prints the result.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path

from cellctl.bootproject import BootProjectError
from cellctl.bootsource import load_source
from cellctl.declarations import plc_version
from cellctl.deploy import Deployment
from cellctl.target import add_target_options, resolve_started

ORDER = 90
DEFAULT_ROLLBACK_DIR = Path("out") / "rollback"

DESCRIPTION = """\
Deploy BOOT_DIR to the target: a boot folder exported by scripts/build_boot.ps1 (verified
against its manifest cellctl-boot.json), or a plc/ source tree for the simulated target. The
deploy refuses a folder that does not match its manifest, a version other than plc/'s (unless
--allow-version-mismatch), and a cell that is not IDLE or FAULT. It downloads the target's
boot project into --rollback-dir first, uploads the new one through the ADS file service
(temporary names, read back, then renamed: never a half-written boot folder), restarts
TwinCAT (CONFIG, then RUN) and checks that the PLC runs the new version. On any failure it
restores the previous boot project and says what failed (exit status 2)."""


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "deploy",
        help="deploy a boot project (or plc/ to the simulated target), with rollback",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("boot_dir", type=Path, metavar="BOOT_DIR",
                   help="boot folder with cellctl-boot.json, or a plc/ source tree")  # fmt: skip
    add_target_options(p)
    for action in p._actions:
        if action.dest == "allow_version_mismatch":
            action.help = "deploy a project whose GVL_Ads.sVersion differs from plc/'s"
    p.add_argument("--rollback-dir", type=Path, default=DEFAULT_ROLLBACK_DIR, metavar="DIR",
                   help=f"where the target's current boot project is kept, one time-stamped "
                   f"folder per deploy (default {DEFAULT_ROLLBACK_DIR})")  # fmt: skip
    p.add_argument("--restart-timeout", type=float, default=120.0, metavar="S",
                   help="how long TwinCAT may take to be back in RUN (default 120 s)")  # fmt: skip
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.set_defaults(func=run_deploy)


def run_deploy(args: argparse.Namespace) -> int:
    try:
        expected = plc_version()
        source = load_source(args.boot_dir, expected, allow_mismatch=args.allow_version_mismatch)
    except (BootProjectError, OSError) as exc:
        raise BootProjectError(str(exc)) from None
    if args.restart_timeout <= 0:
        raise BootProjectError("--restart-timeout must be positive")
    with contextlib.ExitStack() as stack:
        target = resolve_started(args, stack)
        assert target.address is not None
        deployment = Deployment(
            target.address,
            name=target.name,
            rollback_root=args.rollback_dir,
            local_net_id=target.local_net_id,
            restart_timeout_s=args.restart_timeout,
            progress=lambda text: print(f"deploy: {text}", file=sys.stderr, flush=True),
        )
        result = deployment.run(source)
    if args.json:
        print(json.dumps(result.as_dict()))
    else:
        kept = f"; rollback copy in {result.rollback_dir}" if result.rollback_dir else ""
        print(f"deployed version {result.version} to {result.target} ({result.files} files, "
              f"{result.size_bytes} bytes, {result.seconds:g} s){kept}")  # fmt: skip
    return 0
