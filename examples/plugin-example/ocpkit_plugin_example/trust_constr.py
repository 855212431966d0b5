"""SciPy's ``trust-constr`` as an ocpkit backend plugin.

``scipy.optimize.minimize(method="trust-constr")`` (Byrd-Omojokun trust-region
SQP for equality constraints inside an interior-point barrier loop for the
inequalities) with exact derivatives from the NLP's CasADi functions:
gradient, sparse constraint Jacobian and sparse Hessian of the Lagrangian.

What a backend plugin must do (``solvers.base.Backend``):

* declare its capabilities and ``option_defaults`` as class attributes;
* implement ``solve(nlp, progress=None) -> ocp.NLPResult`` working on the
  :class:`ocp.NLP` only (never on a problem or a transcription), in the NLP's
  scaled variables;
* map the native status onto :data:`ocp.STATUSES` (one table, unknown codes
  map to ``"error"``) and return the last iterate also on failure;
* report multipliers in ocpkit's sign convention (Lagrangian
  ``f + lam_g^T g + lam_x^T x``) when ``returns_multipliers`` is set.

Variables with equal lower and upper bounds (fixed boundary values) are
eliminated before SciPy sees the problem: trust-constr treats every bound as
an inequality and a zero-width box would leave its barrier no interior.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from scipy import optimize

from ocp.nlp import NLP, NLPResult, ProgressCallback
from solvers.base import Backend

#: scipy's trust-constr ``status`` -> ocpkit status (before the feasibility check).
STATUS_MAP = {
    0: "max_iterations",   # the number of function evaluations/iterations is exceeded
    1: "optimal",          # gtol: the first-order optimality condition is satisfied
    2: "acceptable",       # xtol: the trust region became smaller than xtol
    3: "interrupted",      # the callback asked to stop
}


def map_status(native: int, violation: float, tol: float) -> str:
    """ocpkit status of a trust-constr result.

    A converged result (``gtol`` or ``xtol``) whose constraint violation is
    above ``tol`` is reported as ``"infeasible"``; an unknown code is
    ``"error"``.
    """
    status = STATUS_MAP.get(int(native), "error")
    if status in ("optimal", "acceptable") and not violation <= tol:
        return "infeasible"
    return status


class _Stop(Exception):
    pass


class TrustConstr(Backend):
    """SciPy ``trust-constr`` with exact CasADi derivatives (plugin ``"trust-constr"``).

    Options
    -------
    tol : float
        ``gtol`` (first-order optimality) and the feasibility tolerance used
        to accept a converged result (default 1e-8).
    xtol : float
        Trust-region radius tolerance (default 1e-12).
    max_iter : int
        Iteration limit (default 3000).
    hessian : {"exact", "bfgs"}
        Exact Hessian of the Lagrangian, or SciPy's BFGS update.
    initial_tr_radius : float
        Initial trust-region radius (default 1.0).
    """

    name = "trust-constr"
    needs_hessian = True
    handles_bounds = True
    returns_multipliers = True
    option_defaults: dict[str, Any] = {"tol": 1e-8, "xtol": 1e-12, "max_iter": 3000,
                                       "hessian": "exact", "initial_tr_radius": 1.0}

    def solve(self, nlp: NLP, progress: ProgressCallback | None = None) -> NLPResult:
        o = self.options
        t_start = time.perf_counter()
        fun = nlp.functions
        lbx, ubx = np.asarray(nlp.lbx, float), np.asarray(nlp.ubx, float)
        fixed = lbx == ubx
        free = np.flatnonzero(~fixed)
        full = np.clip(np.asarray(nlp.x0, float), lbx, ubx)
        full[fixed] = lbx[fixed]

        def expand(z: np.ndarray) -> np.ndarray:
            x = full.copy()
            x[free] = z
            return x

        last = {"x": full.copy()}

        def f(z):
            return fun.f(expand(z))

        def grad(z):
            return fun.grad_f(expand(z))[free]

        def g(z):
            return fun.g(expand(z))

        def jac(z):
            return fun.jac_g(expand(z))[:, free]

        constraints = []
        if nlp.m:
            hess_c = None
            if o["hessian"] == "exact":
                def hess_c(z, v):
                    return fun.hess_lag(expand(z), np.asarray(v, float), 0.0)[free][:, free]
            constraints.append(optimize.NonlinearConstraint(
                g, nlp.lbg, nlp.ubg, jac=jac,
                hess=hess_c if hess_c is not None else optimize.BFGS()))
        if o["hessian"] == "exact":
            def hess(z):
                return fun.hess_lag(expand(z), np.zeros(nlp.m), 1.0)[free][:, free]
        else:
            hess = optimize.BFGS()
        bounds = optimize.Bounds(lbx[free], ubx[free])

        def callback(z, state):
            last["x"] = expand(np.asarray(z, float))
            if progress is not None:
                cv = float(state.constr_violation) if state.constr_violation is not None else math.nan
                progress(int(state.nit), float(state.fun) * nlp.f_scale, cv, {"tr_radius": float(state.tr_radius)})
            return False

        try:
            res = optimize.minimize(
                f, full[free], jac=grad, hess=hess, method="trust-constr", bounds=bounds,
                constraints=constraints, callback=callback,
                options={"gtol": float(o["tol"]), "xtol": float(o["xtol"]),
                         "barrier_tol": float(o["tol"]),
                         "maxiter": int(o["max_iter"]),
                         "initial_tr_radius": float(o["initial_tr_radius"]), "verbose": 0},
            )
        except KeyboardInterrupt:
            x = last["x"]
            return NLPResult(x=x, f=fun.f(x), g=fun.g(x), status="interrupted",
                             message="interrupted by the user", native_status="KeyboardInterrupt",
                             backend=self.name, solve_time=time.perf_counter() - t_start)
        except (ValueError, np.linalg.LinAlgError, FloatingPointError) as exc:
            x = last["x"]
            return NLPResult(x=x, f=fun.f(x), g=fun.g(x), status="numerical_error",
                             message=f"trust-constr failed: {exc}", native_status=type(exc).__name__,
                             backend=self.name, solve_time=time.perf_counter() - t_start)
        x = expand(np.asarray(res.x, float))
        gx = fun.g(x)
        violation = nlp.violation(x, gx)
        fx = fun.f(x)
        status = map_status(res.status, violation, max(float(o["tol"]), 1e-6))
        if not math.isfinite(fx) and status in ("optimal", "acceptable"):
            status = "numerical_error"
        lam_g = None
        lam_x = None
        if nlp.m and len(res.v) >= 1:
            # SciPy's ``v`` uses the same convention as ocpkit (Lagrangian f + v^T c:
            # the multiplier of an active lower bound is negative).
            lam_g = np.asarray(res.v[0], float).reshape(-1)
        # bound multipliers from stationarity: grad f + J^T lam_g + lam_x = 0
        grad_full = fun.grad_f(x)
        jt = fun.jac_g(x).T @ lam_g if lam_g is not None else np.zeros(nlp.n)
        lam_x = -(grad_full + np.asarray(jt).reshape(-1))
        lam_x[np.abs(lam_x) < 1e-14] = 0.0
        return NLPResult(
            x=x, f=fx, g=gx, lam_g=lam_g, lam_x=lam_x, status=status,
            message=str(res.message), native_status=int(res.status), iterations=int(res.nit),
            solve_time=time.perf_counter() - t_start, backend=self.name,
            stats={"constr_violation": float(violation), "optimality": float(res.optimality),
                   "eliminated_fixed_variables": int(fixed.sum())},
        )
