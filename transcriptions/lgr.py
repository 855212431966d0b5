"""Legendre-Gauss-Radau (Radau pseudospectral) collocation.

The form of Garg et al. (2010) that GPOPS-II uses: on each interval the state
is a polynomial of degree N on the support {tau_1 = -1, ..., tau_N, +1} (the
N LGR points, which include -1, plus the non-collocated end +1), and the
dynamics are collocated at the N LGR points::

    sum_i D[k, i] X_i = (h/2) f(X_k, U_k, t_k),        k = 1..N

Controls live at the LGR points; the interval's end +1 carries a state only
(it is the next interval's first collocation point, so multi-interval meshes
have state continuity and a control at every interior boundary).  The running
cost uses the LGR weights.

Costates follow the Radau covector mapping (Garg et al. 2011):
``lambda_k = -nu_k / w_k`` at the LGR points and ``lambda(+1) = -D_{:,N+1}^T nu``
at the non-collocated end (signs as in :mod:`transcriptions.costates`).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .base import Layout, Scheme, Transcription
from .costates import collocation_costates
from .nodes import differentiation_matrix_at, legendre_gauss_radau


@lru_cache(maxsize=None)
def lgr_scheme(n: int) -> Scheme:
    """The Radau pseudospectral scheme with ``n`` LGR points on one interval."""
    x, w = legendre_gauss_radau(n)
    points = np.concatenate([x, [1.0]])
    A = differentiation_matrix_at(points, x)            # n x (n+1)
    B = np.eye(n)
    control = np.r_[np.ones(n, bool), False]
    interp = np.ones(n + 1, bool)
    return Scheme(points, control, A, B, w, interp).read_only()


class LGR(Transcription):
    """Legendre-Gauss-Radau pseudospectral transcription (``"lgr"``).

    ``nodes`` is the number of LGR collocation points per interval (the
    interval's state support has ``nodes + 1`` points) and ``intervals`` or
    ``mesh`` the mesh (GPOPS-II's hp form for ``intervals > 1``).
    """

    name = "lgr"
    default_nodes = 30
    min_nodes = 1

    def scheme(self, n: int) -> Scheme:
        return lgr_scheme(n)

    def costates(self, layout: Layout, lam_defect: np.ndarray, h: np.ndarray) -> np.ndarray:
        return collocation_costates(layout, lam_defect)
