"""Mutation testing of the PLC program: how many small edits of plc/ the tests notice.

    python scripts/mutate_plc.py [--files Safety FB_ParamManager ...] [--sample N] [--seed S]
                                 [--ops negate,compare,...] [--no-integration]
                                 [--report out/mutation/plc.md] [--only ID ...] [--shard K/N]
                                 [--resume] [--shuffle SEED] [--stop-after MIN] [--list]

Each mutant (scripts/st_mutants.py: a negated or dropped condition, a turned comparison, a
dropped statement, a changed constant, a swapped enum member) of the selected files is compiled
by the soft PLC and the ST unit tests (POUs/Tests, through TcUnit) run on it in a forked child,
with a time budget. A mutant the tests do not notice then goes through the integration tests that
load plc/ (tests/integration/test_cell.py, test_pass_and_safety.py, test_reproduce_paper.py), in
a scratch copy of the repository beside the report. A mutant the compiler rejects is "invalid"
and not counted (TwinCAT would not build it either). Mutants listed in docs/mutation.md as
equivalent (a line "- `ID`: reason") count as neither killed nor survived.

Prints one line per surviving mutant (file:line, operator, the mutated line, its ID), then the
score per folder and overall, and writes the same as Markdown to --report. Reads plc/, writes
only under out/mutation/ (and the soft PLC's parse cache for the unmutated files). Slow: a full
run is 1865 mutants at about 2 CPU-s each, so it is run before a change to those folders is called
done, not in CI; select files and sample to bound a run. Run it under ``nice``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import random
import re
import resource
import shutil
import signal
import subprocess
import sys
import time
from collections import Counter
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from scripts import st_reparse  # noqa: E402
from scripts.st_mutants import DEFAULT_OPERATORS, OPERATORS, Mutant, enum_members, mutants  # noqa: E402

PLC_SUBDIR = Path("plc") / "CellCtl" / "CellPlc"
# The tree whose plc/ is mutated: the repository for --list, else a snapshot of its plc/ taken at
# the start, so that editing plc/ during a run (a new test) changes nothing under the run.
ROOT = REPO
TARGETS = ("POUs/Safety", "POUs/Modes", "POUs/IO/FB_ParamManager.TcPOU", "POUs/Control")
GOALS = {"Safety": 0.95, "FB_ParamManager": 0.95, "overall": 0.85}
INTEGRATION_TESTS = (
    "tests/integration/test_cell.py",
    "tests/integration/test_pass_and_safety.py",
    "tests/integration/test_reproduce_paper.py",
)
EQUIVALENTS_DOC = REPO / "docs" / "mutation.md"
EQUIVALENTS_HEADING = "### Equivalent ST mutants"
MAX_CYCLES = 20_000  # as tests/contract/test_plc_units.py


@dataclass
class Outcome:
    mutant: Mutant
    verdict: str  # killed, survived, invalid, equivalent, unknown
    by: str  # what killed it (an ST test, the CPU budget, "integration ..."), or why not counted


def _group(m: Mutant) -> str:
    return "FB_ParamManager" if m.file.stem == "FB_ParamManager" else m.file.parent.name


def select_files(patterns: list[str] | None) -> list[Path]:
    files: list[Path] = []
    for target in TARGETS:
        p = ROOT / PLC_SUBDIR / target
        files += sorted(p.glob("*.TcPOU")) if p.is_dir() else [p]
    if patterns:
        chosen = [s.lower() for s in patterns]
        files = [f for f in files if any(s in str(f.relative_to(ROOT)).lower() for s in chosen)]
    return files


def equivalents(doc: Path = EQUIVALENTS_DOC) -> dict[str, str]:
    """Mutant ID -> reason, from lines "- `ID`: reason" of docs/mutation.md's section
    "Equivalent ST mutants" (a survivor named elsewhere in the text stays a survivor)."""
    if not doc.is_file():
        return {}
    text = doc.read_text()
    start = text.find(EQUIVALENTS_HEADING)
    if start < 0:
        return {}
    end = text.find("\n## ", start)
    section = text[start : end if end >= 0 else len(text)]
    return dict(re.findall(r"^- `([\w.]+:[\w-]+:[0-9a-f]{8})`:\s*(.+)$", section, re.M))


# --- the ST unit tests, in a forked child ---------------------------------------------------------


def _child(m: Mutant, scratch: Path, cpu_s: float, conn: Connection) -> None:
    from fakes.softplc import PlcLoadError, load_project, project, tcunit

    # A CPU-time budget, not a wall-clock one: on a loaded machine a healthy mutant takes minutes
    # of wall time, while one that loops for ever is stopped by SIGXCPU whatever the load.
    resource.setrlimit(resource.RLIMIT_CPU, (int(cpu_s), int(cpu_s) + 5))
    os.environ["SOFTPLC_CACHE_DIR"] = "off"  # the mutated file is parsed fresh, not cached
    copy = scratch / m.file.name
    copy.write_text(m.apply(m.file.read_text()))
    real = project.parse_object_file
    target = m.file.resolve()

    def parse(path: Path) -> Any:
        return project._parse_object_file(copy) if path.resolve() == target else real(path)

    project.parse_object_file = parse  # type: ignore[assignment]
    try:
        rt = load_project(ROOT / PLC_SUBDIR / "CellPlc.plcproj")
    except PlcLoadError as exc:
        conn.send(("invalid", str(exc).splitlines()[0][:160]))
        return
    try:
        state = tcunit.run_suites(rt, MAX_CYCLES)
        failed = [c.id for c in tcunit.cases(state, MAX_CYCLES) if not c.passed]
    except Exception as exc:  # a run-time error the harness did not catch: the tests noticed
        conn.send(("killed", f"{type(exc).__name__}: {exc}"[:160]))
        return
    conn.send(("killed", failed[0]) if failed else ("survived", ""))


def run_unit_tests(m: Mutant, scratch: Path, cpu_s: float) -> tuple[str, str]:
    ctx = multiprocessing.get_context("fork")
    recv, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(m, scratch, cpu_s, send))
    proc.start()
    send.close()
    verdict: tuple[str, str] = ("unknown", "no answer within the wall-clock limit")
    if recv.poll(max(1800.0, 30.0 * cpu_s)):
        try:
            verdict = recv.recv()
        except EOFError:
            proc.join()
            if proc.exitcode == -signal.SIGXCPU:  # an endless loop: a watchdog on the target
                verdict = ("killed", f"CPU budget of {cpu_s:.0f} s")
            else:
                verdict = ("killed", f"crash (exit {proc.exitcode})")
    proc.kill()
    proc.join()
    return verdict


def prime_section_memo(files: list[Path]) -> None:
    """Parse the files to be mutated once, section by section, through scripts/st_reparse.py's
    memo: a forked child then re-parses only the statements around its edit (blark needs 5 s
    for a large POU whole)."""
    from fakes.softplc import project

    st_reparse.install()
    for f in files:
        project._parse_object_file(f)


def warm_up() -> None:
    """Load and test the unmutated project once: the parsed files stay in memory for the forked
    children, and a baseline that fails makes every verdict meaningless."""
    from fakes.softplc import load_project, tcunit

    rt = load_project(ROOT / PLC_SUBDIR / "CellPlc.plcproj")
    state = tcunit.run_suites(rt, MAX_CYCLES)
    failed = [c.id for c in tcunit.cases(state, MAX_CYCLES) if not c.passed]
    if failed:
        names = ", ".join(failed[:5])
        raise SystemExit(f"mutate_plc: the unmutated ST tests fail ({names}): fix them first")


# --- the integration tests, in a scratch copy of the repository -----------------------------------


def make_repo_copy(root: Path) -> Path:
    """Copy what the integration tests read (plc, config, tests, scripts); link the rest."""
    dst = root / "repo"
    if dst.exists():
        shutil.rmtree(dst)
    dst.mkdir(parents=True)
    for name in ("plc", "config", "tests", "scripts"):
        src = ROOT / name if name == "plc" else REPO / name
        shutil.copytree(src, dst / name, ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("cellctl", "drivers", "fakes", "pyproject.toml"):
        (dst / name).symlink_to(REPO / name)
    return dst


def run_integration(m: Mutant, repo: Path, timeout_s: float) -> tuple[str, str]:
    rel = m.file.relative_to(ROOT)
    original = m.file.read_text()
    (repo / rel).write_text(m.apply(original))
    env = dict(os.environ, SOFTPLC_CACHE_DIR=str(repo.parent / "cache"))
    cmd = [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider"]
    cmd += ["-p", "no:randomly"]
    try:
        res = subprocess.run(
            [*cmd, *INTEGRATION_TESTS], cwd=repo, env=env, capture_output=True, text=True,
            timeout=timeout_s,
        )  # fmt: skip
    except subprocess.TimeoutExpired:
        return ("unknown", "the integration tests did not finish in time")
    finally:
        (repo / rel).write_text(original)
    if res.returncode == 0:
        return ("survived", "")
    failed = re.findall(r"^FAILED (\S+)", res.stdout, re.M)
    return ("killed", f"integration {failed[0] if failed else f'exit {res.returncode}'}")


# --- report ---------------------------------------------------------------------------------------


def score_lines(outcomes: list[Outcome]) -> list[str]:
    lines = []
    groups = [*sorted({_group(o.mutant) for o in outcomes}), "overall"]
    for g in groups:
        mine = [o for o in outcomes if g == "overall" or _group(o.mutant) == g]
        n = Counter(o.verdict for o in mine)
        counted = n["killed"] + n["survived"]
        score = n["killed"] / counted if counted else 1.0
        goal = GOALS.get(g)
        met = goal is not None and score >= goal
        mark = "" if goal is None else f"  (goal {goal:.0%}: {'met' if met else 'MISSED'})"
        lines.append(
            f"{g:16s} {score:7.1%} killed {n['killed']:4d}, survived {n['survived']:3d}, "
            f"equivalent {n['equivalent']:3d}, invalid {n['invalid']:3d}, "
            f"unknown {n['unknown']}{mark}"
        )
    return lines


def describe(m: Mutant) -> str:
    """file:line, the operator, the edit and the line it edits, the mutant's ID."""
    rel = m.file.relative_to(ROOT)
    return f"{rel}:{m.line}: {m.operator}: {m.what} in `{m.original}`  [{m.ident}]"


def survivor_line(o: Outcome) -> str:
    return describe(o.mutant)


def write_report(
    path: Path, outcomes: list[Outcome], argv: list[str], elapsed_s: float, not_run: int = 0
) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    command = f"`python scripts/mutate_plc.py {' '.join(argv)}`"
    left = f" ({not_run} more not run: --stop-after)" if not_run else ""
    head = f"{command}, {len(outcomes)} mutants in {elapsed_s:.0f} s{left}"
    body = ["# ST mutation run", "", head, "",
            "```", *score_lines(outcomes), "```", "", "## Survivors", ""]  # fmt: skip
    body += [f"- {survivor_line(o)}" for o in outcomes if o.verdict == "survived"] or ["none"]
    unknown = [f"- {survivor_line(o)}: {o.by}" for o in outcomes if o.verdict == "unknown"]
    body += ["", "## Unknown (no verdict: run them again with --only)", "", *(unknown or ["none"])]
    body += ["", "## Invalid (rejected by the compiler)", ""]
    invalid = [f"- {survivor_line(o)}: {o.by}" for o in outcomes if o.verdict == "invalid"]
    body += invalid or ["none"]
    path.write_text("\n".join(body) + "\n")


def _read_journal(path: Path) -> dict[str, tuple[str, str]]:
    """Mutant ID -> (verdict, by) of the ST stage of an earlier run with the same report."""
    found: dict[str, tuple[str, str]] = {}
    if path.is_file():
        for line in path.read_text().splitlines():
            try:
                row = json.loads(line)
                if row["by"] != "timeout":  # wall-clock verdicts of older runs are not kept
                    found[row["id"]] = (row["verdict"], row["by"])
            except (ValueError, KeyError, TypeError):
                continue  # a line cut short when the run was stopped
    return found


def main(argv: list[str] | None = None) -> int:
    global ROOT
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--files", nargs="*", help="substrings of the paths to mutate (default: all)")
    ap.add_argument("--ops", default=",".join(DEFAULT_OPERATORS), help=f"of {', '.join(OPERATORS)}")
    ap.add_argument("--sample", type=int, default=0, help="test N mutants drawn at random (0: all)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--cpu", type=float, default=60.0, help="CPU seconds per mutant, ST tests")
    ap.add_argument("--no-integration", action="store_true", help="ST unit tests only")
    ap.add_argument("--report", type=Path, default=REPO / "out" / "mutation" / "plc.md")
    ap.add_argument("--only", nargs="*", help="the mutants with these IDs (as the report lists)")
    ap.add_argument("--shard", default="", help="K/N: every N-th mutant from the K-th (0-based)")
    ap.add_argument("--resume", action="store_true", help="reuse the verdicts of a stopped run")
    ap.add_argument(
        "--shuffle",
        type=int,
        default=None,
        metavar="SEED",
        help="test in a random order: a run stopped early is a random sample",
    )
    ap.add_argument(
        "--stop-after",
        type=float,
        default=0.0,
        metavar="MIN",
        help="take no new mutant after MIN minutes; report what ran (0: no limit)",
    )
    ap.add_argument("--list", action="store_true", help="list the mutants and stop")
    args = ap.parse_args(argv)
    ops = tuple(o.strip() for o in args.ops.split(",") if o.strip())
    unknown = [o for o in ops if o not in OPERATORS]
    scratch = args.report.parent / f"{args.report.stem}.scratch"  # one per report: runs may overlap
    if not args.list:
        ROOT = scratch / "snapshot"
        if ROOT.exists():
            shutil.rmtree(ROOT)
        shutil.copytree(REPO / "plc", ROOT / "plc", ignore=shutil.ignore_patterns("_*"))
    files = select_files(args.files)
    if unknown or not files:
        what = f"unknown operator {unknown[0]!r} (use {', '.join(OPERATORS)})" if unknown else (
            f"no file matches {args.files} (targets: {', '.join(TARGETS)})")  # fmt: skip
        print(f"mutate_plc: {what}", file=sys.stderr)
        return 2
    enums = enum_members(ROOT / PLC_SUBDIR / "DUTs")
    todo = [m for f in files for m in mutants(f, enums, ops)]
    if args.only:
        todo = [m for m in todo if m.ident in set(args.only)]
    if args.sample and args.sample < len(todo):
        drawn = random.Random(args.seed).sample(todo, args.sample)
        todo = sorted(drawn, key=lambda m: (str(m.file), m.start))
    if args.shard:
        k, _, n = args.shard.partition("/")
        if not (k.isdigit() and n.isdigit() and int(k) < int(n)):
            print(f"mutate_plc: --shard {args.shard}: give K/N with 0 <= K < N", file=sys.stderr)
            return 2
        todo = todo[int(k) :: int(n)]
    if args.shuffle is not None:
        random.Random(args.shuffle).shuffle(todo)
    if args.list:
        for m in todo:
            print(describe(m))
        return 0
    known = equivalents()
    (scratch / "st").mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    warm_up()
    prime_section_memo(sorted({m.file for m in todo if m.ident not in known}))
    outcomes: list[Outcome] = []
    journal = args.report.with_suffix(".jsonl")  # verdicts as they come: a stopped run resumes
    done_before = _read_journal(journal) if args.resume else {}
    if not args.resume:
        journal.unlink(missing_ok=True)
    not_run = 0
    for k, m in enumerate(todo, 1):
        if args.stop_after and time.monotonic() - t0 > 60.0 * args.stop_after:
            for r in todo[k - 1 :]:  # what needs no run is still counted
                if r.ident in known:
                    outcomes.append(Outcome(r, "equivalent", known[r.ident]))
                elif r.ident in done_before:
                    outcomes.append(Outcome(r, *done_before[r.ident]))
                else:
                    not_run += 1
            break
        if m.ident in known:
            outcomes.append(Outcome(m, "equivalent", known[m.ident]))
            continue
        verdict, by = done_before.get(m.ident) or run_unit_tests(m, scratch / "st", args.cpu)
        outcomes.append(Outcome(m, verdict, by))
        if m.ident not in done_before:
            with journal.open("a") as fh:
                fh.write(json.dumps({"id": m.ident, "verdict": verdict, "by": by}) + "\n")
        if k % 10 == 0:
            done = f"... {k}/{len(todo)} mutants, {time.monotonic() - t0:.0f} s"
            print(done, file=sys.stderr, flush=True)
    survivors = [o for o in outcomes if o.verdict == "survived"]
    if survivors and not args.no_integration:
        repo = make_repo_copy(scratch)
        cache = Path(os.environ.get("SOFTPLC_CACHE_DIR", Path.home() / ".cache" / "softplc"))
        if cache.is_dir():
            shutil.copytree(cache, scratch / "cache", dirs_exist_ok=True)
        for o in survivors:
            o.verdict, by = run_integration(o.mutant, repo, 3600.0)
            o.by = by or o.by
    elapsed = time.monotonic() - t0
    for o in outcomes:
        if o.verdict == "survived":
            print(survivor_line(o))
    for line in score_lines(outcomes):
        print(line)
    write_report(
        args.report, outcomes, argv if argv is not None else sys.argv[1:], elapsed, not_run
    )
    if not_run:
        print(f"{not_run} mutants not run (--stop-after): run again with --resume for them")
    print(f"{len(outcomes)} mutants in {elapsed:.0f} s; report: {args.report}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
