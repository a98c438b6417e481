"""``cellctl params show | diff PRESET | set NAME=VALUE... | load PRESET``.

The block is typed from the PLC's declarations, checked here first (the PLC's own ranges and a
stability pre-check of the contact loop for the target's servo lag and stiffness range), then
written whole and committed; the PLC checks it again and its verdict is printed in words.
Nothing is written when a check here fails.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import TYPE_CHECKING, Any

import structlog

from cellctl.contract import ContractError
from cellctl.declarations import load_declarations
from cellctl.errors import UserError
from cellctl.param_checks import CheckResult, check_block
from cellctl.params import ParamBlock, diff_blocks, format_diff, parse_assignments
from cellctl.presets import available_presets, load_preset
from cellctl.target import Connection, add_target_options, connect

if TYPE_CHECKING:
    from cellctl.stability import LoopPlant

ORDER = 20
log = structlog.get_logger(__name__)


class ParamsRefused(UserError):
    """The block fails a check on this side; nothing was written."""


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "params",
        help="show, compare, set or load the PLC's parameter block",
        description=__doc__.split("\n\n")[1] if __doc__ else None,
    )
    verbs = p.add_subparsers(dest="verb", metavar="VERB", required=True)
    show = verbs.add_parser("show", help="the active block: name, value, unit, meaning")
    show.add_argument("--prepared", action="store_true", help="stParams instead of the active")
    diff = verbs.add_parser("diff", help="what loading PRESET would change")
    diff.add_argument("preset", help=f"one of: {', '.join(available_presets())}")
    set_ = verbs.add_parser("set", help="change fields: NAME=VALUE (e.g. fForceDesired=12)")
    set_.add_argument("assignments", nargs="+", metavar="NAME=VALUE")
    load = verbs.add_parser("load", help="commit a preset's whole block (PLC defaults + preset)")
    load.add_argument("preset", help=f"one of: {', '.join(available_presets())}")
    for verb, func in ((show, run_show), (diff, run_diff), (set_, run_set), (load, run_load)):
        add_target_options(verb)
        verb.add_argument("--json", action="store_true", help="print JSON")
        if verb in (set_, load):
            verb.add_argument("--dry-run", action="store_true", help="check, but write nothing")
        verb.set_defaults(func=func)


def active_block(conn: Connection, *, prepared: bool = False) -> ParamBlock:
    raw = conn.session.read("GVL_Ads.stParams" if prepared else "GVL_Ads.stParamsActive")
    return ParamBlock.from_plc(load_declarations(), raw)


def loop_plant(conn: Connection) -> LoopPlant | None:
    """The physics of the pre-check: known for configured and simulated targets, not for --ads."""
    from cellctl.stability import LoopPlant  # scipy: only for the commands that check a block

    if conn.target.config is None:
        log.warning(
            "no servo lag or stiffness range known for a bare --ads target: "
            "the stability pre-check is skipped (configure it in cell.yaml)"
        )
        return None
    return LoopPlant.from_target(conn.target.config)


def check(conn: Connection, block: ParamBlock) -> CheckResult:
    """The checks on this side; raises ``ParamsRefused`` (nothing written) on an error."""
    result = check_block(block, loop_plant(conn))
    for w in result.warnings:
        print(f"cellctl: warning: {w.message}", file=sys.stderr)
    if not result.ok:
        first, *more = result.errors
        text = f"parameter block refused ({first.reason}): {first.message}"
        text += "".join(f"; also ({e.reason}) {e.message}" for e in more)
        raise ParamsRefused(text + "; nothing was written")
    return result


def commit(conn: Connection, block: ParamBlock) -> None:
    """Write the whole block and commit it; the PLC's reject becomes a ``ContractError``."""
    conn.client.commit_params(block.to_plc())


def _print_block(block: ParamBlock, as_json: bool) -> None:
    print(json.dumps(block.rows()) if as_json else block.table())


def run_show(args: argparse.Namespace) -> int:
    with connect(args) as conn:
        _print_block(active_block(conn, prepared=args.prepared), args.json)
    return 0


def run_diff(args: argparse.Namespace) -> int:
    with connect(args) as conn:
        current = active_block(conn)
        preset = load_preset(args.preset, current.types)
        changes = diff_blocks(current, preset.block)
        if args.json:
            print(
                json.dumps(
                    [{"name": c.name, "from": c.old, "to": c.new, "unit": c.unit} for c in changes]
                )
            )
        else:
            print(format_diff(changes))
    return 0


def _apply(args: argparse.Namespace, conn: Connection, new: ParamBlock, what: str) -> int:
    current = active_block(conn)
    changes = diff_blocks(current, new)
    result = check(conn, new)
    out: dict[str, Any] = {
        "changes": [{"name": c.name, "from": c.old, "to": c.new, "unit": c.unit} for c in changes],
        "warnings": [w.message for w in result.warnings],
        "committed": False,
    }
    if not args.dry_run:
        try:
            commit(conn, new)
        except ContractError as exc:
            out["reject"] = exc.reason
            if args.json:
                print(json.dumps(out))
            print(f"cellctl: {exc}", file=sys.stderr)
            return 1
        out["committed"] = True
    if args.json:
        print(json.dumps(out))
    else:
        print(format_diff(changes))
        verdict = "checked (dry run, nothing written)" if args.dry_run else "committed"
        print(f"{what}: {verdict}")
    return 0


def run_set(args: argparse.Namespace) -> int:
    with connect(args) as conn:
        current = active_block(conn)
        new = current.with_values(parse_assignments(args.assignments, current))
        return _apply(args, conn, new, "parameter block")


def run_load(args: argparse.Namespace) -> int:
    with connect(args) as conn:
        preset = load_preset(args.preset, load_declarations())
        return _apply(args, conn, preset.block, f"preset {preset.name}")
