"""Costate estimates from the multipliers of the collocation defects.

Every transcription writes its dynamics as the linear defect
``A X - (h/2) B F = 0`` per interval (see :class:`transcriptions.base.Scheme`)
and its running cost as ``(h/2) sum_c w_c L_c``.  With the NLP Lagrangian
``J + nu^T (A X - (h/2) B F) + ...`` (``nu`` the multipliers of the physical
defects, the sign convention of :class:`ocp.nlp.NLPResult`), stationarity with
respect to the dynamics at collocation point ``c`` reads
``(h/2) w_c dL/d(.) - (h/2) (B^T nu)_c df/d(.) = 0``, so that::

    lambda(t_c) = -(B^T nu)_c / w_c                           (collocation points)

is the costate of the Hamiltonian ``H = L + lambda^T f``.  Points shared by
two intervals sum both intervals' ``B^T nu`` and weights.  For the Gauss
pseudospectral method (``B = [I; w^T]``) this is Benson et al. (2006):
``lambda_k = -(nu_k / w_k + nu_F)``; for the Radau method (``B = I``) Garg et
al. (2011): ``lambda_k = -nu_k / w_k``.

The state stationarity at an interval's first and last point gives one-sided
estimates, the discrete transversality conditions::

    lambda(end of interval k)   = -(A_k^T nu_k)_end           ("left" value)
    lambda(start of interval k) = +(A_k^T nu_k)_start         ("right" value)

They are used at the points that are no collocation points (LG: ``lambda(t_f)
= -nu_F`` and ``lambda(t_0) = sum_k D_k0 nu_k - nu_F``, Benson's final and
initial costates; LGR: ``lambda(+1) = -D_{:,N+1}^T nu``), averaged where two
intervals meet, with weights inversely proportional to the interval lengths
(the one-sided values are off by about ``-/+ c h lambda'``, so this weighting
cancels the first-order term on non-uniform meshes).  For the low-order methods (``at_interval_ends=True``) they
are used at every segment end: the average of the left and right values is
second order (trapezoidal) or fourth order (Hermite-Simpson) accurate, while
the one-sided values at t0 and tf are only first order, so those two are
extrapolated from the interior (:func:`extrapolate_ends`).
"""

from __future__ import annotations

import numpy as np


def collocation_costates(layout, lam_defect: np.ndarray, at_interval_ends: bool = False) -> np.ndarray:
    """The covector mapping of any :class:`~transcriptions.base.Scheme` mesh.

    Parameters
    ----------
    layout : transcriptions.base.Layout
        The layout of the transcribed problem.
    lam_defect : ndarray, shape (nx, n_defects)
        Multipliers of the physical defects ``A X - (h/2) B F`` (objective in
        physical units), columns in the order of the stacked interval defects.
    at_interval_ends : bool
        Use the (averaged) transversality values at every interval end point,
        also where it is a collocation point (low-order methods).

    Returns
    -------
    ndarray, shape (nx, n_points)
        Costate estimates at every point of the layout.
    """
    nu = np.asarray(lam_defect, float)
    nx = nu.shape[0]
    npts, nc = len(layout.tau), len(layout.colloc)
    BtNu = np.zeros((nx, nc))
    wq = np.zeros(nc)
    side_sum = np.zeros((nx, npts))
    side_cnt = np.zeros(npts)
    r0 = 0
    for k, sc in enumerate(layout.schemes):
        frac = 0.5 * (layout.boundaries[k + 1] - layout.boundaries[k])
        nd = sc.A.shape[0]
        nuk = nu[:, r0:r0 + nd]
        cids = layout.interval_colloc[k]
        np.add.at(BtNu.T, cids, (frac * (nuk @ sc.B)).T)
        np.add.at(wq, cids, frac * sc.weights)
        ids = layout.interval_points[k]
        AtNu = nuk @ sc.A                       # (nx, n_p)
        side_sum[:, ids[0]] += AtNu[:, 0] / frac
        side_sum[:, ids[-1]] -= AtNu[:, -1] / frac
        side_cnt[ids[0]] += 1.0 / frac
        side_cnt[ids[-1]] += 1.0 / frac
        r0 += nd
    lam = np.full((nx, npts), np.nan)
    lam[:, layout.colloc] = -BtNu / wq[None, :]
    ends = side_cnt > 0
    use = ends.copy()
    if not at_interval_ends:
        use[layout.colloc] = False
    lam[:, use] = side_sum[:, use] / side_cnt[use]
    return lam


def extrapolate_ends(t: np.ndarray, lam: np.ndarray, order: int = 1) -> np.ndarray:
    """Values at ``t[0]`` and ``t[-1]`` from a polynomial through the nearest interior points.

    ``lam`` has shape (nx, len(t)); the polynomial of degree ``order`` goes
    through ``lam`` at ``t[1 .. order+1]`` (and mirrored at the other end).
    Returns the two extrapolated columns, shape (nx, 2).
    """
    t = np.asarray(t, float)
    lam = np.asarray(lam, float)
    order = min(order, len(t) - 2)
    out = np.zeros((lam.shape[0], 2))
    for col, end, near in ((0, 0, np.arange(1, order + 2)),
                           (1, len(t) - 1, np.arange(len(t) - 2 - order, len(t) - 1))):
        tn = (t[near] - t[end]) / (t[near].max() - t[near].min() + 1e-300)
        V = np.vander(tn, order + 1)
        coef = np.linalg.solve(V, lam[:, near].T)          # (order+1, nx)
        out[:, col] = coef[-1]                              # value at t[end] (tn = 0)
    return out
