"""The ``ocp bench`` subcommand (parser and handler), hooked into :mod:`ocp.cli`.

::

    ocp bench [--profile quick|full] [--problems a,b] [--transcriptions lg,...]
              [--solvers ipopt,...] [--nodes 10,20,40|default] [--intervals 1,4]
              [--param PROBLEM.NAME=VALUE ...] [--option NAME=VALUE ...]
              [--timeout S] [--jobs N | --scheduler ADDRESS] [--out DIR [--resume | --force]]
              [--compare OLD.json [--against NEW.json]] [--slower-ratio R]
              [--accuracy-ratio R] [--fail-on-regression]
              [--gate BASELINE.json [--against NEW.json] [--partial]] [--write-baseline PATH]
              [--list] [--no-figures] [--quiet]

Exit status: 0, or 1 with ``--fail-on-regression`` when ``--compare`` found a
regression, or when ``--gate`` failed (:mod:`ocp.bench.gate`); 2 for a usage error (a bad
``--param``, ``--scheduler``, ``--compare`` file, an ``--out`` that is a file, busy with another
run or holding a run without ``--resume``/``--force``); 130 after Ctrl-C, 143 after SIGTERM, the
finished cases kept in ``--out``'s journal (:mod:`ocp.bench.journal`).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from .cases import PROFILES, Selection, parse_int_list, parse_list


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Add ``bench`` to the ``ocp`` subparsers."""
    b = sub.add_parser("bench", help="benchmark problems x transcriptions x solvers x meshes",
                       description="Run a benchmark sweep, one subprocess per case.")
    b.add_argument("--profile", choices=sorted(PROFILES), default=None,
                   help="a predefined selection: " + "; ".join(
                       f"{p.name}: {p.description}" for p in PROFILES.values()))
    b.add_argument("--problems", help="comma-separated problem names, module:Class or path/to/file.py:Class "
                                      "(as for `ocp solve`; default: all registered)")
    b.add_argument("--transcriptions", help="comma-separated transcription names (default: all)")
    b.add_argument("--solvers", help="comma-separated solver names (default: all)")
    b.add_argument("--nodes", help="nodes per interval, comma-separated; 'default' = the problem's")
    b.add_argument("--intervals", help="mesh intervals, comma-separated; 'default' = the problem's")
    b.add_argument("--param", action="append", default=[], metavar="PROBLEM.NAME=VALUE",
                   help="problem setting, repeatable (e.g. quadrotor.omega_max=800)")
    b.add_argument("--option", action="append", default=[], metavar="NAME=VALUE",
                   help="solver option for every case, repeatable (e.g. tol=1e-10)")
    b.add_argument("--timeout", type=float, default=None, help="per-case time limit in seconds")
    b.add_argument("--jobs", "-j", type=int, default=1, help="parallel local worker processes")
    b.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the cases on an existing Dask distributed cluster (tcp://host:8786)")
    b.add_argument("--out", default="bench-out", metavar="DIR",
                   help="output directory (bench-out/): locked while the run goes on, each finished case "
                        "appended to DIR/journal.jsonl as it ends; a folder holding a run needs --resume or --force")
    b.add_argument("--resume", action="store_true",
                   help="continue the run in --out: run only the cases its journal lacks")
    b.add_argument("--force", action="store_true",
                   help="replace the run in --out (its outputs and journal are removed first)")
    b.add_argument("--compare", metavar="OLD.json", help="report what got slower or less accurate")
    b.add_argument("--against", metavar="NEW.json",
                   help="with --compare, --gate or --write-baseline: a saved run (results.json) instead of "
                        "running anything")
    b.add_argument("--slower-ratio", type=float, default=1.5,
                   help="wall-time ratio above which a case counts as slower (1.5)")
    b.add_argument("--accuracy-ratio", type=float, default=10.0,
                   help="objective-error growth factor above which a case counts as less accurate (10)")
    b.add_argument("--fail-on-regression", action="store_true",
                   help="exit 1 when --compare finds a regression")
    b.add_argument("--gate", metavar="BASELINE.json",
                   help="check the run against a stored baseline: exit 1 on a lost optimum, a new accuracy "
                        "miss, iterations grown beyond the margin, or a baseline case that did not run")
    b.add_argument("--partial", action="store_true",
                   help="with --gate: the run covers part of the baseline (its other cases are not missing)")
    b.add_argument("--write-baseline", metavar="PATH",
                   help="store the run as a gate baseline (statuses, objectives, tiers, iterations, time ratios)")
    b.add_argument("--list", action="store_true", help="print the cases (and skips) without running")
    b.add_argument("--no-figures", action="store_true", help="skip the matplotlib figures")
    b.add_argument("--quiet", "-q", action="store_true", help="no progress bar or tables")
    return b


def _params(items: list[str]) -> dict[str, dict[str, Any]]:
    from ..errors import MethodOptionError
    from ..params import literal_value

    out: dict[str, dict[str, Any]] = {}
    for item in items:
        head, eq, value = item.partition("=")
        prob, dot, name = head.partition(".")
        if not eq or not dot or not prob.strip() or not name.strip():
            raise MethodOptionError(f"--param expects PROBLEM.NAME=VALUE, got {item!r}")
        out.setdefault(prob.strip(), {})[name.strip()] = literal_value(value)
    return out


def selection_from_args(args: argparse.Namespace) -> tuple[Selection, float]:
    from ..console import parse_options

    prof = PROFILES[args.profile] if args.profile else None
    sel = Selection(
        problems=parse_list(args.problems) or (list(prof.problems) if prof and prof.problems else None),
        transcriptions=parse_list(args.transcriptions) or (
            list(prof.transcriptions) if prof and prof.transcriptions else None),
        solvers=parse_list(args.solvers) or (list(prof.solvers) if prof and prof.solvers else None),
        nodes=parse_int_list(args.nodes, "nodes") or (list(prof.nodes) if prof else [None]),
        intervals=parse_int_list(args.intervals, "intervals") or (list(prof.intervals) if prof else [None]),
        params=_params(args.param), options=parse_options(args.option),
        strict=prof is None and bool(args.problems or args.transcriptions or args.solvers),
    )
    timeout = args.timeout if args.timeout is not None else (prof.timeout if prof else 120.0)
    return sel, timeout


def _print_compare(findings, console) -> None:
    from .compare import REGRESSIONS

    if not findings:
        console.print("compare: no case got slower, less accurate or stopped succeeding")
        return
    reg = [f for f in findings if f.kind in REGRESSIONS]
    console.print(f"compare: {len(reg)} regression(s), {len(findings) - len(reg)} other change(s)")
    for f in findings:
        console.print(("  [red]" if f.kind in REGRESSIONS else "  [green]") + f.line() + "[/]",
                      highlight=False)


def cmd_bench(args: argparse.Namespace) -> int:
    from rich.console import Console

    from .cases import build_cases
    from .compare import REGRESSIONS, compare
    from .report import load_json

    console = Console(stderr=False, width=200)
    if args.against and not (args.compare or args.gate or args.write_baseline):
        from ..errors import MethodOptionError

        raise MethodOptionError("--against NEW.json goes with --compare OLD.json, --gate BASELINE.json or "
                                "--write-baseline PATH")
    if args.against and not args.compare:
        return _gate_and_baseline(args, load_json(args.against), console)
    if args.compare and args.against:
        old, new = load_json(args.compare), load_json(args.against)
        findings = compare(old["cases"], new["cases"], args.slower_ratio, args.accuracy_ratio)
        _print_compare(findings, console)
        return 1 if args.fail_on_regression and any(f.kind in REGRESSIONS for f in findings) else 0
    old = load_json(args.compare) if args.compare else None   # fail early on a bad file
    sel, timeout = selection_from_args(args)
    if args.jobs < 1:
        from ..errors import MethodOptionError

        raise MethodOptionError(f"--jobs must be >= 1, got {args.jobs}")
    if args.list:
        cases, skipped, notes = build_cases(sel)
        for n in notes:
            console.print(f"note: {n}")
        for c in cases:
            console.print(c["id"], highlight=False)
        for s in skipped:
            console.print(f"skip {s['case']['id']}: {s['reason']}", highlight=False)
        console.print(f"{len(cases)} cases, {len(skipped)} skipped")
        return 0
    if args.resume and args.force:
        from ..errors import MethodOptionError

        raise MethodOptionError("--resume continues the run in --out, --force replaces it: give one of them")
    res = run_with_folder(args, sel, timeout)
    for n in res["notes"]:
        sys.stderr.write(f"ocp bench: note: {n}\n")
    if not args.quiet:
        from rich.table import Table

        from .report import tier_counts

        tiers = tier_counts(res["cases"])
        t = Table(title=f"ocp bench: {len(res['cases'])} cases ({tiers['met']} meet their accuracy tier, "
                        f"{tiers['missed']} miss it), {len(res['skipped'])} skipped")
        for col in ("case", "status", "objective", "rel. error", "tier ok", "iter", "wall s"):
            t.add_column(col)
        for c in res["cases"]:
            err, ok = c.get("objective_error"), c.get("within_tolerance")
            t.add_row(c["id"], str(c.get("status")),
                      "" if c.get("objective") is None else f"{c['objective']:.10g}",
                      "" if err is None else f"{err:.2e}", "" if ok is None else ("yes" if ok else "no"),
                      str(c.get("iterations") or ""),
                      "" if c.get("wall_time_s") is None else f"{c['wall_time_s']:.3f}")
        console.print(t)
        console.print("written: " + ", ".join(res["files"].values()), highlight=False)
    rc = 0
    if old is not None:
        findings = compare(old["cases"], res["cases"], args.slower_ratio, args.accuracy_ratio)
        _print_compare(findings, console)
        if args.fail_on_regression and any(f.kind in REGRESSIONS for f in findings):
            rc = 1
    if args.gate or args.write_baseline:
        rc = max(rc, _gate_and_baseline(args, {"meta": res["meta"], "cases": res["cases"]}, console))
    return rc


def run_with_folder(args: argparse.Namespace, sel: Selection, timeout: float) -> dict:
    """:func:`ocp.bench.run_bench` on the command's arguments: the scheduler reached first (a
    malformed or unreachable address fails at once), an interruption said with what is kept."""
    from . import run_bench
    from .journal import JOURNAL
    from .runner import connect_scheduler

    client = connect_scheduler(args.scheduler) if args.scheduler else None
    try:
        return run_bench(sel, out=args.out, timeout=timeout, jobs=args.jobs, scheduler=client,
                         progress=not args.quiet, figures=not args.no_figures,
                         options={"profile": args.profile, "scheduler": args.scheduler},
                         resume=args.resume, force=args.force)
    except KeyboardInterrupt:
        import os

        journal = os.path.join(args.out, JOURNAL)
        if os.path.exists(journal):
            sys.stderr.write(f"ocp bench: stopped; the finished cases are in {journal} (the same command with "
                             "--resume continues the run)\n")
        raise
    finally:
        if client is not None:
            client.close()


def _gate_and_baseline(args: argparse.Namespace, results: dict, console: Any) -> int:
    """``--write-baseline`` and ``--gate`` on a run's results; 1 when the gate fails."""
    from rich.markup import escape

    from .gate import check, gate_failed, load_baseline, make_baseline, write_baseline

    rc = 0
    if args.gate:
        baseline = load_baseline(args.gate)       # fail early on a bad file, before writing anything
        findings = check(baseline, results["cases"], partial=args.partial)
        failed = gate_failed(findings)
        console.print(f"gate against {args.gate}: {'FAILED' if failed else 'passed'} "
                      f"({sum(f.fails for f in findings)} failure(s), {sum(not f.fails for f in findings)} "
                      f"note(s), {len(results['cases'])} cases)", highlight=False)
        for f in findings:
            console.print(("  [red]" if f.fails else "  ") + escape(f.line()) + ("[/]" if f.fails else ""),
                          highlight=False)
        rc = 1 if failed else 0
    if args.write_baseline:
        write_baseline(args.write_baseline, make_baseline(results))
        console.print(f"baseline written: {args.write_baseline}", highlight=False)
    return rc


def main(argv: list[str] | None = None) -> int:  # ``python -m ocp.bench.command``
    """``ocp bench`` run on its own: the same parser and handler as ``ocp bench ...``."""
    from ..console import OneLineParser, run_guarded

    parser = OneLineParser(prog="ocp")
    add_parser(parser.add_subparsers(dest="command", parser_class=OneLineParser))
    return run_guarded(cmd_bench, parser.parse_args(["bench", *(sys.argv[1:] if argv is None else argv)]))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
