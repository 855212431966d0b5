"""A collocation NLP as linear maps around pointwise SX functions, and its exact derivatives.

Every built-in transcription's objective and constraints have the form

    [f; g](v, p) = C v + C_p p + c + sum_k S_k vec(phi_k(Z_k v + P_k p + z_k))

where each ``phi_k`` is one small SX function applied column by column (at each
collocation point: the dynamics, path constraints, running cost and integrands;
once: the boundary functions) and ``C``, ``C_p``, ``S_k``, ``Z_k``, ``P_k`` are constant
sparse matrices (the collocation schemes, the quadrature weights and every scaling; ``P_k``
places the NLP's parameters ``p``, the values that are not optimised, in the points'
arguments).
:class:`Structure` holds that form.  Its value, Jacobian and Lagrangian Hessian are
built from the SX derivatives of the ``phi_k`` (one point's, mapped over the
points) and the constant matrices::

    J = C + sum_k S_k blockdiag_j(dphi_k/dz) Z_k
    H(mu) = sum_k Z_k^T blockdiag_j(d2 (w_j^T phi_k)/dz2) Z_k,   w = S_k^T mu

(derivatives in ``v`` only: ``p`` is an input) so no expression graph of the whole NLP is differentiated (what made CasADi's
AD of the MX skeleton the largest part of an iteration: the quadrotor at LG 30
spent 0.37 s of 1.29 s in its Jacobian, the expanded SX NLP 0.02 s), and only
chunks of one point's functions are expanded (:func:`mapped`), so the set-up
does not grow with the mesh.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import casadi as ca
import numpy as np
import scipy.sparse as sp


def dm(A) -> ca.DM:
    """A scipy sparse (or dense numpy) matrix as a sparse CasADi DM (structural zeros dropped)."""
    A = sp.csc_matrix(A)
    A.eliminate_zeros()
    A.sort_indices()
    s = ca.Sparsity(A.shape[0], A.shape[1], A.indptr.astype(np.int64).tolist(),
                    A.indices.astype(np.int64).tolist())
    return ca.DM(s, A.data.astype(float))


@dataclass
class Pointwise:
    """``phi`` (an SX function of one vector ``z`` (nz) -> ``y`` (ny)) applied at ``N`` points.

    ``Z`` (nz*N x n), ``P`` (nz*N x n_p) and ``z`` (nz*N) give the points' arguments
    ``Z v + P p + z`` (column-stacked; ``P`` None: no parameter enters); ``S`` (rows x ny*N)
    takes the stacked values into rows.  ``expand=False``: ``phi`` is evaluated as it is
    (CasADi's map of it, for a function that has no SX form, such as one that calls a SUNDIALS
    integrator), and its point derivatives are MX functions of one point (CasADi's AD of ``phi``:
    a SUNDIALS integrator's sensitivities), mapped the same way.
    """

    phi: ca.Function
    N: int
    Z: sp.csc_matrix
    z: np.ndarray
    S: sp.csc_matrix
    P: sp.csc_matrix | None = None
    expand: bool = True

    def __post_init__(self):
        self.nz = int(self.phi.size1_in(0))
        self.ny = int(self.phi.size1_out(0))
        self.Z, self.S = sp.csc_matrix(self.Z), sp.csc_matrix(self.S)
        self._Z, self._S = dm(self.Z), dm(self.S)
        if self.P is not None and sp.csc_matrix(self.P).nnz == 0:
            self.P = None
        self._P = None if self.P is None else dm(self.P)

    @cached_property
    def value_jac(self) -> ca.Function:
        """phi and dphi/dz at one point (SX; MX unexpanded), in one function (the shared
        subexpressions once)."""
        zs = self.symbol("z", self.nz)
        y = self.phi(zs)
        return ca.Function(f"{self.phi.name()}_vjac", [zs], [y, ca.jacobian(y, zs)])

    @cached_property
    def hess(self) -> ca.Function:
        """d2 (w^T phi)/dz2 at one point (SX; MX unexpanded)."""
        zs, w = self.symbol("z", self.nz), self.symbol("w", self.ny)
        return ca.Function(f"{self.phi.name()}_hess", [zs, w], [ca.hessian(ca.dot(w, self.phi(zs)), zs)[0]])

    def symbol(self, name: str, size: int):
        """A symbol of a point function: SX, or MX for a ``phi`` that is not expanded."""
        return (ca.SX if self.expand else ca.MX).sym(name, size)

    def point_map(self, fn: ca.Function) -> ca.Function:
        """``fn`` of one point over the ``N`` points (expanded in chunks, or CasADi's map)."""
        return mapped(fn, self.N) if self.expand else fn.map(self.N)

    def args(self, v: ca.MX, p: ca.MX) -> ca.MX:
        """The points' arguments, nz x N."""
        z = ca.mtimes(self._Z, v) + ca.DM(self.z)
        if self._P is not None:
            z = z + ca.mtimes(self._P, p)
        return ca.reshape(z, self.nz, self.N)

    @cached_property
    def _phi_map(self) -> ca.Function:
        return self.point_map(self.phi)

    @cached_property
    def _hess_map(self) -> ca.Function:
        return self.point_map(self.hess)

    @cached_property
    def _value_jac_map(self) -> ca.Function:
        return self.point_map(self.value_jac)

    def value_and_jac_nonzeros(self, v: ca.MX, p: ca.MX) -> tuple[ca.MX, ca.MX]:
        """The rows' values (like :meth:`values`) and the stacked nonzeros of the mapped dphi/dz
        blocks (N * nnz(block)) from one evaluation of the points."""
        y, J = self._value_jac_map(self.args(v, p))
        return ca.mtimes(self._S, ca.reshape(y, -1, 1)), ca.reshape(J.nz[:], -1, 1)

    def values(self, v: ca.MX, p: ca.MX) -> ca.MX:
        return ca.mtimes(self._S, ca.reshape(self._phi_map(self.args(v, p)), -1, 1))

    # -- derivatives as nonzero maps: J = C + S blk Z and H = Z^T blk Z are linear in
    # the nonzeros of the mapped blocks, so each is one constant sparse matrix times the stacked
    # block nonzeros (no sparse-times-sparse product of symbolic matrices per evaluation)
    def hess_nonzeros(self, v: ca.MX, mu: ca.MX, p: ca.MX) -> ca.MX:
        """The nonzeros of the mapped d2 (w^T phi)/dz2 blocks, w = S^T mu, stacked."""
        w = ca.reshape(ca.mtimes(self._S.T, mu), self.ny, self.N)
        return ca.reshape(self._hess_map(self.args(v, p), w).nz[:], -1, 1)

    def jac_terms(self):
        """``(i, j, value, e)``: entry (i, j) of this part's Jacobian gets ``value`` times the
        e-th stacked block nonzero (duplicates to be summed)."""
        r, c = _block_entries(self.value_jac.sparsity_out(1), self.N, self.ny, self.nz)
        return _outer_pairs(sp.csr_matrix(self.S.T)[r], sp.csr_matrix(self.Z)[c])

    def hess_terms(self):
        """``(i, j, value, e)`` of this part's Hessian (both triangles) in the stacked block
        nonzeros of :meth:`hess_nonzeros`."""
        r, c = _block_entries(self.hess.sparsity_out(0), self.N, self.nz, self.nz)
        Zr = sp.csr_matrix(self.Z)
        return _outer_pairs(Zr[r], Zr[c])


#: points per expanded chunk of a mapped function (see :func:`mapped`)
CHUNK = 32


def mapped(fn: ca.Function, N: int, chunk: int | None = None) -> ca.Function:
    """``fn`` mapped over N points, evaluated at the speed of SX code with a set-up that does not
    grow with N: ``chunk`` points expanded into one SX function (no per-point call overhead;
    measured on the hypersensitive's 320 points: 31 us against 106 us for CasADi's serial map),
    that function mapped serially over the chunks, the remainder expanded on its own."""
    chunk = CHUNK if chunk is None else int(chunk)
    if N <= chunk:
        return _expanded_map(fn, N)
    q, r = divmod(N, chunk)
    inner = _expanded_map(fn, chunk).map(q)
    if not r:
        return inner
    rest = _expanded_map(fn, r)
    k = q * chunk
    args = [ca.MX.sym(f"a{i}", fn.size1_in(i), N) for i in range(fn.n_in())]
    outs = [ca.horzcat(a, b) for a, b in zip(inner.call([x[:, :k] for x in args]),
                                             rest.call([x[:, k:] for x in args]))]
    return ca.Function(f"{fn.name()}_map{N}", args, outs)


_EXPANDED: dict[tuple[str, int], ca.Function] = {}


def _expanded_map(fn: ca.Function, n: int) -> ca.Function:
    """``fn.map(n).expand()``, cached by the function's serialisation: the phases of a mission
    that share their functions, and every mesh of a refinement, expand each chunk once."""
    key = (fn.serialize(), n)
    out = _EXPANDED.get(key)
    if out is None:
        if len(_EXPANDED) > 512:
            _EXPANDED.clear()
        out = _EXPANDED[key] = fn.map(n).expand()
    return out


def _block_entries(block: ca.Sparsity, N: int, rows: int, cols: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns in the block-diagonal matrix of the stacked nonzeros of N mapped blocks."""
    br, bc = (np.asarray(x, np.int64) for x in block.get_triplet())
    j = np.repeat(np.arange(N, dtype=np.int64), len(br))
    return j * rows + np.tile(br, N), j * cols + np.tile(bc, N)


def _outer_pairs(A: sp.csr_matrix, B: sp.csr_matrix):
    """``(i, j, a_ei * b_ej, e)`` for every row e of A and B and every nonzero pair of them."""
    A, B = sp.csr_matrix(A), sp.csr_matrix(B)
    a, b = np.diff(A.indptr), np.diff(B.indptr)
    cnt = a * b
    e = np.repeat(np.arange(len(a), dtype=np.int64), cnt)
    p = np.arange(int(cnt.sum()), dtype=np.int64) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    bb = b[e]
    ia, jb = A.indptr[e] + p // bb, B.indptr[e] + p % bb
    return A.indices[ia].astype(np.int64), B.indices[jb].astype(np.int64), A.data[ia] * B.data[jb], e


def assemble(m: int, n: int, terms: list, nonzeros: list, const=None, upper: bool = False) -> ca.MX:
    """The sparse MX matrix whose (i, j) entry is ``sum value * nonzeros[e]`` over ``terms``
    (one ``(i, j, value, e)`` per stacked vector in ``nonzeros``) plus ``const`` (a scipy sparse
    m x n); ``upper``: the upper triangle only."""
    I, J, W, E = [], [], [], []
    off = 0
    for (i, j, w, e), nz in zip(terms, nonzeros):
        I.append(i); J.append(j); W.append(w); E.append(e + off)
        off += int(nz.shape[0])
    I, J, W, E = (np.concatenate(x) if x else np.zeros(0, t) for x, t in
                  ((I, np.int64), (J, np.int64), (W, float), (E, np.int64)))
    if const is not None:
        C = sp.coo_matrix(const)
        ci, cj, cv = C.row.astype(np.int64), C.col.astype(np.int64), C.data
    else:
        ci = cj = np.zeros(0, np.int64); cv = np.zeros(0)
    if upper:
        keep = I <= J; I, J, W, E = I[keep], J[keep], W[keep], E[keep]
        keep = ci <= cj; ci, cj, cv = ci[keep], cj[keep], cv[keep]
    keys = J * m + I
    ckeys = cj * m + ci
    uk = np.unique(np.concatenate([keys, ckeys]))
    spars = ca.Sparsity.triplet(m, n, (uk % m).tolist(), (uk // m).tolist())
    M = sp.csr_matrix((W, (np.searchsorted(uk, keys), E)), shape=(len(uk), off))
    c = np.zeros(len(uk))
    np.add.at(c, np.searchsorted(uk, ckeys), cv)
    nz = ca.mtimes(dm(M), ca.vertcat(*nonzeros)) if off else ca.MX(len(uk), 1)
    return ca.MX(spars, nz + ca.DM(c))


@dataclass
class Structure:
    """``C v + C_p p + c + sum_k parts[k]`` (see the module docstring; ``Cp`` None: zero)."""

    n: int
    C: sp.csc_matrix
    c: np.ndarray
    parts: list[Pointwise] = field(default_factory=list)
    Cp: sp.csc_matrix | None = None

    @property
    def rows(self) -> int:
        return int(self.C.shape[0])

    def fold_affine(self) -> None:
        """Move every part whose ``phi`` is affine into ``C`` and ``c`` (linear dynamics, boundary
        conditions, linear costs and path rows then cost nothing in the Jacobian or Hessian)."""
        keep = []
        for p in self.parts:
            zs = ca.SX.sym("z", p.nz)
            J = p.value_jac(zs)[1]
            if ca.depends_on(J, zs):
                keep.append(p)
                continue
            J0 = sp.csr_matrix(np.array(ca.evalf(J), float))
            y0 = np.array(p.phi(np.zeros(p.nz)), float).reshape(-1)
            blk = sp.kron(sp.eye(p.N, format="csr"), J0, format="csr")
            self.C = sp.csc_matrix(self.C + p.S @ (blk @ p.Z))
            self.c = self.c + p.S @ (blk @ p.z + np.tile(y0, p.N))
            if p.P is not None:
                term = sp.csc_matrix(p.S @ (blk @ p.P))
                self.Cp = term if self.Cp is None else sp.csc_matrix(self.Cp + term)
        self.parts = keep

    def linear(self, v: ca.MX, p: ca.MX) -> ca.MX:
        """``C v + C_p p + c``."""
        out = ca.mtimes(dm(self.C), v) + ca.DM(self.c)
        if self.Cp is not None and self.Cp.nnz:
            out = out + ca.mtimes(dm(self.Cp), p)
        return out

    def values(self, v: ca.MX, p: ca.MX) -> ca.MX:
        out = self.linear(v, p)
        for part in self.parts:
            out = out + part.values(v, p)
        return out


@dataclass
class NLPStructure:
    """The objective and the constraints of an NLP, each a :class:`Structure` (1 and m rows)."""

    f: Structure
    g: Structure

    def __post_init__(self):
        self.f.fold_affine()
        self.g.fold_affine()

    def functions(self, v: ca.MX, p: ca.MX) -> dict[str, ca.Function]:
        """The exact derivative functions of the NLP in the variables ``v`` (scaled units) at the
        parameters ``p`` (the last input of each).

        The keys of :attr:`ocp.NLP.derivatives`: ``f(x, p)``, ``g(x, p)``,
        ``grad_f(x, p) -> (f, grad)``, ``jac_g(x, p) -> (g, jac)``,
        ``hess_lag(x, sigma, lam_g, p) -> H`` (the full symmetric Hessian of
        ``sigma f + lam_g^T g``) and ``hess_lag_triu`` (its upper triangle).
        """
        sigma = ca.MX.sym("sigma")
        lam = ca.MX.sym("lam_g", self.g.rows)
        n = self.f.n

        def value_jac(st: Structure) -> tuple[ca.MX, ca.MX]:
            both = [part.value_and_jac_nonzeros(v, p) for part in st.parts]
            val = st.linear(v, p)
            for y, _ in both:
                val = val + y
            return val, assemble(st.rows, n, [part.jac_terms() for part in st.parts], [J for _, J in both],
                                 const=st.C)

        hp = [(part, sigma) for part in self.f.parts] + [(part, lam) for part in self.g.parts]
        hterms = [part.hess_terms() for part, _ in hp]
        hnz = [part.hess_nonzeros(v, mu, p) for part, mu in hp]
        fv, fj = value_jac(self.f)
        gv, gj = value_jac(self.g)
        return {
            "f": ca.Function("f", [v, p], [self.f.values(v, p)]),
            "g": ca.Function("g", [v, p], [self.g.values(v, p)]),
            "grad_f": ca.Function("grad_f", [v, p], [fv, fj.T]),
            "jac_g": ca.Function("jac_g", [v, p], [gv, gj]),
            "hess_lag": ca.Function("hess_lag", [v, sigma, lam, p], [assemble(n, n, hterms, hnz)]),
            "hess_lag_triu": ca.Function("hess_lag_triu", [v, sigma, lam, p],
                                         [assemble(n, n, hterms, hnz, upper=True)]),
        }
