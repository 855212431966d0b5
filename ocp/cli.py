"""The ``ocp`` command line.

``ocp solve PROBLEM [--transcription lg] [--nodes N] [--intervals K] [--solver ipopt]
[--param NAME=VALUE ...] [--json PATH|-] [--plot DIR] [--quiet]``, ``ocp list [--json]``,
``ocp demo [--out DIR]`` (:mod:`ocp.demo`) and ``ocp bench ...`` (benchmark sweeps, see
:mod:`ocp.bench.command`).

A user error prints one line ``ocp: error: ...`` and exits with status 2; a
solve that does not succeed exits with status 1 (after writing ``--json``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import warnings
from typing import Any, Sequence

#: The ``--json`` keys (a contract: extended, never renamed).  ``max_path_violation`` and
#: ``max_bound_violation`` are the dense-grid figures of :func:`ocp.verify.verify_solution`
#: (path constraints / state and control bounds between the nodes, in their own units);
#: ``wall_time_s`` includes the verification (``verify_time_s``).
JSON_KEYS = ("problem", "transcription", "solver", "nodes", "status", "success", "objective",
             "final_time", "terminal_error", "max_path_violation", "propagation_error",
             "iterations", "wall_time_s", "solve_time_s", "n_variables", "n_constraints",
             "intervals", "mesh", "max_bound_violation", "verify_time_s")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2
        self.exit(2, f"ocp: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="ocp", description="Optimal control by direct transcription (ocpkit).")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)
    s = sub.add_parser("solve", help="solve a library problem")
    s.add_argument("problem", help="problem name (see `ocp list`)")
    s.add_argument("--transcription", "-t", default=None, help="transcription name (default: the problem's)")
    s.add_argument("--nodes", "-n", type=int, default=None, help="nodes per interval")
    s.add_argument("--intervals", "-k", type=int, default=None, help="number of mesh intervals")
    s.add_argument("--solver", "-s", default=None, help="NLP backend (default ipopt)")
    s.add_argument("--param", "-p", action="append", default=[], metavar="NAME=VALUE",
                   help="problem setting, repeatable (e.g. target=2,300,300)")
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
                    help="print the entries as JSON (kind, name, package, version, loaded, error, ...)")
    from .bench.command import add_parser as _add_bench_parser

    _add_bench_parser(sub)
    return p


def _options(items: Sequence[str]) -> dict[str, Any]:
    from .errors import MethodOptionError
    from .params import _literal

    out = {}
    for item in items:
        if "=" not in item:
            raise MethodOptionError(f"--option expects NAME=VALUE, got {item!r}")
        k, _, v = item.partition("=")
        out[k.strip()] = _literal(v)
    return out


class _Live:
    """Live progress: iteration, objective, infeasibility, elapsed time.

    On a terminal a live status line (rich); otherwise (standard error redirected to a
    file or a pipe) a plain line every few seconds (:class:`ocp.progress.ProgressLines`).
    """

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.t0 = time.perf_counter()
        self.console = None
        self.status = None
        self.lines = None
        if enabled and not sys.stderr.isatty():
            from .progress import ProgressLines

            self.lines = ProgressLines(sys.stderr)
        elif enabled:
            from rich.console import Console

            self.console = Console(stderr=True)
            self.status = self.console.status("starting ...")
            self.status.__enter__()

    def __call__(self, it: int, f: float, inf: float, extras: dict) -> None:
        if self.lines is not None:
            self.lines(it, f, inf, extras)
        if self.status is not None:
            self.status.update(
                f"iteration {it:4d}  objective {f: .8e}  infeasibility {inf:.2e}  "
                f"[{time.perf_counter() - self.t0:.1f} s]"
            )

    def phase(self, text: str) -> None:
        """Show a stage after the iterations (e.g. "verifying"); as a plain line only when the
        run already wrote progress lines (a short solve stays silent)."""
        elapsed = time.perf_counter() - self.t0
        if self.status is not None:
            self.status.update(f"{text} ...  [{elapsed:.1f} s]")
        if self.lines is not None and self.lines.lines:
            self.lines.stream.write(f"ocp: {text}  elapsed {elapsed:.1f} s\n")
            self.lines.stream.flush()

    def close(self):
        if self.status is not None:
            self.status.__exit__(None, None, None)
            self.status = None


def _write_json(data: dict, target: str) -> None:
    text = json.dumps(data, indent=2)
    if target == "-":
        sys.stdout.write(text + "\n")
    else:
        from pathlib import Path

        Path(target).parent.mkdir(parents=True, exist_ok=True)
        Path(target).write_text(text + "\n")


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.10g}"
    return str(v)


_MESH_KEYS = ("iteration", "intervals", "nodes", "max_error", "final_time", "nlp_iterations",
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
        table.add_row(*(fmt[k].format(h[k]) if k in fmt else _fmt(h[k]) for k in _MESH_KEYS))
    return table


def cmd_solve(args) -> int:
    from . import registry
    from .params import parse_params
    from .solve import resolve_problem, solve
    from .verify import verify_counted

    cls = registry.get("problems", args.problem)
    settings = parse_params(args.param, cls)
    problem = resolve_problem(cls, **settings)
    opts = _options(args.option)
    live = _Live(not args.quiet and args.json != "-")
    try:
        sol = solve(problem, transcription=args.transcription, nodes=args.nodes,
                    intervals=args.intervals, solver=args.solver, options=opts,
                    transforms=args.transform or None, progress=live if live.enabled else None,
                    mesh_tolerance=args.mesh_tol, max_mesh_iterations=args.max_mesh_iter, verify=False)
        live.phase("verifying")
        verify_counted(sol)            # part of wall_time_s
    finally:
        live.close()
    summary = sol.summary()
    data = {k: summary.get(k) for k in JSON_KEYS}
    if sol.mesh_history is not None:
        data["mesh_history"] = [{k: h[k] for k in _MESH_KEYS} for h in sol.mesh_history]
    if args.json:
        _write_json(data, args.json)
    if args.plot:
        sol.plot(args.plot)
    if args.save:
        sol.save(args.save)
    if not args.quiet and args.json != "-":
        from rich.console import Console
        from rich.table import Table

        table = Table(title=f"{problem.name}: {sol.transcription} / {sol.solver}", show_header=False)
        for k in JSON_KEYS[3:]:
            if k != "mesh":               # the interval lengths: in --json, too long for the table
                table.add_row(k, _fmt(data[k]))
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
    if not sol.success:
        sys.stderr.write(f"ocp: solve did not succeed: status {sol.status} ({sol.message})\n")
        return 1
    return 0


def cmd_demo(args) -> int:
    """`ocp demo` (`make demo`): see :mod:`ocp.demo`."""
    from . import demo

    live = _Live(not args.quiet)
    try:
        res = demo.run(args.out, live=live, plugin_warnings=getattr(args, "plugin_warnings", None))
    finally:
        live.close()
    return 0 if res["paper"].success and res["refined"].success else 1


def cmd_list(args) -> int:
    from . import registry

    rows = registry.listing()
    for note in getattr(args, "plugin_warnings", []):
        sys.stderr.write(f"ocp: warning: {note}\n")
    if getattr(args, "json", False):
        _write_json({"entries": rows}, "-")
        return 0
    from .listing import format_listing

    sys.stdout.write(format_listing(rows, width=100) + "\n")   # plain text, <= 100 columns
    return 0


def _plugin_warning_catcher(sink: list[str], show):
    from .errors import OcpWarning, PluginWarning

    def catch(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, PluginWarning):
            sink.append(str(message))
        elif issubclass(category, OcpWarning):   # our own warnings: one line, no source echo
            sys.stderr.write(f"ocp: warning: {message}\n")
        else:
            show(message, category, filename, lineno, file, line)

    return catch


def main(argv: Sequence[str] | None = None) -> int:
    from .errors import OcpError

    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        with warnings.catch_warnings():
            # A broken or refused plugin is reported by `ocp list` (and by the error when it is
            # the one asked for), not as multi-line Python warnings on every command.
            args.plugin_warnings = []
            warnings.showwarning = _plugin_warning_catcher(args.plugin_warnings, warnings.showwarning)
            if args.command == "solve":
                return cmd_solve(args)
            if args.command == "demo":
                return cmd_demo(args)
            if args.command == "bench":
                from .bench.command import cmd_bench

                return cmd_bench(args)
            return cmd_list(args)
    except OcpError as exc:
        sys.stderr.write(f"ocp: error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("ocp: interrupted\n")
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
