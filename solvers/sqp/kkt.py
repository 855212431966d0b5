"""Sparse symmetric KKT linear algebra of the SQP method (QDLDL, no pivoting).

SciPy has no sparse symmetric indefinite (pivoting) LDL^T, and QDLDL (installed
with OSQP) does not pivot.  Everything here is built so that QDLDL is stable:

* :func:`is_positive_definite`: a positive-definiteness test (an LDL^T without
  pivoting of a symmetric matrix succeeds with a positive ``D`` exactly when it
  is positive definite); :func:`ldl_inertia` returns the factorisation and the
  inertia read from the signs of ``D``.
* :func:`quasidefinite_solve`: ``[P A'; A 0] z = rhs`` for positive definite
  ``P`` through the quasi-definite ``[P A'; A -dc I]`` and iterative refinement.
* :func:`_gmres_refine`: GMRES preconditioned by such a factorisation, where
  plain iterative refinement stalls (ill-conditioned systems).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def quasidefinite_solve(P: sp.spmatrix, Aa: sp.spmatrix, rhs: np.ndarray, dc: float = 1e-10,
                        refine_steps: int = 5):
    """Solve ``[P A'; A 0] z = rhs`` for positive definite ``P`` through the quasi-definite
    ``[P A'; A -dc I]`` (symmetrically scaled, QDLDL) and iterative refinement; ``None`` when the
    factorisation fails (``P`` not positive definite)."""
    n, k = P.shape[0], Aa.shape[0]
    K0 = sp.bmat([[sp.csc_matrix(P), Aa.T], [Aa, sp.csc_matrix((k, k))]], format="csc")
    rmax = np.sqrt(abs(K0).max(axis=1).toarray().ravel())
    S = np.where(rmax > 1e-150, 1.0 / np.maximum(rmax, 1e-150), 1.0)
    Ks = (sp.diags(S) @ K0 @ sp.diags(S)).tocsc()
    Kq = (Ks + sp.diags(np.concatenate([np.zeros(n), -dc * np.ones(k)]))).tocsc()
    C = Kq.tocoo()
    dg = np.zeros(n + k)
    on = C.row == C.col
    np.add.at(dg, C.row[on], C.data[on])
    if np.any(dg[:n] <= 0):
        return None
    f = ldl_inertia(_sym_with_diagonal(C.row[~on], C.col[~on], C.data[~on], dg, n + k))
    if f is None or f[1] != n or f[2] != k:
        return None
    bs = rhs * S
    z = f[0].solve(bs)
    for _ in range(refine_steps):
        r = bs - Ks @ z
        if np.abs(r).max(initial=0.0) <= 1e-15 * (1 + np.abs(bs).max(initial=0.0)):
            break
        z = z + f[0].solve(r)
    return z * S


def _sym_with_diagonal(rows, cols, vals, diag, N):
    """Full symmetric csc matrix from lower/upper triplets plus an explicit diagonal (QDLDL needs
    every diagonal entry in the pattern, also where its value is zero)."""
    r = np.concatenate([rows, np.arange(N)])
    c = np.concatenate([cols, np.arange(N)])
    v = np.concatenate([vals, diag])
    M = sp.csc_matrix((v, (r, c)), shape=(N, N))     # duplicates summed, zeros kept
    return M


def ldl_inertia(M: sp.csc_matrix):
    """``(solver, n_pos, n_neg)`` of a sparse LDL^T (QDLDL, AMD ordering, no pivoting) of the
    symmetric ``M`` (full storage, every diagonal entry present), or ``None`` when the
    factorisation meets a zero pivot.  By Sylvester's law the signs of ``D`` are the inertia."""
    import qdldl

    try:
        s = qdldl.Solver(M)
        dvec = s.factors()[1]
    except (RuntimeError, ValueError):
        return None
    if not np.all(np.isfinite(dvec)):
        return None
    return s, int(np.sum(dvec > 0)), int(np.sum(dvec < 0))


def is_positive_definite(M: sp.spmatrix) -> bool:
    """Sparse test: LDL^T without pivoting of a symmetric matrix succeeds with a positive ``D``
    exactly when it is positive definite (for such a matrix the factorisation is stable)."""
    C = sp.coo_matrix(M)
    n = C.shape[0]
    dg = np.zeros(n)
    off = C.row != C.col
    np.add.at(dg, C.row[~off], C.data[~off])
    if np.any(dg <= 0):
        return False
    f = ldl_inertia(_sym_with_diagonal(C.row[off], C.col[off], C.data[off], dg, n))
    return f is not None and f[2] == 0 and f[1] == n


def _gmres_refine(Kq, dc, nF, fs, bs, z):
    """Solve ``(Kq + dc I_2) z = bs`` (``I_2``: the multiplier block) by GMRES preconditioned
    with the factorisation ``fs`` of ``Kq``, from ``z``."""
    from scipy.sparse.linalg import LinearOperator, gmres

    N = Kq.shape[0]
    dvec = np.zeros(N)
    dvec[nF:] = dc
    K = Kq + sp.diags(dvec)
    Minv = LinearOperator((N, N), matvec=lambda v: fs.solve(np.asarray(v, float)))
    try:
        zz, _info = gmres(K, bs, x0=z, M=Minv, rtol=1e-15, atol=0.0, restart=40, maxiter=3)
    except TypeError:      # SciPy < 1.12: "tol"
        zz, _info = gmres(K, bs, x0=z, M=Minv, tol=1e-15, atol=0.0, restart=40, maxiter=3)
    r_old = np.abs(bs - K @ z).max(initial=0.0)
    r_new = np.abs(bs - K @ zz).max(initial=0.0) if np.all(np.isfinite(zz)) else np.inf
    return zz if r_new < r_old else z



_PARDISO = None


class _PardisoFactor:
    """A PARDISO (MKL, Bunch-Kaufman pivoting) factorisation of a symmetric indefinite matrix."""

    def __init__(self, M: sp.csc_matrix):
        import pypardiso

        self.A = sp.triu(sp.csr_matrix(M), format="csr")
        self.A.sort_indices()
        global _PARDISO
        if _PARDISO is None:
            _PARDISO = pypardiso.PyPardisoSolver(mtype=-2)
            _PARDISO.set_statistical_info_off()
            import warnings as _w
            with _w.catch_warnings():
                _w.simplefilter("ignore")
                _PARDISO.set_iparm(11, 1)     # symmetric weighted matching + scaling (KKT matrices)
                _PARDISO.set_iparm(13, 1)
                _PARDISO.set_iparm(8, 5)      # iterative refinement steps
            try:                              # one thread: small systems on a shared machine
                _PARDISO.libmkl.MKL_Set_Num_Threads(1)
            except Exception:  # noqa: BLE001
                pass
        self.ps = _PARDISO
        self.ps.remove_stored_factorization() if hasattr(self.ps, "remove_stored_factorization") else None
        self.ps.factorize(self.A)
        ip = self.ps.get_iparms()
        self.n_pos, self.n_neg = int(ip[22]), int(ip[23])
        self.n_perturbed = int(ip[14])

    def solve(self, b):
        return np.asarray(self.ps.solve(self.A, np.asarray(b, float)), float).reshape(-1)


def pardiso_inertia(M: sp.csc_matrix):
    """``(solver, n_pos, n_neg)`` by PARDISO with pivoting, or ``None``."""
    try:
        f = _PardisoFactor(M)
    except Exception:  # noqa: BLE001
        return None
    return f, f.n_pos, f.n_neg
