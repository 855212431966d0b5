"""The ``ocp`` command line.

``ocp solve PROBLEM [--transcription lg] [--nodes N] [--intervals K] [--solver ipopt]
[--param NAME=VALUE ...] [--json PATH|-] [--plot DIR] [--quiet]``, ``ocp list [--json]``,
``ocp demo [--out DIR]`` (:mod:`ocp.demo`), ``ocp bench ...`` (benchmark sweeps, see
:mod:`ocp.bench.command`) and ``ocp mpc PROBLEM --steps N --sample-time DT --mode rti --plot DIR``
(a closed loop of model predictive control, :mod:`ocp.mpc_command`).

``PROBLEM`` is a registered name, ``module:Class`` or ``path/to/file.py:Class``.

A user error prints one line ``ocp: error: ...`` and exits with status 2 (an output that
cannot be written, too: ``--json``, ``--save`` and ``--plot`` are checked before the solve); a
solve that does not succeed exits with status 1 (after writing ``--json``, ``--save`` and
``--plot``: an interrupted or non-converged mesh refinement keeps its best solution).
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any, Sequence

from .console import (JSON_KEYS, LiveProgress, OneLineParser, format_value, parse_options,  # noqa: F401 - JSON_KEYS: ocp.cli.JSON_KEYS
                      run_guarded, write_json)

def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="ocp", description="Optimal control by direct transcription (ocpkit).")
    sub = p.add_subparsers(dest="command", parser_class=OneLineParser)
    s = sub.add_parser("solve", help="solve a library problem")
    s.add_argument("problem", help="problem name (see `ocp list`), module:Class (a module on the Python "
                                   "path, the current folder included) or path/to/file.py:Class")
    s.add_argument("--transcription", "-t", default=None, help="transcription name (default: the problem's)")
    s.add_argument("--nodes", "-n", type=int, default=None, help="nodes per interval")
    s.add_argument("--intervals", "-k", type=int, default=None, help="number of mesh intervals")
    s.add_argument("--solver", "-s", default=None, help="NLP backend (default ipopt)")
    s.add_argument("--param", "-p", action="append", default=[], metavar="NAME=VALUE",
                   help="problem setting or the value of one of its parameters, repeatable "
                        "(e.g. target=2,300,300)")
    s.add_argument("--option", "-o", action="append", default=[], metavar="NAME=VALUE",
                   help="solver option, repeatable (e.g. tol=1e-10)")
    s.add_argument("--transform", action="append", default=[], metavar="NAME",
                   help="problem transform, repeatable, applied in order")
    s.add_argument("--mesh-tol", type=float, default=None, metavar="EPS",
                   help="refine the mesh (ph, Patterson-Hager-Rao 2015) until every interval error <= EPS")
    s.add_argument("--max-mesh-iter", type=int, default=None, metavar="N",
                   help="maximum mesh-refinement iterations (default 10)")
    s.add_argument("--json", metavar="PATH|-", help="write the result summary as JSON ('-' for stdout)")
    s.add_argument("--plot", metavar="DIR", help="write figures into DIR")
    s.add_argument("--save", metavar="PATH", help="save the full solution (JSON) to PATH")
    s.add_argument("--quiet", "-q", action="store_true", help="no progress or summary output")
    d = sub.add_parser("demo", help="the seed paper's quadrotor as the paper solves it, then refined and verified")
    d.add_argument("--out", default="out", metavar="DIR", help="figures and demo.json go here (default out)")
    d.add_argument("--quiet", "-q", action="store_true", help="no progress output")
    ls = sub.add_parser("list", help="list problems, transcriptions, solvers and transforms")
    ls.add_argument("--json", action="store_true",
                    help="print the entries as JSON (kind, name, package, version, loaded, error, ...; "
                         "a problem's reference: value, kind, source, ...)")
    from .bench.command import add_parser as _add_bench_parser
    from .mpc_command import add_parser as add_mpc_parser

    _add_bench_parser(sub)
    add_mpc_parser(sub)
    return p


MESH_KEYS = ("iteration", "intervals", "nodes", "max_error", "final_time", "nlp_iterations",
              "n_variables", "wall_time_s", "status")


def _mesh_table(sol):
    from rich.table import Table

    st = sol.stats
    table = Table(title=f"mesh refinement: {st.get('mesh_stop_reason')} "
                        f"(tolerance {st.get('mesh_tolerance'):g}, {st.get('mesh_total_iterations')} NLP "
                        f"iterations, {st.get('mesh_total_time_s', 0.0):.2f} s)")
    heads = ("it", "intervals", "nodes", "max error", "final time", "NLP it", "variables", "s", "status")
    for col in heads:
        table.add_column(col, no_wrap=True)
    fmt = {"max_error": "{:.2e}", "final_time": "{:.10g}", "wall_time_s": "{:.2f}"}
    for h in sol.mesh_history:
        table.add_row(*(fmt[k].format(h[k]) if k in fmt else format_value(h[k]) for k in MESH_KEYS))
    return table


def cmd_solve(args) -> int:
    from . import registry
    from .params import declared_parameters, parameter_values, parse_params
    from .solve import resolve_problem

    cls = registry.get("problems", args.problem)
    settings = parse_params(args.param, cls, declared_parameters(cls))
    problem = resolve_problem(cls, **settings)
    values = parameter_values(args.param, problem)
    opts = parse_options(args.option)
    check_targets(args)                  # before the solve: a bad target must not cost the solve
    sol = solved(problem, args, opts, values)
    summary = sol.summary()
    data = {k: summary.get(k) for k in JSON_KEYS}
    if sol.mesh_history is not None:
        data["mesh_history"] = [{k: h[k] for k in MESH_KEYS} for h in sol.mesh_history]
    failed = write_outputs(sol, data, args)
    if not args.quiet and args.json != "-":
        print_summary(problem, sol, data, args)
    for line in failed:
        sys.stderr.write(f"ocp: error: {line}\n")
    if not sol.success:
        sys.stderr.write(f"ocp: solve did not succeed: status {sol.status} ({sol.message})\n")
    if failed:
        return 2
    return 0 if sol.success else 1


def check_targets(args) -> None:
    """``--json``, ``--save`` (files) and ``--plot`` (a folder) can be written: a folder where a
    file is wanted, a read-only or unwritable place is an error before the solve."""
    from .files import check_file_target, check_folder_target

    if args.json and args.json != "-":
        check_file_target(args.json, "--json")
    if args.save:
        check_file_target(args.save, "--save")
    if args.plot:
        check_folder_target(args.plot, "--plot")


def solved(problem, args, opts: dict, values: dict | None = None):
    """The solve (``values``: the problem's parameters set with ``--param``) and its verification,
    with live progress; an interruption during the verification keeps the solution (status
    ``interrupted``)."""
    from .solve import solve
    from .verify import verify_counted

    live = LiveProgress(not args.quiet and args.json != "-")
    try:
        sol = solve(problem, transcription=args.transcription, nodes=args.nodes,
                    intervals=args.intervals, solver=args.solver, options=opts,
                    transforms=args.transform or None, progress=live if live.enabled else None,
                    mesh_tolerance=args.mesh_tol, max_mesh_iterations=args.max_mesh_iter, verify=False,
                    parameters=values or None)
        live.phase("verifying")
        try:
            if sol.status != "interrupted":
                verify_counted(sol)            # part of wall_time_s
        except KeyboardInterrupt:
            sol.status = "interrupted"
            sol.message = f"{sol.message}; interrupted during the verification (not verified)"
    finally:
        live.close()
    return sol


def write_outputs(sol, data: dict, args) -> list[str]:
    """``--json``, ``--plot`` and ``--save``, each on its own (one that fails does not stop the
    others); the one-line errors of those that failed."""
    from .files import output_error

    failed = []
    for flag, target, write in (("--json", args.json, lambda t: write_json(data, t)),
                                ("--plot", args.plot, sol.plot), ("--save", args.save, sol.save)):
        if not target:
            continue
        try:
            write(target)
        except OSError as exc:
            failed.append(str(output_error(flag, target, exc)))
    return failed


def print_summary(problem, sol, data: dict, args) -> None:
    """The result table (and the mesh table of a refined solve) on standard output."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{problem.name}: {sol.transcription} / {sol.solver}", show_header=False)
    for k in JSON_KEYS[3:]:
        if k != "mesh":               # the interval lengths: in --json, too long for the table
            table.add_row(k, format_value(data[k]))
    notes = getattr(args, "plugin_warnings", [])
    if notes:
        table.add_row("note", f"{len(notes)} plugin(s) failed to load or were refused; see `ocp list`")
    if sol.success:
        from .verify import violation_notes

        v = sol.verify()
        if math.isfinite(v.get("propagation_error", math.inf)) and v["propagation_error"] > 1e-3:
            table.add_row("note", "large propagation error: the control interpolant does not "
                          "reproduce the trajectory (refine the mesh)")
        for note in violation_notes(v, sol.model):
            table.add_row("note", note)
    Console().print(table)
    if sol.mesh_history is not None:
        Console(width=120).print(_mesh_table(sol))
    if args.plot:
        Console().print(f"figures written to {args.plot}/")


def cmd_demo(args) -> int:
    """`ocp demo` (`make demo`): see :mod:`ocp.demo`."""
    from . import demo
    from .files import check_folder_target

    check_folder_target(args.out, "--out")      # before the solves
    live = LiveProgress(not args.quiet)
    try:
        res = demo.run(args.out, live=live, plugin_warnings=getattr(args, "plugin_warnings", None))
    finally:
        live.close()
    return 0 if res["paper"].success and res["refined"].success else 1


def add_references(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The listing rows with ``reference`` on every problem row that loaded: the
    :meth:`~ocp.Reference.as_dict` of the reference of its default settings, or None (no
    reference; ``reference_error`` says why when the default instance cannot be built)."""
    from . import registry
    from .problem import reference_of

    out = []
    for row in rows:
        row = dict(row)
        if row["kind"] == "problems" and row["loaded"] and not row["error"]:
            try:
                ref = reference_of(registry.get("problems", row["name"])())
            except Exception as exc:  # noqa: BLE001 - a problem that cannot be built is listed with the reason
                row["reference"], row["reference_error"] = None, f"{type(exc).__name__}: {exc}"
            else:
                row["reference"] = None if ref is None else ref.as_dict()
        out.append(row)
    return out


def cmd_list(args) -> int:
    from . import registry
    from .listing import format_listing

    rows = add_references(registry.listing())
    for note in getattr(args, "plugin_warnings", []):
        sys.stderr.write(f"ocp: warning: {note}\n")
    if getattr(args, "json", False):
        write_json({"entries": rows}, "-")
        return 0

    sys.stdout.write(format_listing(rows, width=100) + "\n")   # plain text, <= 100 columns
    return 0


def run_command(args: argparse.Namespace) -> int:
    """The handler of the parsed command."""
    if args.command == "solve":
        return cmd_solve(args)
    if args.command == "demo":
        return cmd_demo(args)
    if args.command == "bench":
        from .bench.command import cmd_bench

        return cmd_bench(args)
    if args.command == "mpc":
        from .mpc_command import cmd_mpc

        return cmd_mpc(args)
    return cmd_list(args)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    return run_guarded(run_command, args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
