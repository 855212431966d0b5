"""Pseudospectral node maths: Gauss-type nodes, weights and barycentric operators.

All functions are plain numpy.  Nodes live on the reference interval [-1, 1].

* :func:`legendre_gauss`, :func:`legendre_gauss_radau`,
  :func:`legendre_gauss_lobatto` -- nodes and quadrature weights, computed by the
  Golub-Welsch eigenvalue method, polished by Newton steps on the defining
  Legendre polynomial, with weights from the closed-form expressions
  (accurate to ~1e-15 for n up to a few hundred).
* :func:`barycentric_weights`, :func:`interpolation_matrix`,
  :func:`differentiation_matrix`, :func:`differentiation_matrix_at`,
  :func:`lagrange_interpolate` -- Lagrange interpolation and differentiation on
  an arbitrary set of distinct support points via the barycentric formula.
"""

from __future__ import annotations

import numbers

import numpy as np

__all__ = [
    "legendre_gauss",
    "legendre_gauss_radau",
    "legendre_gauss_lobatto",
    "barycentric_weights",
    "interpolation_matrix",
    "differentiation_matrix",
    "differentiation_matrix_at",
    "lagrange_interpolate",
]

_NEWTON_STEPS = 2


# --------------------------------------------------------------------------- #
# helpers
# --------------------------------------------------------------------------- #
def _check_n(n: object, minimum: int) -> int:
    """Return ``n`` as a Python int, or raise ValueError if it is not an int >= minimum."""
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < minimum:
        raise ValueError(f"n must be an integer >= {minimum}, got {n!r}")
    return int(n)


def _legendre(m: int, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Evaluate P_m(x), P_{m-1}(x) and P_m'(x) (m >= 1) by the three-term recurrence."""
    p_prev, p = np.ones_like(x), x.copy()
    dp_prev, dp = np.zeros_like(x), np.ones_like(x)
    for k in range(1, m):
        p_prev, p = p, ((2 * k + 1) * x * p - k * p_prev) / (k + 1)
        dp_prev, dp = dp, ((2 * k + 1) * (p_prev + x * dp) - k * dp_prev) / (k + 1)
    return p, p_prev, dp


def _golub_welsch(diag: np.ndarray, offdiag: np.ndarray, mu0: float) -> tuple[np.ndarray, np.ndarray]:
    """Nodes (eigenvalues, ascending) and weights ``mu0 * v[0]**2`` of a Jacobi matrix."""
    if diag.size == 0:
        return np.empty(0), np.empty(0)
    jac = np.diag(diag)
    i = np.arange(diag.size - 1)
    jac[i, i + 1] = jac[i + 1, i] = offdiag
    nodes, vecs = np.linalg.eigh(jac)
    return nodes, mu0 * vecs[0] ** 2


def _symmetrise(x: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Enforce x_i = -x_{n-1-i} and w_i = w_{n-1-i} (for rules symmetric about 0)."""
    return 0.5 * (x - x[::-1]), 0.5 * (w + w[::-1])


def _as_support(x: np.ndarray) -> np.ndarray:
    """Validate support points: non-empty, 1-D, finite and pairwise distinct."""
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or x.size == 0:
        raise ValueError(f"x must be a non-empty 1-D array, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("x must contain only finite values")
    if np.any(np.diff(np.sort(x)) == 0.0):
        raise ValueError("x must contain distinct support points (duplicates found)")
    return x


def _as_weights(x: np.ndarray, w: np.ndarray | None) -> np.ndarray:
    """Return barycentric weights for ``x``: computed if ``w`` is None, else validated."""
    if w is None:
        return barycentric_weights(x)
    w = np.asarray(w, dtype=float)
    if w.shape != x.shape:
        raise ValueError(f"w must have the same shape as x {x.shape}, got {w.shape}")
    return w


def _as_points(y: np.ndarray | float) -> np.ndarray:
    y = np.asarray(y, dtype=float)
    if y.ndim > 1:
        raise ValueError(f"y must be a scalar or a 1-D array, got shape {y.shape}")
    return np.atleast_1d(y)


# --------------------------------------------------------------------------- #
# Gauss-type nodes and weights
# --------------------------------------------------------------------------- #
def legendre_gauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Legendre-Gauss (LG) nodes and weights.

    Parameters
    ----------
    n : int
        Number of nodes, ``n >= 1``.

    Returns
    -------
    x : numpy.ndarray, shape (n,)
        The roots of P_n, ascending, all in the open interval (-1, 1).
    w : numpy.ndarray, shape (n,)
        Quadrature weights; the rule is exact for polynomials of degree <= 2n-1.

    Notes
    -----
    Golub-Welsch on the Legendre Jacobi matrix (zero diagonal, off-diagonal
    ``k / sqrt(4k^2 - 1)``), Newton polishing on P_n, then
    ``w = 2 / ((1 - x^2) P_n'(x)^2)``; the result is symmetrised.
    """
    n = _check_n(n, 1)
    k = np.arange(1, n)
    x, _ = _golub_welsch(np.zeros(n), k / np.sqrt(4.0 * k**2 - 1.0), 2.0)
    for _ in range(_NEWTON_STEPS):
        p, _, dp = _legendre(n, x)
        x = x - p / dp
    _, _, dp = _legendre(n, x)
    w = 2.0 / ((1.0 - x**2) * dp**2)
    return _symmetrise(x, w)


def legendre_gauss_radau(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Legendre-Gauss-Radau (LGR) nodes and weights, including -1 (not +1).

    Parameters
    ----------
    n : int
        Number of nodes, ``n >= 1``.

    Returns
    -------
    x : numpy.ndarray, shape (n,)
        ``x[0] == -1`` exactly; the others are the roots of
        ``(P_{n-1}(x) + P_n(x)) / (1 + x)``, ascending, in (-1, 1).
    w : numpy.ndarray, shape (n,)
        Quadrature weights, ``w[0] == 2 / n**2``; exact for degree <= 2n-2.

    Notes
    -----
    Golub-Welsch on the Radau-modified Jacobi matrix (Golub 1973): the last
    diagonal entry becomes ``-1 - beta_{n-1} p_{n-2}(-1) / p_{n-1}(-1)``
    (monic Legendre p_k, ``beta_k = k^2 / (4k^2 - 1)``), so that -1 is an
    eigenvalue.  Interior nodes are Newton-polished and get the weights
    ``(1 - x) / (n^2 P_{n-1}(x)^2)``, evaluated in the equivalent but better
    conditioned form ``4 / ((1 - x) (P_{n-1}'(x) + P_n'(x))^2)``.
    """
    n = _check_n(n, 1)
    z = -1.0
    k = np.arange(n)
    beta = k**2 / (4.0 * k**2 - 1.0)  # beta[0] = 0
    ratio = 0.0  # p_{j-1}(z) / p_j(z) by the monic recurrence p_{j+1} = x p_j - beta_j p_{j-1}
    for j in range(1, n):
        ratio = 1.0 / (z - beta[j - 1] * ratio)
    diag = np.zeros(n)
    diag[-1] = z - beta[n - 1] * ratio
    x, _ = _golub_welsch(diag, np.sqrt(beta[1:]), 2.0)
    x[0] = z  # the smallest eigenvalue is -1 up to rounding
    xi = x[1:]
    for _ in range(_NEWTON_STEPS):
        if xi.size == 0:
            break
        p_n, p_nm1, dp_n = _legendre(n, xi)
        _, _, dp_nm1 = _legendre(n - 1, xi)
        g, dg = p_n + p_nm1, dp_n + dp_nm1
        xi = xi - g / (dg - g / (1.0 + xi))  # Newton on g / (1 + x)
    # (1 - x) / (n^2 P_{n-1}^2) == 4 / ((1 - x) g'^2) at the interior nodes; the
    # derivative form is insensitive to the rounding of x (1e-16 vs 1e-14 abs error).
    w = np.full(n, 2.0 / n**2)
    if n > 1:
        dg = _legendre(n, xi)[2] + _legendre(n - 1, xi)[2]
        w[1:] = 4.0 / ((1.0 - xi) * dg**2)
        x[1:] = xi
    return x, w


def legendre_gauss_lobatto(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Legendre-Gauss-Lobatto (LGL) nodes and weights, including -1 and +1.

    Parameters
    ----------
    n : int
        Number of nodes, ``n >= 2``.

    Returns
    -------
    x : numpy.ndarray, shape (n,)
        ``x[0] == -1`` and ``x[-1] == 1`` exactly; the interior nodes are the
        roots of P_{n-1}', ascending.
    w : numpy.ndarray, shape (n,)
        Quadrature weights ``2 / (n (n-1) P_{n-1}(x)^2)``; exact for degree <= 2n-3.

    Notes
    -----
    Interior nodes are the eigenvalues of the Jacobi matrix of the Jacobi
    polynomials P^{(1,1)}_{n-2} (zero diagonal, off-diagonal
    ``sqrt(k (k+2) / ((2k+1)(2k+3)))``), Newton-polished on P_{n-1}' using
    ``(1 - x^2) P'' = 2x P' - m(m+1) P``.  The result is symmetrised.
    """
    n = _check_n(n, 2)
    m = n - 1
    k = np.arange(1, n - 2)
    xi, _ = _golub_welsch(np.zeros(n - 2), np.sqrt(k * (k + 2) / ((2.0 * k + 1) * (2.0 * k + 3))), 4.0 / 3.0)
    for _ in range(_NEWTON_STEPS):
        if xi.size == 0:
            break
        p, _, dp = _legendre(m, xi)
        xi = xi - (1.0 - xi**2) * dp / (2.0 * xi * dp - m * (m + 1) * p)
    x = np.concatenate(([-1.0], xi, [1.0]))
    p, _, _ = _legendre(m, x)
    w = 2.0 / (n * m * p**2)
    x, w = _symmetrise(x, w)
    x[0], x[-1] = -1.0, 1.0
    return x, w


# --------------------------------------------------------------------------- #
# barycentric interpolation and differentiation
# --------------------------------------------------------------------------- #
def barycentric_weights(x: np.ndarray) -> np.ndarray:
    """Barycentric weights ``w_j = 1 / prod_{k != j} (x_j - x_k)``, up to a common factor.

    Parameters
    ----------
    x : numpy.ndarray, shape (n,)
        Distinct support points.

    Returns
    -------
    w : numpy.ndarray, shape (n,)
        The weights scaled so that ``max |w| == 1`` (only ratios matter).

    Notes
    -----
    Differences are divided by the capacity-like scale ``(max x - min x) / 4``
    so products stay O(1)-ish; if they still over/underflow, a sign/log-sum
    evaluation is used instead.

    Raises
    ------
    ValueError
        If ``x`` is not 1-D, not finite or contains duplicate points.
    """
    x = _as_support(x)
    n = x.size
    if n == 1:
        return np.ones(1)
    diff = (x[:, None] - x[None, :]) / ((x.max() - x.min()) / 4.0)
    np.fill_diagonal(diff, 1.0)
    with np.errstate(over="ignore", under="ignore", divide="ignore"):
        prod = np.prod(diff, axis=1)
        w = 1.0 / prod
    if np.all(np.isfinite(w)) and np.all(w != 0.0) and np.all(np.isfinite(prod)):
        return w / np.max(np.abs(w))
    logw = -np.sum(np.log(np.abs(diff)), axis=1)
    sign = np.prod(np.sign(diff), axis=1)
    return sign * np.exp(logw - logw.max())


def interpolation_matrix(x: np.ndarray, y: np.ndarray, w: np.ndarray | None = None) -> np.ndarray:
    """Lagrange interpolation matrix ``L[i, j] = ell_j(y_i)``.

    Parameters
    ----------
    x : numpy.ndarray, shape (n,)
        Distinct support points.
    y : numpy.ndarray, shape (m,)
        Evaluation points (a scalar is treated as shape (1,)).
    w : numpy.ndarray, shape (n,), optional
        Barycentric weights of ``x``; computed if omitted.

    Returns
    -------
    L : numpy.ndarray, shape (m, n)
        ``L @ f(x)`` is the degree-(n-1) interpolant of ``f`` evaluated at ``y``.
        Rows where ``y_i`` equals a support point are exact unit rows.

    Notes
    -----
    Barycentric formula of the second kind,
    ``ell_j(y) = (w_j / (y - x_j)) / sum_k w_k / (y - x_k)``.
    """
    x = _as_support(x)
    w = _as_weights(x, w)
    y = _as_points(y)
    exact = y[:, None] == x[None, :]
    hit = exact.any(axis=1)
    L = exact.astype(float)  # unit rows where y_i is a support point
    terms = w[None, :] / (y[~hit, None] - x[None, :])
    L[~hit] = terms / terms.sum(axis=1, keepdims=True)
    return L


def differentiation_matrix(x: np.ndarray, w: np.ndarray | None = None) -> np.ndarray:
    """Square differentiation matrix ``D[i, j] = ell_j'(x_i)``.

    Parameters
    ----------
    x : numpy.ndarray, shape (n,)
        Distinct support points.
    w : numpy.ndarray, shape (n,), optional
        Barycentric weights of ``x``; computed if omitted.

    Returns
    -------
    D : numpy.ndarray, shape (n, n)
        ``D @ f(x)`` is the derivative of the interpolant at the support
        points; exact for polynomials of degree <= n-1.

    Notes
    -----
    Off-diagonal ``D[i, j] = (w_j / w_i) / (x_i - x_j)``; the diagonal is the
    negative row sum of the off-diagonal entries (so ``D @ 1 == 0`` up to
    rounding of one summation).
    """
    x = _as_support(x)
    w = _as_weights(x, w)
    d = x[:, None] - x[None, :]
    np.fill_diagonal(d, 1.0)
    D = (w[None, :] / w[:, None]) / d
    np.fill_diagonal(D, 0.0)
    np.fill_diagonal(D, -D.sum(axis=1))
    return D


def differentiation_matrix_at(x: np.ndarray, y: np.ndarray, w: np.ndarray | None = None) -> np.ndarray:
    """Rectangular differentiation matrix ``D[i, j] = ell_j'(y_i)`` at arbitrary points.

    Parameters
    ----------
    x : numpy.ndarray, shape (n,)
        Distinct support points.
    y : numpy.ndarray, shape (m,)
        Evaluation points (a scalar is treated as shape (1,)).
    w : numpy.ndarray, shape (n,), optional
        Barycentric weights of ``x``; computed if omitted.

    Returns
    -------
    D : numpy.ndarray, shape (m, n)
        Rows where ``y_i`` equals a support point ``x_k`` are identical to row
        ``k`` of :func:`differentiation_matrix`.  For the Gauss pseudospectral
        method use ``x = [-1, LG nodes]`` and ``y = LG nodes``.

    Notes
    -----
    With ``S = sum_k w_k / (y - x_k)`` and ``T = sum_k w_k / (y - x_k)^2``,
    ``ell_j'(y) = ell_j(y) (T / S - 1 / (y - x_j))``.  This form cancels badly
    for ``j`` = the support point nearest to ``y``, so that entry is taken as
    the negative sum of the others (rows sum to zero).
    """
    x = _as_support(x)
    w = _as_weights(x, w)
    y = _as_points(y)
    exact = y[:, None] == x[None, :]
    hit = exact.any(axis=1)
    D = np.empty((y.size, x.size))
    if hit.any():
        D[hit] = differentiation_matrix(x, w)[np.argmax(exact[hit], axis=1)]
    inv = 1.0 / (y[~hit, None] - x[None, :])
    terms = w[None, :] * inv
    S = terms.sum(axis=1, keepdims=True)
    T = (terms * inv).sum(axis=1, keepdims=True)
    Df = (terms / S) * (T / S - inv)
    rows, nearest = np.arange(Df.shape[0]), np.argmax(np.abs(inv), axis=1)
    Df[rows, nearest] = 0.0
    Df[rows, nearest] = -Df.sum(axis=1)
    D[~hit] = Df
    return D


def lagrange_interpolate(
    x: np.ndarray, values: np.ndarray, y: np.ndarray | float, w: np.ndarray | None = None
) -> np.ndarray:
    """Evaluate the Lagrange interpolant of ``values`` on support ``x`` at ``y``.

    Parameters
    ----------
    x : numpy.ndarray, shape (n,)
        Distinct support points.
    values : numpy.ndarray, shape (n,) or (n, k)
        Function values at ``x`` (one column per component).
    y : numpy.ndarray of shape (m,), or float
        Evaluation points.
    w : numpy.ndarray, shape (n,), optional
        Barycentric weights of ``x``; computed if omitted.

    Returns
    -------
    numpy.ndarray
        Shape ``(m,)`` / ``(m, k)`` for array ``y``; ``()`` / ``(k,)`` for scalar ``y``.
    """
    values = np.asarray(values, dtype=float)
    x = _as_support(x)
    if values.ndim not in (1, 2) or values.shape[0] != x.size:
        raise ValueError(f"values must have shape ({x.size},) or ({x.size}, k), got {values.shape}")
    result = interpolation_matrix(x, y, w) @ values
    return result[0] if np.ndim(y) == 0 else result
