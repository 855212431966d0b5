"""Plugins that load but break the extension contract in the ways a plugin author might."""

import numpy as np

from solvers.ipopt import Ipopt
from solvers.base import Backend
from transcriptions.base import Scheme, Transcription
from transcriptions.lg import lg_scheme


class _LooseScheme(Scheme):
    def __post_init__(self):  # skip Scheme's own asserts, as a careless subclass might
        pass


class BadScheme(Transcription):
    """A scheme whose B matrix misses the quadrature row."""

    name = "bad-scheme"

    def scheme(self, n):
        good = lg_scheme(n)
        return _LooseScheme(good.points, good.control, good.A, good.B[:-1], good.weights, good.state_interp)


class DictBackend(Backend):
    """Returns a dict instead of an ocp.NLPResult."""

    name = "bad-result"

    def solve(self, nlp, progress=None):
        return {"x": np.asarray(nlp.x0), "f": 0.0, "status": "optimal"}


class BadStatus(Ipopt):
    """Solves with IPOPT, then reports a status that is not one of ocp.STATUSES."""

    name = "bad-status"

    def solve(self, nlp, progress=None):
        result = super().solve(nlp, progress)
        result.status = "converged"
        return result


class BadApply:
    """A transform whose apply() returns the problem alone, not (problem, inverse_data)."""

    name = "bad-apply"

    def apply(self, problem):
        return problem

    def invert(self, solution, data):
        return solution


class NotAProblem:
    """Registered as a problem but is not an ocp.OptimalControlProblem."""

    name = "not-a-problem"
