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
tolerances only; :func:`refine` turns an OSQP solution into an exact one by a
primal-dual active-set iteration on the equality-constrained KKT system of the
detected active set (sparse LU), which is what lets the SQP reach 1e-8 KKT
residuals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

INF = 1e30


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
        P0.data = np.zeros(P_pattern.nnz)
        # OSQP needs a matrix with the full pattern at set-up: put ones on it, update later.
        P0.data[:] = 0.0
        A0 = A_pattern.matrix.copy()
        A0.data = np.ones(A_pattern.nnz)
        self._setup_P = P0
        self.solver.setup(P=_with_explicit(P0), q=np.zeros(self.n), A=_with_explicit(A0),
                          l=-INF * np.ones(self.mA), u=INF * np.ones(self.mA), **self.settings)
        self.eps = (self.settings.get("eps_abs", 1e-3), self.settings.get("eps_rel", 1e-3))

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
        if x0 is not None or y0 is not None:
            self.solver.warm_start(x=x0, y=y0)
        res = self.solver.solve(raise_error=False)
        name = str(res.info.status).lower()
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


def refine(P: sp.spmatrix, q: np.ndarray, A: sp.csc_matrix, l: np.ndarray, u: np.ndarray,
           d: np.ndarray, y: np.ndarray, max_rounds: int = 6, tol: float = 1e-9):
    """Exact QP solution from an approximate one by an active-set iteration.

    ``P`` full symmetric (n x n), rows of ``A`` with ``l == u`` are equalities.
    Starting from the active set the OSQP dual ``y`` indicates, solve the KKT
    system of the active rows exactly; drop rows whose multiplier has the wrong
    sign, add violated rows, repeat.  Returns ``(d, y, ok)``.
    """
    mA = A.shape[0]
    scale_y = max(1.0, np.abs(y).max(initial=0.0))
    eq = l == u
    upper = (y > 1e-7 * scale_y) & (u < INF)
    lower = (y < -1e-7 * scale_y) & (l > -INF)
    act_side = np.zeros(mA, int)           # +1 upper, -1 lower, 2 equality
    act_side[lower] = -1
    act_side[upper] = 1
    act_side[eq] = 2
    Ad = A @ d
    # rows OSQP left violated are active too
    act_side[(act_side == 0) & (Ad > u + 1e-6 * (1 + np.abs(u)))] = 1
    act_side[(act_side == 0) & (Ad < l - 1e-6 * (1 + np.abs(l)))] = -1
    Pf = sp.csc_matrix(P)
    n = Pf.shape[0]
    for _ in range(max_rounds):
        act = np.flatnonzero(act_side != 0)
        Aa = A[act]
        b = np.where(act_side[act] == 1, u[act], l[act])
        K = sp.bmat([[Pf, Aa.T], [Aa, None]], format="csc")
        rhs = np.concatenate([-q, b])
        try:
            with np.errstate(all="ignore"):
                # splu raises on an exactly singular KKT matrix (spsolve would warn and then
                # call BLAS with a singular factor)
                sol = spla.splu(K).solve(rhs)
        except Exception:  # noqa: BLE001 - singular KKT: give up refining
            return d, y, False
        if not np.all(np.isfinite(sol)):
            return d, y, False
        dn = sol[:n]
        ya = sol[n:]
        yn = np.zeros(mA)
        yn[act] = ya
        Ad = A @ dn
        sc = 1.0 + np.abs(np.concatenate([q, b])).max(initial=0.0)
        viol_up = (Ad > u + tol * (1 + np.abs(u))) & (act_side == 0)
        viol_lo = (Ad < l - tol * (1 + np.abs(l))) & (act_side == 0)
        wrong = ((act_side == 1) & (yn < -tol * sc)) | ((act_side == -1) & (yn > tol * sc))
        res = np.abs(K @ sol - rhs).max(initial=0.0)
        if not (viol_up.any() or viol_lo.any() or wrong.any()):
            if res <= 1e-8 * sc:
                yn[(act_side == 1) & (yn < 0)] = 0.0
                yn[(act_side == -1) & (yn > 0)] = 0.0
                refine.last_active = act_side.copy()
                return dn, yn, True
            return d, y, False
        act_side[wrong] = 0
        act_side[viol_up] = 1
        act_side[viol_lo] = -1
    return d, y, False


refine.last_active = None


def newton_on_active_set(H: sp.spmatrix, q: np.ndarray, A: sp.csc_matrix, l: np.ndarray, u: np.ndarray,
                         act_side: np.ndarray, tol: float = 1e-9, max_dense: int = 3000):
    """The exact-Hessian QP step on a given active set, if it is a local QP minimiser.

    Solves the KKT system with the unregularised Hessian ``H`` on the rows of
    ``act_side`` and accepts the result only if it is primal feasible, the
    multipliers have the right signs, and the KKT matrix has the inertia
    ``(n, |active|, 0)`` (reduced Hessian positive definite; dense LDL^T).
    Returns ``(d, y)`` or ``None``.
    """
    import scipy.linalg as sla

    n = H.shape[0]
    act = np.flatnonzero(act_side != 0)
    if n + len(act) > max_dense:
        return None
    Aa = A[act]
    b = np.where(act_side[act] == 1, u[act], l[act])
    K = sp.bmat([[sp.csc_matrix(H), Aa.T], [Aa, None]], format="csc").toarray()
    try:
        lu, dmat, _ = sla.ldl(K)
    except Exception:  # noqa: BLE001
        return None
    ev = np.linalg.eigvalsh(dmat) if dmat.size else np.zeros(0)
    if np.sum(ev > 0) != n or np.sum(ev < 0) != len(act):
        return None
    rhs = np.concatenate([-q, b])
    import warnings

    try:
        with warnings.catch_warnings():
            # an ill-conditioned KKT matrix gives a meaningless step: reject it
            warnings.simplefilter("error", sla.LinAlgWarning)
            sol = sla.solve(K, rhs, assume_a="sym")
    except Exception:  # noqa: BLE001
        return None
    if not np.all(np.isfinite(sol)):
        return None
    d = sol[:n]
    y = np.zeros(A.shape[0])
    y[act] = sol[n:]
    Ad = A @ d
    sc = 1.0 + np.abs(rhs).max(initial=0.0)
    inact = act_side == 0
    if np.any(inact & (Ad > u + tol * (1 + np.abs(u)))) or np.any(inact & (Ad < l - tol * (1 + np.abs(l)))):
        return None
    if np.any((act_side == 1) & (y < -tol * sc)) or np.any((act_side == -1) & (y > tol * sc)):
        return None
    y[(act_side == 1) & (y < 0)] = 0.0
    y[(act_side == -1) & (y > 0)] = 0.0
    return d, y
