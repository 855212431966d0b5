"""What every ``ocp`` command shares: the ``--json`` keys, a one-line-error argument parser,
live progress, option parsing, JSON output and the guarded run of a command.

:mod:`ocp.cli` (``ocp solve``, ``ocp list``), :mod:`ocp.demo` and :mod:`ocp.bench.command` build on
it; it imports none of them.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time
import warnings
from contextlib import contextmanager
from typing import Any, Callable, Sequence

from .errors import MethodOptionError, OcpError, OcpWarning, PluginWarning
from .params import literal_value

#: The ``--json`` keys (a contract: extended, never renamed).  ``max_path_violation`` and
#: ``max_bound_violation`` are the dense-grid figures of :func:`ocp.verify.verify_solution`
#: (path constraints / state and control bounds between the nodes, in their own units);
#: ``wall_time_s`` includes the verification (``verify_time_s``).
JSON_KEYS = ("problem", "transcription", "solver", "nodes", "status", "success", "objective",
             "final_time", "terminal_error", "max_path_violation", "propagation_error",
             "iterations", "wall_time_s", "solve_time_s", "n_variables", "n_constraints",
             "intervals", "mesh", "max_bound_violation", "verify_time_s", "parameters")


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line ``ocp: error: ...`` and exit 2."""

    def error(self, message: str):  # one line, exit 2
        self.exit(2, f"ocp: error: {message}\n")


def parse_options(items: Sequence[str], flag: str = "--option") -> dict[str, Any]:
    """``NAME=VALUE`` items as a dict (values read as Python literals, numbers, booleans)."""
    out = {}
    for item in items:
        if "=" not in item:
            raise MethodOptionError(f"{flag} expects NAME=VALUE, got {item!r}")
        k, _, v = item.partition("=")
        out[k.strip()] = literal_value(v)
    return out


class LiveProgress:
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


def write_json(data: dict, target: str) -> None:
    """``data`` as indented JSON to the file ``target``, atomically (``-``: standard output)."""
    text = json.dumps(data, indent=2)
    if target == "-":
        sys.stdout.write(text + "\n")
    else:
        from .files import write_text_atomic

        write_text_atomic(target, text + "\n")


def format_value(v: Any) -> str:
    """A value for a table cell (floats to 10 significant digits)."""
    if isinstance(v, float):
        return f"{v:.10g}"
    return str(v)


def plugin_warning_catcher(sink: list[str], show):
    """A ``warnings.showwarning`` that collects plugin warnings in ``sink``, prints ocpkit's own
    as one line, and hands the rest to ``show``."""
    def catch(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, PluginWarning):
            sink.append(str(message))
        elif issubclass(category, OcpWarning):   # our own warnings: one line, no source echo
            sys.stderr.write(f"ocp: warning: {message}\n")
        else:
            show(message, category, filename, lineno, file, line)

    return catch


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where Python gets control: a terminated command stops as an interrupted one
    (an interrupted solve keeps its last iterate, a mesh refinement its best solution, both are
    written) instead of dying with nothing saved."""


@contextmanager
def terminate_as_interrupt():
    """During an ``ocp`` command, SIGTERM raises :class:`Terminated` (a ``KeyboardInterrupt``); the
    IPOPT backend then also turns it into a clean stop of the solve (``solvers.ipopt``)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise Terminated(f"terminated ({signal.Signals(signum).name})")

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def run_guarded(command: Callable[[Any], int], args: Any) -> int:
    """Run an ``ocp`` command: a user error (:class:`ocp.OcpError`) is one line ``ocp: error: ...``
    and exit status 2, Ctrl-C exit status 130, SIGTERM 143 (when nothing was left to save; a solve
    that was stopped returns its result and exits 1); plugin warnings are collected in
    ``args.plugin_warnings`` (``ocp list`` reports them) instead of being printed."""
    try:
        with warnings.catch_warnings(), terminate_as_interrupt():
            args.plugin_warnings = []
            warnings.showwarning = plugin_warning_catcher(args.plugin_warnings, warnings.showwarning)
            return command(args)
    except OcpError as exc:
        sys.stderr.write(f"ocp: error: {one_line(str(exc))}\n")
        return 2
    except Terminated:
        sys.stderr.write("ocp: terminated (SIGTERM)\n")
        return 143
    except KeyboardInterrupt:
        sys.stderr.write("ocp: interrupted\n")
        return 130


def one_line(text: str) -> str:
    """A message on one line (an error's text may carry a CasADi or plugin traceback's newlines)."""
    return " ".join(part.strip() for part in text.splitlines() if part.strip())
