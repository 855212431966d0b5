"""The front end's guard around a user's progress callback.

Backends report each iteration through ``progress(iteration, objective,
infeasibility, extras)``.  A user callback that raises must end the solve with a
status, never a traceback, on every backend.  :class:`GuardedProgress` catches
the exception, remembers it, and raises ``KeyboardInterrupt`` in its place: every
backend already treats an interruption as "stop now and return the last
iterate".  The front end then sets the status: ``interrupted`` for a real
Ctrl-C, ``error`` (with the callback's exception in the message) otherwise.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from .nlp import NLPResult


class GuardedProgress:
    """Wraps ``progress``; see the module docstring."""

    def __init__(self, progress: Callable | None):
        self.progress = progress
        self.exception: BaseException | None = None

    def __call__(self, it, f, inf, extras):
        if self.progress is None:
            return None
        try:
            return self.progress(it, f, inf, extras)
        except BaseException as exc:  # noqa: BLE001 - turned into a status by finish()
            self.exception = exc
            raise KeyboardInterrupt(f"progress callback raised {type(exc).__name__}") from exc

    def finish(self, result: NLPResult) -> NLPResult:
        """Set the status and message of ``result`` after a callback exception."""
        exc = self.exception
        if exc is None:
            return result
        if isinstance(exc, KeyboardInterrupt):
            result.status = "interrupted"
            result.message = "interrupted by the user (KeyboardInterrupt)"
        else:
            result.status = "error"
            result.message = f"the progress callback raised {type(exc).__name__}: {exc}"
        return result


def interrupted_result(nlp, backend_name: str, guard: GuardedProgress) -> NLPResult:
    """The result when a backend let the interruption escape (its last iterate is lost: x0)."""
    x = np.asarray(nlp.x0, float)
    res = NLPResult(x=x, f=math.nan, g=np.full(nlp.m, math.nan), status="interrupted",
                    message="interrupted by the user", backend=backend_name,
                    native_status="KeyboardInterrupt")
    try:
        res.f = nlp.functions.f(x)
        res.g = nlp.functions.g(x)
    except Exception:  # noqa: BLE001 - the initial point is only informative here
        pass
    res.message += " (the backend returned no iterate: the initial point is reported)"
    return guard.finish(res)


#: Seconds between two progress lines when the output is not a terminal.
LINE_EVERY_S = 5.0


class ProgressLines:
    """A progress callback that writes one plain line every few seconds.

    For output that is not a terminal (a log file, CI), where a live display shows
    nothing: ``ocp: iteration 41  objective 1.25392881e+01  infeasibility 3.1e-09  elapsed 5.0 s``
    at most every ``every`` seconds (default :data:`LINE_EVERY_S`).

    Parameters
    ----------
    stream : file-like
        Where the lines go (the CLI: standard error).
    every : float, optional
        Seconds between two lines.
    """

    def __init__(self, stream, every: float | None = None):
        import time

        self.stream = stream
        self.every = LINE_EVERY_S if every is None else float(every)
        self.t0 = self.last = time.perf_counter()
        self.lines = 0

    def __call__(self, it: int, f: float, inf: float, extras: dict) -> None:
        import time

        now = time.perf_counter()
        if now - self.last < self.every:
            return
        self.last = now
        self.lines += 1
        self.stream.write(f"ocp: iteration {it:d}  objective {f: .8e}  infeasibility {inf:.1e}  "
                          f"elapsed {now - self.t0:.1f} s\n")
        self.stream.flush()
