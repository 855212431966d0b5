"""The least-squares normal step that relaxes an inconsistent QP subproblem.

When the linearised constraints ``l <= g + J d <= u``, ``lbx <= x + d <= ubx`` have no
solution, the SQP method does not solve an l1-elastic QP (an LP-like problem on which
OSQP's ADMM crawls: free-flying robot, 100000 iterations per QP) but, as the normal
step of Byrd-Omojokun / Vardi relaxation methods, the strongly convex least-squares QP

    min_{d, r}  1/2 |r|^2 + zeta/2 |d|^2
    s.t.        l - g <= J d + r <= u - g,   lbx - x <= d <= ubx - x,

and then the SQP subproblem with the rows relaxed by the residual ``r*`` that
``d_R`` leaves (``g + J d_R`` lies in the relaxed rows by construction, so the relaxed QP
is feasible however inaccurate ``d_R`` is).  :func:`relaxation` computes ``r*``
from ``d_R`` exactly, so OSQP's tolerance here only decides how good the relaxation is.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .active_set import refine
from .osqp_qp import INF, OsqpSubproblem, Pattern


class NormalStep:
    """The least-squares QP above; its own OSQP instance with a fixed pattern, set up on first
    use (variables ``(d, r)``, rows ``[J I; I 0]``)."""

    def __init__(self, J_rows: np.ndarray, J_cols: np.ndarray, m: int, n: int, settings: dict,
                 zeta: float = 1e-10):
        self.m, self.n, self.zeta = m, n, float(zeta)
        N = n + m
        self.P_pat = Pattern(np.arange(N), np.arange(N), (N, N))
        rows = np.concatenate([J_rows, np.arange(m), m + np.arange(n)])
        cols = np.concatenate([J_cols, n + np.arange(m), np.arange(n)])
        self.A_pat = Pattern(rows, cols, (m + n, N))
        self.j_pos = self.A_pat.positions(J_rows, J_cols)
        self.r_pos = self.A_pat.positions(np.arange(m), n + np.arange(m))
        self.i_pos = self.A_pat.positions(m + np.arange(n), np.arange(n))
        s = dict(settings)
        s.update(eps_abs=1e-6, eps_rel=1e-6, polishing=True, max_iter=max(4000, int(s.get("max_iter", 4000)) // 5))
        self.qp = OsqpSubproblem(self.P_pat, self.A_pat, s)
        self.Px = np.concatenate([np.full(n, self.zeta), np.ones(m)])
        self.P = sp.diags(self.Px, format="csc")
        self.iterations = 0
        self.refined = False

    def solve(self, J_vals: np.ndarray, l_qp: np.ndarray, u_qp: np.ndarray) -> np.ndarray | None:
        """``d_R`` (or None when OSQP fails); ``J_vals`` in the order of ``(J_rows, J_cols)``,
        ``l_qp, u_qp`` the SQP subproblem's row and bound limits (``m + n``)."""
        m, n = self.m, self.n
        # in units of the largest violation (OSQP's tolerances are absolute: unscaled, a
        # violation of 1e-5 is already "optimal" at d = 0)
        viol = np.maximum(0.0, np.maximum(l_qp[:m], -u_qp[:m]))
        viol_x = np.maximum(0.0, np.maximum(l_qp[m:], -u_qp[m:]))
        scale = max(float(viol.max(initial=0.0)), float(viol_x.max(initial=0.0)), 1e-300)
        Ax = np.zeros(self.A_pat.nnz)
        Ax[self.j_pos] = J_vals
        Ax[self.r_pos] = 1.0
        Ax[self.i_pos] = 1.0
        self.qp.update(Px=self.Px, Ax=Ax, q=np.zeros(n + m), l=l_qp / scale, u=u_qp / scale)
        s = self.qp.solve(x0=np.zeros(n + m))
        self.iterations = s.iterations
        if s.status not in ("solved", "inaccurate"):
            return None
        z = s.d
        # exact solution on the active set OSQP found (OSQP alone stops at 4000 iterations with
        # a residual far above the least-squares one: free-flying robot)
        A = self.A_pat.matrix.copy()
        A.data = Ax
        zr, _, ok = refine(self.P, np.zeros(n + m), A, l_qp / scale, u_qp / scale, z, s.y)
        if ok:
            z = zr
        self.refined = ok
        d = np.clip(z[:n] * scale, l_qp[m:], u_qp[m:])
        return d


def relaxation(Jd: np.ndarray, l_rows: np.ndarray, u_rows: np.ndarray) -> np.ndarray:
    """The residual ``r*`` that the linearised rows ``Jd`` (``= J d_R``) leave outside
    ``[l_rows, u_rows]``: positive above, negative below, zero inside."""
    return np.where(Jd > u_rows, Jd - u_rows, np.where(Jd < l_rows, Jd - l_rows, 0.0))


def relax(l_qp: np.ndarray, u_qp: np.ndarray, r: np.ndarray, m: int, margin: float = 1e-9):
    """The row limits moved by ``r`` on the violated side (equality rows: both), widened by a
    small ``margin`` relative to |r| so that ``d_R`` is strictly inside."""
    l2, u2 = l_qp.copy(), u_qp.copy()
    widened = r + np.sign(r) * (np.abs(r) * margin + margin)
    eq = l_qp[:m] == u_qp[:m]
    # an equality row moves as a whole (it stays an equality)
    u2[:m] += np.where(eq, r, np.maximum(widened, 0.0))
    l2[:m] += np.where(eq, r, np.minimum(widened, 0.0))
    return l2, u2
