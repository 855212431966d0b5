"""The QP subproblem of the SQP method: OSQP with a fixed sparsity pattern.

The QP at an iterate ``x`` is

    min 1/2 d^T P d + q^T d   s.t.   l <= A d <= u,    A = [J; I]

with ``P`` the (regularised) Hessian of the Lagrangian, ``J`` the constraint
Jacobian, and the identity rows carrying the variable bounds.  The sparsity
patterns of ``P`` (upper triangle) and ``A`` are fixed once, at set-up, as the
union of everything a later iteration may put there (the Hessian, the
regularisation ``J^T W J`` and ``delta I``); every iteration only updates the
values (``OSQP.update(Px=..., Ax=..., q=..., l=..., u=...)``) and warm-starts
from the previous primal/dual solution.

OSQP is a first-order (ADMM) method and its solutions are accurate to its
tolerances only; the exact refinement and the exact-Hessian step are in
:mod:`solvers.sqp.active_set`.

Also defined here, for all modules of the package: ``INF`` (the bound OSQP
treats as infinite), the wall-time check (:class:`DeadlineReached`,
:func:`check_deadline`) and the debug flag ``_DEBUG`` (environment variable
``SQP_DEBUG``; the other modules read it as ``osqp_qp._DEBUG``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

INF = 1e30
# SQP_DEBUG=1 in the environment prints the active-set rounds and the line-search model
_DEBUG = bool(__import__('os').environ.get('SQP_DEBUG'))


class DeadlineReached(Exception):
    """The solver's wall-time limit passed inside an inner loop (QP solve, active-set rounds,
    line search); the SQP loop catches it and returns the last accepted iterate."""


def check_deadline(deadline: float | None) -> None:
    if deadline is not None and time.perf_counter() > deadline:
        raise DeadlineReached


def _keys(rows: np.ndarray, cols: np.ndarray, nrows: int) -> np.ndarray:
    return cols.astype(np.int64) * nrows + rows.astype(np.int64)


class Pattern:
    """A fixed CSC pattern; values given as (rows, cols, vals) are scattered into it."""

    def __init__(self, rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]):
        self.shape = shape
        keys = np.unique(_keys(np.asarray(rows), np.asarray(cols), shape[0]))
        self.keys = keys
        r = (keys % shape[0]).astype(np.int64)
        c = (keys // shape[0]).astype(np.int64)
        self.rows, self.cols = r, c
        self.matrix = sp.csc_matrix((np.zeros(len(keys)), (r, c)), shape=shape)
        self.matrix.sort_indices()
        # csc ordering = ordering by (col, row) = ordering of keys
        self.nnz = len(keys)

    def positions(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        k = _keys(rows, cols, self.shape[0])
        pos = np.searchsorted(self.keys, k)
        if np.any(pos >= self.nnz) or np.any(self.keys[np.minimum(pos, self.nnz - 1)] != k):
            raise ValueError("entry outside the fixed QP sparsity pattern")
        return pos

    def scatter(self, pos: np.ndarray, vals: np.ndarray) -> np.ndarray:
        return np.bincount(pos, weights=vals, minlength=self.nnz)


@dataclass
class QPSolution:
    d: np.ndarray
    y: np.ndarray
    status: str          # "solved", "inaccurate", "infeasible", "unbounded", "failed", "nonconvex"
    iterations: int
    refined: bool = False
    osqp_status: str = ""


class OsqpSubproblem:
    """An OSQP instance whose pattern is set up once (see the module docstring)."""

    def __init__(self, P_pattern: Pattern, A_pattern: Pattern, settings: dict):
        import osqp

        self.P_pattern, self.A_pattern = P_pattern, A_pattern
        self.n = P_pattern.shape[0]
        self.mA = A_pattern.shape[0]
        self.settings = dict(settings)
        self.solver = osqp.OSQP()
        P0 = P_pattern.matrix.copy()
        # OSQP reads the (fixed) patterns at set-up: P with zeros, A with ones; every solve
        # updates the values only
        P0.data = np.zeros(P_pattern.nnz)
        A0 = A_pattern.matrix.copy()
        A0.data = np.ones(A_pattern.nnz)
        self.solver.setup(P=_with_explicit(P0), q=np.zeros(self.n), A=_with_explicit(A0),
                          l=-INF * np.ones(self.mA), u=INF * np.ones(self.mA), **self.settings)
        self.eps = (self.settings.get("eps_abs", 1e-3), self.settings.get("eps_rel", 1e-3))
        self.deadline: float | None = None    # perf_counter() time; OSQP's time_limit from it

    def set_tolerance(self, eps: float) -> None:
        if (eps, eps) != self.eps:
            self.solver.update_settings(eps_abs=eps, eps_rel=eps)
            self.eps = (eps, eps)

    def update(self, Px=None, Ax=None, q=None, l=None, u=None) -> None:
        kw = {}
        if Px is not None:
            kw["Px"] = np.asarray(Px, float)
        if Ax is not None:
            kw["Ax"] = np.asarray(Ax, float)
        if q is not None:
            kw["q"] = np.asarray(q, float)
        if l is not None:
            kw["l"] = np.clip(np.asarray(l, float), -INF, INF)
        if u is not None:
            kw["u"] = np.clip(np.asarray(u, float), -INF, INF)
        self.solver.update(**kw)

    def solve(self, x0=None, y0=None) -> QPSolution:
        if self.deadline is not None:
            remaining = self.deadline - time.perf_counter()
            if remaining <= 0:
                raise DeadlineReached
            # OSQP's own limit (seconds, 0 = none): a QP of 100000 ADMM iterations no longer
            # overruns the SQP's max_wall_time
            self.solver.update_settings(time_limit=float(remaining))
        if x0 is not None or y0 is not None:
            self.solver.warm_start(x=x0, y=y0)
        res = self.solver.solve(raise_error=False)
        name = str(res.info.status).lower()
        if "time limit" in name:
            raise DeadlineReached
        if name.startswith("solved inaccurate"):
            st = "inaccurate"
        elif name.startswith("solved"):
            st = "solved"
        elif "primal infeasible" in name:
            st = "infeasible"
        elif "dual infeasible" in name:
            st = "unbounded"
        elif "non convex" in name or "non-convex" in name or "nonconvex" in name:
            st = "nonconvex"
        elif "maximum iterations" in name or "max iter" in name:
            st = "inaccurate"
        else:
            st = "failed"
        x = np.asarray(res.x, float).copy() if res.x is not None else np.full(self.n, np.nan)
        y = np.asarray(res.y, float).copy() if res.y is not None else np.full(self.mA, np.nan)
        if st in ("solved", "inaccurate") and not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            st = "failed"
        return QPSolution(x, y, st, int(res.info.iter), osqp_status=str(res.info.status))


def _with_explicit(M: sp.csc_matrix) -> sp.csc_matrix:
    """OSQP reads the pattern from indptr/indices; keep explicit zeros (no eliminate_zeros)."""
    M = sp.csc_matrix((M.data.copy(), M.indices.copy(), M.indptr.copy()), shape=M.shape)
    return M
