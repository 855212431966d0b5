"""Legendre-Gauss (Gauss pseudospectral) collocation.

The standard form of Benson et al. (2006) and Garg et al. (2010), the seed
paper's Eq. 13-21: on each interval the state is a polynomial of degree N on
the support {-1, tau_1..tau_N} (the N LG points), the dynamics are collocated
at the N LG points, and the state at the interval's end (+1) follows from the
Gauss quadrature of the dynamics::

    sum_i D[k, i] X_i = (h/2) f(X_k, U_k, t_k),        k = 1..N
    X_end = X_0 + (h/2) sum_k w_k f(X_k, U_k, t_k)

Controls live at the LG points only; the running cost uses the LG weights.

Costates follow the Gauss pseudospectral covector mapping (Benson et al.
2006), including the initial and final costates, which are no collocation
points: ``lambda_k = -(nu_k / w_k + nu_F)``, ``lambda(t_f) = -nu_F``,
``lambda(t_0) = sum_k D_k0 nu_k - nu_F`` (``nu`` the multipliers of the
collocation defects, ``nu_F`` of the quadrature row, signs as in
:mod:`transcriptions.costates`).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .base import Layout, Scheme, Transcription
from .costates import collocation_costates
from .nodes import differentiation_matrix_at, legendre_gauss


@lru_cache(maxsize=None)
def lg_scheme(n: int) -> Scheme:
    """The Gauss pseudospectral scheme with ``n`` LG points on one interval."""
    x, w = legendre_gauss(n)
    support = np.concatenate([[-1.0], x])
    D = differentiation_matrix_at(support, x)            # n x (n+1)
    A = np.zeros((n + 1, n + 2))
    A[:n, : n + 1] = D
    A[n, 0], A[n, -1] = -1.0, 1.0
    B = np.vstack([np.eye(n), w[None, :]])
    points = np.concatenate([support, [1.0]])
    control = np.r_[False, np.ones(n, bool), False]
    interp = np.r_[np.ones(n + 1, bool), False]
    return Scheme(points, control, A, B, w, interp).read_only()


class LG(Transcription):
    """Legendre-Gauss pseudospectral transcription (``"lg"``).

    ``nodes`` is the number of LG collocation points per interval and
    ``intervals`` the number of mesh intervals (``intervals=1`` is the global
    Gauss pseudospectral method of the seed paper).
    """

    name = "lg"
    default_nodes = 30
    min_nodes = 1

    def scheme(self, n: int) -> Scheme:
        return lg_scheme(n)

    def costates(self, layout: Layout, lam_defect: np.ndarray, h: np.ndarray) -> np.ndarray:
        return collocation_costates(layout, lam_defect)
