"""NLP evaluations for the SQP method, through CasADi's buffer interface.

Two CasADi functions are built once per solve, by AD of the NLP's graph or, with the option
``derivatives`` (``structure``), from the transcription's exact derivative functions:

* ``fg(x) -> (f, g)`` for the trial points of the line search;
* ``all(x, lam) -> (f, g, grad f, J nonzeros, triu(H) nonzeros)`` with
  ``H = hess(f + lam^T g)``, from two functions: by AD, built by ``Function.factory`` (as
  ``nlpsol`` builds IPOPT's derivative functions; measured: 0.04-0.1 s of set-up on the library
  problems, 1-3 ms per evaluation, where an expanded SX Hessian costs 0.35-0.5 s to build); from
  the structure, the calls of ``NLP.derivatives``' ``grad_f``, ``jac_g`` and
  ``hess_lag_triu`` (the library table in docs/backends.md, two consecutive runs: sqp's time
  over IPOPT's, geometric mean 1.16 with the structure and 1.35 with AD, at the same
  iterations).

Both are evaluated through ``Function.buffer()``: the inputs and outputs are numpy arrays
bound once, an evaluation is one call and no CasADi matrix or scipy object is created.  The
sparse outputs are the nonzeros in CasADi's order; their patterns (``j_rows, j_cols``,
``h_rows, h_cols``, upper triangle) are fixed for the solve and are what
:mod:`solvers.sqp.kkt` assembles from.

The gradient-based row scaling (``sg``, set once by the SQP loop) is applied here: the
scaled rows are ``sg * g``, their Jacobian ``sg * J`` and, for multipliers ``lam`` of the
scaled rows, ``hess(f + lam^T (sg g)) = hess(f + (sg lam)^T g)``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ocp.nlp import NLP


class _Buffered:
    """A CasADi function with numpy arrays bound to its inputs and outputs."""

    def __init__(self, fun: ca.Function):
        self.fun = fun
        self.args = [np.zeros(fun.sparsity_in(i).nnz()) for i in range(fun.n_in())]
        self.res = [np.zeros(fun.sparsity_out(i).nnz()) for i in range(fun.n_out())]
        self._buf, self._call = fun.buffer()
        for i, a in enumerate(self.args):
            self._buf.set_arg(i, memoryview(a))
        for i, r in enumerate(self.res):
            self._buf.set_res(i, memoryview(r))

    def __call__(self, *args):
        for a, v in zip(self.args, args):
            a[:] = v
        with np.errstate(all="ignore"):
            self._call()
        return self.res


def _pattern(sp: ca.Sparsity) -> tuple[np.ndarray, np.ndarray]:
    rows = np.asarray(sp.row(), np.int64)
    cols = np.repeat(np.arange(sp.size2(), dtype=np.int64), np.diff(np.asarray(sp.colind(), np.int64)))
    return rows, cols


def _by_ad(nlp: NLP, expand: bool):
    """``(fgj, hess, fg)`` by CasADi's AD of the NLP's graph (``Function.factory``)."""
    work = nlp
    if expand:
        try:
            work = nlp.expanded()
        except Exception:  # noqa: BLE001 - a graph that cannot be expanded stays MX
            work = nlp
    x, p = work.x, work.p
    S = ca.MX if isinstance(x, ca.MX) else ca.SX
    lam = S.sym("lam_g", nlp.m)
    oracle = ca.Function("nlp", [x, lam, p], [work.f, work.g, work.f + ca.dot(lam, work.g)],
                         ["x", "lam_g", "p"], ["f", "g", "L"])
    # two functions, as nlpsol builds IPOPT's: one with the Hessian evaluated 1.6x slower
    # (quadrotor, 5053 variables: 16.7 ms against 10.5 ms for both)
    first = oracle.factory("sqp_fgj", ["x", "lam_g", "p"], ["f", "g", "grad:f:x", "jac:g:x"])
    hess = oracle.factory("sqp_hess", ["x", "lam_g", "p"], ["triu:hess:L:x:x"])
    return first, hess, ca.Function("sqp_fg", [x, p], [work.f, work.g])


def _structured(nlp: NLP):
    """``(fgj, hess, fg)`` from the transcription's exact derivative functions
    (:attr:`ocp.nlp.NLP.derivatives`, the ones IPOPT takes)."""
    d = nlp.derivatives
    x = ca.MX.sym("x", nlp.n)
    lam = ca.MX.sym("lam_g", nlp.m)
    p = ca.MX.sym("p", nlp.n_p)
    f, grad = d["grad_f"](x, p)
    g, jac = d["jac_g"](x, p)
    first = ca.Function("sqp_fgj", [x, lam, p], [f, g, ca.densify(grad), jac])
    hess = ca.Function("sqp_hess", [x, lam, p], [d["hess_lag_triu"](x, 1.0, lam, p)])
    return first, hess, ca.Function("sqp_fg", [x, p], [d["f"](x, p), d["g"](x, p)])


class Evaluator:
    """f, g and derivatives of the NLP (see the module docstring).

    Parameters
    ----------
    nlp : NLP
    expand : bool
        Build the functions on the NLP expanded to SX (slower set-up, faster evaluation).
    structure : bool
        Take the transcription's exact derivative functions when the NLP has them (``expand``
        is then not used).
    compile : callable or None
        ``compile(functions) -> solvers.compiled.CompiledPlan`` (the option ``compiled``): the
        structured functions, ``() -> {name: Function}``, compiled to C or why not
        (:attr:`compiled_stats`, the result's stats).
    """

    def __init__(self, nlp: NLP, expand: bool = False, structure: bool = False, compile=None):
        self.structured = bool(structure and nlp.derivatives)
        self.compiled_stats: dict = {}
        if self.structured:
            first, hess, fg = _structured(nlp)
            if compile is not None:
                done = compile(lambda: {"sqp_fgj": first, "sqp_hess": hess, "sqp_fg": fg})
                self.compiled_stats = dict(done.stats)
                if done.compiled is not None:
                    c = done.compiled.functions
                    first, hess, fg = c["sqp_fgj"], c["sqp_hess"], c["sqp_fg"]
        else:
            first, hess, fg = _by_ad(nlp, expand)
        self.n, self.m = nlp.n, nlp.m
        self._fg = _Buffered(fg)
        self._fgj = _Buffered(first)
        self._hess = _Buffered(hess)
        self.j_rows, self.j_cols = _pattern(first.sparsity_out(3))
        self.h_rows, self.h_cols = _pattern(hess.sparsity_out(0))
        self.sg: np.ndarray | None = None       # row scaling of g (None: none)
        self.p = np.asarray(nlp.p_value, float)  # the parameter values (set_parameters)
        self.evaluations = {"fg": 0, "all": 0}

    def set_parameters(self, p: np.ndarray) -> None:
        """The parameter values of the next evaluations (a prepared re-solve's NLP)."""
        self.p = np.asarray(p, float)

    def set_row_scaling(self, sg: np.ndarray | None) -> None:
        self.sg = None if sg is None else np.asarray(sg, float)
        self._sg_j = None if sg is None else self.sg[self.j_rows]

    def fg_raw(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """f and g of the NLP (unscaled rows)."""
        f, g = self._fg(x, self.p)
        self.evaluations["fg"] += 1
        return float(f[0]), g.copy()

    def fg(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        f, g = self.fg_raw(x)
        return (f, g) if self.sg is None else (f, g * self.sg)

    def all(self, x: np.ndarray, lam: np.ndarray):
        """``(f, g, grad, jv, hv)`` at ``x`` with multipliers ``lam`` of the (scaled) rows;
        ``jv``, ``hv`` are the nonzeros of ``J`` and of the upper triangle of ``H``."""
        lam_nlp = lam if self.sg is None else lam * self.sg
        f, g, grad, jv = self._fgj(x, lam_nlp, self.p)
        hv, = self._hess(x, lam_nlp, self.p)
        self.evaluations["all"] += 1
        g, jv = g.copy(), jv.copy()
        if self.sg is not None:
            g *= self.sg
            jv *= self._sg_j
        return float(f[0]), g, grad.copy(), jv, hv.copy()
