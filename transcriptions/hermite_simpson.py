"""Hermite-Simpson collocation (separated form) on K segments.

Each segment of length h has the points -1, 0 (midpoint) and +1, each with
a state and a control (the separated form: the midpoint state is a decision
variable).  The two defects per segment are the Hermite interpolation of the
midpoint state and the Simpson quadrature of the dynamics::

    X_m - (X_0 + X_1)/2 - (h/8) (f_0 - f_1) = 0
    X_1 - X_0 - (h/6) (f_0 + 4 f_m + f_1)  = 0

the running cost uses Simpson's rule.  Fourth order in the state.  ``nodes =
K`` means K uniform segments (2K + 1 points).

Costates: at the segment ends the average of the two neighbouring
segments' transversality values (:mod:`transcriptions.costates`), fourth
order; at t0 and tf a cubic extrapolation of the nearest interior nodes.  The
direct midpoint mapping ``-nu_Simpson`` (multiplier over the Simpson weight)
is only second order, like the separated form's midpoint control, so the
midpoint costates are interpolated by the cubic through the four nearest
nodes instead (fourth order).
"""

from __future__ import annotations

import numpy as np

from .base import Layout, Scheme
from .nodes import interpolation_matrix
from .segments import SegmentTranscription


def hermite_simpson_scheme() -> Scheme:
    """The separated Hermite-Simpson scheme of one segment (points -1, 0, +1)."""
    return Scheme(
        points=np.array([-1.0, 0.0, 1.0]),
        control=np.array([True, True, True]),
        A=np.array([[-0.5, 1.0, -0.5],
                    [-1.0, 0.0, 1.0]]),
        B=np.array([[0.25, 0.0, -0.25],
                    [1.0 / 3.0, 4.0 / 3.0, 1.0 / 3.0]]),
        weights=np.array([1.0 / 3.0, 4.0 / 3.0, 1.0 / 3.0]),
        state_interp=np.array([True, True, True]),
    )


class HermiteSimpson(SegmentTranscription):
    """Hermite-Simpson collocation, separated form (``"hermite-simpson"``); ``nodes`` = segments."""

    name = "hermite-simpson"
    costate_end_order = 3

    def scheme(self, n: int) -> Scheme:
        return hermite_simpson_scheme()

    def costates(self, layout: Layout, lam_defect: np.ndarray, h: np.ndarray) -> np.ndarray:
        lam = super().costates(layout, lam_defect, h)
        nodes = np.array([ids[0] for ids in layout.interval_points] + [layout.interval_points[-1][-1]])
        K = len(nodes) - 1
        m = min(4, K + 1)
        for k, ids in enumerate(layout.interval_points):
            sup = nodes[min(max(k - 1, 0), K + 1 - m): min(max(k - 1, 0), K + 1 - m) + m]
            tau = layout.tau
            lam[:, ids[1]] = (interpolation_matrix(tau[sup], tau[ids[1]]) @ lam[:, sup].T).ravel()
        return lam
