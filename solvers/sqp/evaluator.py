"""NLP evaluations for the SQP method: ``f``, ``g`` and their derivatives.

:class:`_Evaluator` wraps the NLP's CasADi functions (expanded to SX when
possible) and applies the gradient-based row scaling of ``g`` that the SQP loop
sets up at the start (``sg``); :func:`_csc_values_in_order` reads the values of a
CasADi-built sparse matrix in the order of its CasADi sparsity pattern.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ocp.nlp import NLP


class _Evaluator:
    """f, g and derivatives of the NLP (expanded SX functions when possible)."""

    def __init__(self, nlp: NLP, expand: bool):
        work = nlp
        if expand:
            try:
                work = nlp.expanded()
            except Exception:  # noqa: BLE001
                work = nlp
        self.fun = work.functions
        js, hs = self.fun.jac_sparsity, self.fun.hess_sparsity
        self.j_rows = np.asarray(js.row(), np.int64)
        self.j_cols = np.repeat(np.arange(js.size2()), np.diff(np.asarray(js.colind(), np.int64)))
        self.h_rows = np.asarray(hs.row(), np.int64)
        self.h_cols = np.repeat(np.arange(hs.size2()), np.diff(np.asarray(hs.colind(), np.int64)))
        self.sg: np.ndarray | None = None      # row scaling of g (None: none)

    def fg_raw(self, x):
        with np.errstate(all="ignore"):
            return self.fun.f(x), self.fun.g(x)

    def fg(self, x):
        f, g = self.fg_raw(x)
        return (f, g) if self.sg is None else (f, g * self.sg)

    def derivatives(self, x):
        grad, J = self.fun.grad_f(x), self.fun.jac_g(x)
        if self.sg is not None:
            J = J.copy()
            J.data = J.data * self.sg[J.indices]      # csc: indices are row numbers; pattern kept
        return grad, J

    def hessian(self, x, lam):
        # hess(f + lam' (sg * g)) = hess(f + (sg * lam)' g)
        return self.fun.hess_lag(x, lam if self.sg is None else lam * self.sg, 1.0)


def _csc_values_in_order(M: sp.csc_matrix, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Values of ``M`` (a CasADi-built csc whose structure is the CasADi sparsity) in nonzero order."""
    if M.nnz == len(rows):
        return np.asarray(M.data, float)
    C = M.tocsr().tocsc()
    return np.asarray(C[rows, cols]).reshape(-1)
