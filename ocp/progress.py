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
