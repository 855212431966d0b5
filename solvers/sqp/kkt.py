"""The working-set KKT matrix of the SQP method on a pattern fixed once per solve.

For a working set ``W`` (rows held at a side, variables fixed at a bound) the QP step solves

    [ H_FF + delta I    J_WF^T     ] [d_F]   [ -grad_F - H_FX d_X ]
    [ J_WF              -delta_c I ] [y_W] = [ b_W - J_WX d_X     ]

with ``F`` the free and ``X`` the fixed variables.  The matrix is stored as one
``(n + m) x (n + m)`` upper triangle whose pattern holds *every* row and variable:

* a fixed variable keeps its row and column with zero values and a 1 on the diagonal
  (``d_j`` equals its bound step);
* a row outside ``W`` keeps its row with zero values and ``-1`` on the diagonal (its
  multiplier is 0).

So a change of the working set changes values only, the analysis (ordering, symbolic
factorisation) of :class:`solvers.sqp.mumps.Mumps` is done once, and every iteration is a
numeric factorisation.  The matrix of a working set with a reduced Hessian that is positive
definite and independent active rows has exactly ``m`` negative eigenvalues; that is the
inertia :meth:`KKT.factor` asks for, with IPOPT's rule for ``delta`` (first 0, then
``delta_last / 3`` or 1e-4, times 8 or, the first time, 100, until the inertia is right) and
``delta_c = 1e-8`` when MUMPS finds the matrix singular (dependent active rows).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .mumps import Mumps


def _positions(keys_sorted: np.ndarray, keys: np.ndarray) -> np.ndarray:
    return np.searchsorted(keys_sorted, keys)


class FixedCsr:
    """A CSR matrix whose pattern is set once: products take the values in the order of the
    pattern's entries ``(rows, cols)`` (one triangle, mirrored, when ``symmetric``); only the
    value array of the one scipy matrix is rewritten (a gather by a fixed index map)."""

    def __init__(self, rows, cols, shape, symmetric: bool = False):
        rows, cols = np.asarray(rows, np.int64), np.asarray(cols, np.int64)
        src = np.arange(len(rows))
        if symmetric:
            off = rows != cols
            rows, cols = np.concatenate([rows, cols[off]]), np.concatenate([cols, rows[off]])
            src = np.concatenate([src, src[off]])
        order = np.lexsort((cols, rows))
        self.src = src[order]
        indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=shape[0]))])
        self.M = sp.csr_matrix((np.zeros(len(order)), cols[order], indptr), shape=shape)

    def times(self, values: np.ndarray, v: np.ndarray, fresh: bool = True) -> np.ndarray:
        """The matrix with ``values`` times ``v`` (``fresh=False``: the values of the last call)."""
        if fresh:
            self.M.data[:] = values[self.src]
        return self.M @ v


@dataclass
class InertiaState:
    """IPOPT's memory of the last inertia correction (``delta_w^last``)."""

    last: float = 0.0
    delta_min: float = 1e-20
    delta_max: float = 1e40
    delta_0: float = 1e-4
    grow: float = 8.0
    grow_first: float = 100.0
    shrink: float = 1.0 / 3.0
    needed: bool = False        # the last factorisation needed delta > 0

    def next(self, delta: float) -> float:
        """IPOPT's next trial after ``delta`` gave the wrong inertia: from 0 to ``delta_0`` (or
        ``delta_last / 3``), then 8x (100x while no correction was ever needed)."""
        if delta == 0.0:
            return self.delta_0 if self.last == 0.0 else max(self.delta_min, self.shrink * self.last)
        return delta * (self.grow_first if self.last == 0.0 else self.grow)


class KKT:
    """The fixed-pattern KKT matrix (see the module docstring) and its factorisation.

    Parameters
    ----------
    n, m : int
        Numbers of variables and rows.
    h_rows, h_cols : numpy.ndarray
        Pattern of the upper triangle of the Hessian (``h_rows <= h_cols``).
    j_rows, j_cols : numpy.ndarray
        Pattern of the Jacobian.
    """

    def __init__(self, n: int, m: int, h_rows, h_cols, j_rows, j_cols):
        self.n, self.m = n, m
        N = n + m
        self.h_rows, self.h_cols = np.asarray(h_rows, np.int64), np.asarray(h_cols, np.int64)
        self.j_rows, self.j_cols = np.asarray(j_rows, np.int64), np.asarray(j_cols, np.int64)
        ar_n, ar_m = np.arange(n, dtype=np.int64), np.arange(m, dtype=np.int64)
        r = np.concatenate([self.h_rows, ar_n, self.j_cols, n + ar_m])
        c = np.concatenate([self.h_cols, ar_n, n + self.j_rows, n + ar_m])
        keys = c * N + r
        uniq = np.unique(keys)
        self.rows, self.cols = uniq % N, uniq // N
        self.nnz = len(uniq)
        self.h_pos = _positions(uniq, self.h_cols * N + self.h_rows)
        self.x_diag = _positions(uniq, ar_n * N + ar_n)
        self.j_pos = _positions(uniq, (n + self.j_rows) * N + self.j_cols)
        self.c_diag = _positions(uniq, (n + ar_m) * N + (n + ar_m))
        self.values = np.zeros(self.nnz)
        self._masks = None
        self._K_stale = True
        self._K = FixedCsr(self.rows, self.cols, (N, N), symmetric=True)
        self._H = FixedCsr(self.h_rows, self.h_cols, (n, n), symmetric=True)
        self._J = FixedCsr(self.j_rows, self.j_cols, (m, n))
        self._JT = FixedCsr(self.j_cols, self.j_rows, (n, m))
        self.solver = Mumps(self.rows, self.cols, N)
        self.inertia = InertiaState()
        self.delta = 0.0            # delta of the current factorisation
        self.delta_c = 0.0
        self.shift = 0.0
        self.residual = 0.0
        self.factorizations = 0
        self._free = None

    def reset(self) -> None:
        """Forget a solve's state (inertia memory, counters); the pattern and the analysis stay."""
        self.inertia = InertiaState()
        self.delta = self.delta_c = self.shift = self.residual = 0.0
        self.factorizations = 0
        self._masks = None
        self._K_stale = True

    # -- products with the pieces -----------------------------------------------------------
    def hess_times(self, hv: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``H v`` for the upper-triangle values ``hv`` (the full symmetric H)."""
        return self._H.times(hv, v)

    def jac_times(self, jv: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``J v``."""
        return self._J.times(jv, v)

    def jac_t_times(self, jv: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``J^T y``."""
        return self._JT.times(jv, y)

    def times(self, z: np.ndarray) -> np.ndarray:
        """The current KKT matrix (``values``) times ``z``."""
        fresh = self._K_stale
        self._K_stale = False
        return self._K.times(self.values, z, fresh)

    # -- assembly ------------------------------------------------------------------------
    def assemble(self, hv: np.ndarray, jv: np.ndarray, free_x: np.ndarray, work_g: np.ndarray,
                 x_add, delta_c: float, row_diag=None) -> None:
        """Values of the working-set matrix: ``free_x`` marks the free variables, ``work_g`` the
        rows in the working set (equality rows included); ``x_add`` (scalar or per variable) is
        added to the free variables' diagonal, ``-(row_diag + delta_c)`` is the diagonal of the
        working rows (``row_diag``: e.g. the inverse slack weights of an interior-point step)."""
        K = self.values
        masks = self._masks
        if masks is None or masks[0] is not free_x or masks[1] is not work_g:
            # the pieces a working set keeps (the same arrays over a phase: computed once)
            masks = self._masks = (free_x, work_g, free_x[self.h_rows] & free_x[self.h_cols],
                                   work_g[self.j_rows] & free_x[self.j_cols])
        K[:] = 0.0
        K[self.h_pos] = np.where(masks[2], hv, 0.0)
        K[self.x_diag] = np.where(free_x, K[self.x_diag] + x_add, 1.0)
        K[self.j_pos] = np.where(masks[3], jv, 0.0)
        rd = delta_c if row_diag is None else row_diag + delta_c
        K[self.c_diag] = np.where(work_g, -rd, -1.0)
        self._work = work_g
        self._K_stale = True

    def factor(self, hv, jv, free_x, work_g, deadline=None, delta_start: float = 0.0, shift=0.0,
               row_diag=None, inertia: InertiaState | None = None, working_set: bool = True) -> str:
        """Factorise the working-set matrix with the least inertia-correcting ``delta`` (IPOPT's
        rule, see the module docstring), starting at ``delta_start``.

        Returns ``"ok"``; ``"dependent"`` when the working rows are dependent (more of them than
        free variables, nothing factorised; or null pivots exactly where negative ones are
        missing, also with ``delta_c``); ``"inertia"`` when no ``delta`` up to 1e40 gives the
        inertia.  ``shift`` (scalar or per variable: a Levenberg-Marquardt
        term, the barrier's Sigma) is added to the Hessian's diagonal on top of ``delta``;
        ``row_diag`` see :meth:`assemble`; ``inertia`` the memory of the last correction (each
        phase keeps its own; default :attr:`inertia`); ``working_set=False`` (the
        interior-point matrix) treats a singular matrix with ``delta_c`` as IPOPT does, by
        growing ``delta``, never as dependent rows.  As IPOPT: more than ``m`` negative eigenvalues mean the reduced
        Hessian is not positive definite (``delta`` grows); fewer, or a singular matrix, mean
        dependent working rows (``delta_c = 1e-8``, once)."""
        from .deadline import check_deadline

        st = self.inertia if inertia is None else inertia
        delta, delta_c = float(delta_start), 0.0
        n_work = int(np.count_nonzero(work_g))
        if row_diag is None and n_work > int(np.count_nonzero(free_x)):
            return "dependent"       # (rows with a diagonal of their own are never dependent)
        if delta == 0.0 and st.last > 0.0 and st.needed:
            # the last factorisation needed a correction: start at IPOPT's second trial (its
            # first, delta = 0, failed on the quadrotor's singular arcs in 2 of 3 iterations)
            delta = st.next(0.0)
        elif delta == 0.0 and np.all(np.asarray(shift) == 0.0) and self._flat_columns(hv, free_x) > n_work:
            # more free variables without curvature than working rows: singular at delta = 0
            # (an LP-like QP; factorising it costs 10-100x a regular matrix), so skip it
            delta = st.next(0.0)
        while True:
            check_deadline(deadline)
            self.assemble(hv, jv, free_x, work_g, delta + shift, delta_c, row_diag)
            ok = self.solver.factor(self.values, detect_null=working_set)
            self.factorizations += 1
            neg = self.solver.negative
            if ok and neg == self.m and not self.solver.singular:
                break
            if (self.solver.singular or (ok and neg < self.m)) and delta_c == 0.0:
                delta_c = 1e-8          # dependent working rows: regularise them, same delta
                continue
            if working_set and ok and self.solver.singular and neg + self.solver.null_pivots == self.m:
                return "dependent"       # the missing negative pivots are the dependent rows'
            # wrong inertia, or still singular (zero curvature in the reduced Hessian): delta
            delta = st.next(delta)
            if delta > st.delta_max:
                return "inertia"
        self.delta, self.delta_c, self.shift = delta, delta_c, shift
        st.needed = delta > 0.0 and delta > 1e3 * st.delta_min
        if delta > 0:
            st.last = delta
        return "ok"

    def _flat_columns(self, hv: np.ndarray, free_x: np.ndarray) -> int:
        """Number of free variables whose Hessian row is zero."""
        curved = np.zeros(self.n, bool)
        nz = hv != 0.0
        curved[self.h_rows[nz]] = True
        curved[self.h_cols[nz]] = True
        return int(np.count_nonzero(free_x & ~curved))

    def solve(self, rhs: np.ndarray, refine: int = 3) -> np.ndarray:
        """Solve with the current factorisation (``rhs`` a vector, or one right-hand side per
        column: one MUMPS call), with iterative refinement against the matrix without ``delta_c``
        (which removes the regularisation of the working rows when they are consistent; a
        refinement step that does not reduce the residual is not taken; ``refine=0``: none)."""
        z = self.solver.solve(rhs)
        if refine <= 0:
            return z
        if z.ndim == 2:
            return np.column_stack([self.refine(rhs[:, k], z[:, k], refine) for k in range(z.shape[1])])
        return self.refine(rhs, z, refine)

    def refine(self, rhs: np.ndarray, z: np.ndarray, steps: int = 3) -> np.ndarray:
        """Iterative refinement of the solution ``z`` of ``rhs`` (see :meth:`solve`)."""
        scale = 1.0 + float(np.abs(rhs).max(initial=0.0))
        work = self._work
        best = None
        for _ in range(steps + 1):
            r = rhs - self.times(z)
            if self.delta_c:
                r[self.n:] -= self.delta_c * z[self.n:] * work
            res = float(np.abs(r).max(initial=0.0))
            if best is not None and res >= best[0]:
                break
            best = (res, z)
            if res <= 1e-12 * scale:          # (IPOPT refines to a residual ratio of 1e-10)
                break
            z = z + self.solver.solve(r)
        self.residual = best[0] / scale
        return best[1]
