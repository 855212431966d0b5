"""Chebyshev-Gauss pseudospectral collocation, as an ocpkit transcription plugin.

The Gauss pseudospectral method with the Chebyshev-Gauss points in place of
the Legendre-Gauss ones (Tang, Wei et al., "Chebyshev-Gauss pseudospectral
method for solving optimal control problems", Acta Astronautica 2015).  On each
mesh interval, in local time xi in [-1, 1], the state is the polynomial of
degree N on the support {-1, xi_1 .. xi_N}, with the N Chebyshev-Gauss points

    xi_k = -cos((2k - 1) pi / (2N)),    k = 1..N

(the roots of the Chebyshev polynomial T_N).  The dynamics are collocated at
the N points and the state at the interval's end follows from quadrature::

    sum_i D[k, i] X_i = (h/2) f(X_k, U_k, t_k),        k = 1..N
    X_end = X_0 + (h/2) sum_k w_k f(X_k, U_k, t_k)

with Fejer's first quadrature rule ``w`` (positive weights, exact for
polynomials of degree N - 1, which is the degree of the state polynomial's
derivative: the end-point relation is the polynomial's own value at +1).
Controls live at the N points; the running cost uses the same weights.

This is everything a transcription plugin has to provide: ``scheme(n)``
returning a :class:`transcriptions.base.Scheme`.  The shared assembly
(:class:`transcriptions.base.Transcription`) does the decision vector,
bounds, scaling, guesses, path and boundary constraints, the NLP and the
:class:`ocp.Solution`.
"""

from __future__ import annotations

import numpy as np

from transcriptions.base import Scheme, Transcription
from transcriptions.nodes import differentiation_matrix_at


def chebyshev_gauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev-Gauss points and Fejer's first-rule weights on [-1, 1].

    Parameters
    ----------
    n : int
        Number of points, ``n >= 1``.

    Returns
    -------
    x : numpy.ndarray, shape (n,)
        ``-cos((2k - 1) pi / (2n))``, increasing, symmetric about 0.
    w : numpy.ndarray, shape (n,)
        ``w_k = (2/n) (1 - 2 sum_{j=1}^{n//2} cos(2 j theta_k) / (4 j^2 - 1))``;
        positive, sum 2, exact for polynomials of degree ``n - 1``.
    """
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise ValueError(f"n must be a whole number >= 1, got {n!r}")
    n = int(n)
    theta = (2 * np.arange(1, n + 1) - 1) * np.pi / (2 * n)
    x = -np.cos(theta)
    x = 0.5 * (x - x[::-1])  # exact symmetry
    j = np.arange(1, n // 2 + 1)
    w = (2.0 / n) * (1.0 - 2.0 * (np.cos(2.0 * np.outer(theta, j)) / (4.0 * j**2 - 1.0)).sum(axis=1))
    return x, w


def chebyshev_scheme(n: int) -> Scheme:
    """The Chebyshev-Gauss pseudospectral scheme of one interval with ``n`` points."""
    x, w = chebyshev_gauss(n)
    support = np.concatenate([[-1.0], x])
    D = differentiation_matrix_at(support, x)            # n x (n+1)
    A = np.zeros((n + 1, n + 2))
    A[:n, : n + 1] = D
    A[n, 0], A[n, -1] = -1.0, 1.0
    B = np.vstack([np.eye(n), w[None, :]])
    points = np.concatenate([support, [1.0]])
    control = np.r_[False, np.ones(n, bool), False]
    interp = np.r_[np.ones(n + 1, bool), False]
    return Scheme(points, control, A, B, w, interp)


class ChebyshevGauss(Transcription):
    """Chebyshev-Gauss pseudospectral transcription (plugin ``"chebyshev"``).

    ``nodes`` is the number of Chebyshev-Gauss collocation points per
    interval, ``intervals`` the number of mesh intervals.  Converges
    spectrally on smooth problems, like the Legendre-Gauss method.
    """

    name = "chebyshev"
    default_nodes = 20
    min_nodes = 1

    def scheme(self, n: int) -> Scheme:
        return chebyshev_scheme(n)
