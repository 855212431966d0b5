"""The l1-elastic QP of the SQP method, used when the QP subproblem is inconsistent.

:class:`_Elastic` relaxes the linearised constraints by nonnegative slacks
``p, r`` penalised by ``nu 1'(p + r)``; it is solved by its own
:class:`~solvers.sqp.osqp_qp.OsqpSubproblem` with a fixed pattern derived from
the main QP's.
"""

from __future__ import annotations

import math

import numpy as np

from .osqp_qp import INF, OsqpSubproblem, Pattern


class _Elastic:
    """The l1-elastic QP: min 1/2 d'Pd + q'd + nu 1'(p + r)  s.t.  l <= J d - p + r <= u (rows),
    bounds on d, p, r >= 0.  Its own OSQP instance, fixed pattern, set up on first use."""

    def __init__(self, P_pat: Pattern, A_pat: Pattern, settings: dict, m: int, n: int):
        self.m, self.n = m, n
        N = n + 2 * m
        Pe = Pattern(P_pat.rows, P_pat.cols, (N, N))
        A = A_pat.matrix
        Ac = A.tocoo()
        rows = [Ac.row, np.arange(m), np.arange(m), m + n + np.arange(m), m + n + m + np.arange(m)]
        cols = [Ac.col, n + np.arange(m), n + m + np.arange(m), n + np.arange(m), n + m + np.arange(m)]
        Ae = Pattern(np.concatenate(rows), np.concatenate(cols), (m + n + 2 * m, N))
        self.a_pos = Ae.positions(Ac.row, Ac.col)
        self.p_pos = Ae.positions(np.arange(m), n + np.arange(m))
        self.r_pos = Ae.positions(np.arange(m), n + m + np.arange(m))
        self.sp_pos = Ae.positions(m + n + np.arange(m), n + np.arange(m))
        self.sr_pos = Ae.positions(m + n + m + np.arange(m), n + m + np.arange(m))
        self.P_pat, self.A_pat, self.Pe, self.Ae = P_pat, A_pat, Pe, Ae
        self.qp = OsqpSubproblem(Pe, Ae, settings)
        self.qp.set_tolerance(1e-8)

    def solve(self, Px, Ax, q, l, u, nu):
        m, n = self.m, self.n
        # P pattern identical (same keys, different shape) -> same data order
        Pe_x = Px
        # the coo order of A's fixed pattern is that of a_pos (computed once at set-up)
        A = self.A_pat.matrix.copy()
        A.data = Ax
        Aex = np.zeros(self.Ae.nnz)
        Aex[self.a_pos] = A.tocoo().data
        Aex[self.p_pos] = -1.0
        Aex[self.r_pos] = 1.0
        Aex[self.sp_pos] = 1.0
        Aex[self.sr_pos] = 1.0
        qe = np.concatenate([q, nu * np.ones(2 * m)])
        le = np.concatenate([l, np.zeros(2 * m)])
        ue = np.concatenate([u, INF * np.ones(2 * m)])
        self.qp.update(Px=Pe_x, Ax=Aex, q=qe, l=le, u=ue)
        s = self.qp.solve()
        if s.status in ("solved", "inaccurate"):
            pr = np.maximum(s.d[n:], 0.0)
            s1 = float(pr.sum())
        else:
            s1 = math.inf
        return s, s1
