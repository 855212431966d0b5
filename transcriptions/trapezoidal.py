"""Trapezoidal collocation on K segments.

On each segment of length h::

    X_{k+1} - X_k - (h/2) (f_k + f_{k+1}) = 0

with controls at both segment ends (shared between neighbours), the running
cost by the trapezoidal rule, a piecewise linear state and control.  Second
order.  ``nodes = K`` means K uniform segments; ``mesh`` gives non-uniform
segment fractions (see :class:`~transcriptions.segments.SegmentTranscription`).

Costates: the multiplier of segment k's defect is ``-lambda`` at the segment
midpoint; at the shared nodes the mapping of :mod:`transcriptions.costates`
averages the two neighbours (multipliers over interval weights), and the end
values are extrapolated linearly from the interior (second order).
"""

from __future__ import annotations

import numpy as np

from .base import Scheme
from .segments import SegmentTranscription


def trapezoidal_scheme() -> Scheme:
    """The trapezoidal scheme of one segment (points -1 and +1)."""
    return Scheme(
        points=np.array([-1.0, 1.0]),
        control=np.array([True, True]),
        A=np.array([[-1.0, 1.0]]),
        B=np.array([[1.0, 1.0]]),
        weights=np.array([1.0, 1.0]),
        state_interp=np.array([True, True]),
    )


class Trapezoidal(SegmentTranscription):
    """Trapezoidal collocation (``"trapezoidal"``); ``nodes`` = segments."""

    name = "trapezoidal"
    costate_end_order = 1

    def scheme(self, n: int) -> Scheme:
        return trapezoidal_scheme()
