"""SciPy's SLSQP (Kraft's dense SQP) with exact CasADi gradients and Jacobians.

The NLP ``min f(x) s.t. lbg <= g(x) <= ubg, lbx <= x <= ubx`` is handed to
``scipy.optimize.minimize(method="SLSQP")`` as

* the bounds, natively (infinite sides stay infinite);
* one equality function ``g_E(x) - lbg_E = 0`` for the rows with ``lbg == ubg``;
* one inequality function stacking ``g_L(x) - lbg_L >= 0`` (finite lower side)
  and ``ubg_U - g_U(x) >= 0`` (finite upper side); a two-sided row becomes two
  one-sided rows and a row with both sides infinite is dropped.

SLSQP's Lagrangian is ``f - mu^T c`` with ``mu >= 0`` on the inequalities, so
the multipliers map back to the CasADi/IPOPT convention ``L = f + lam_g^T g`` as
``lam_g[E] = -mu_E``, ``lam_g[L] -= mu_L``, ``lam_g[U] += mu_U``.  SLSQP does not
return bound multipliers; ``lam_x`` is recovered from stationarity on the
variables that sit at a bound.

SLSQP is a dense method (its QP works on n x n and m x n arrays): it suits
NLPs of up to a few hundred variables.
"""

from __future__ import annotations

import math
import time
import warnings
from typing import Any

import numpy as np

from ocp.nlp import NLP, NLPResult, ProgressCallback

from .base import Backend

#: SciPy SLSQP exit modes -> normalised status (see ``map_status`` for mode 8).
STATUS_MAP = {
    0: "optimal",
    2: "error",            # more equality constraints than independent variables
    3: "numerical_error",  # more than 3n iterations in the LSQ subproblem
    4: "infeasible",       # inequality constraints incompatible
    5: "numerical_error",  # singular matrix E in the LSQ subproblem
    6: "numerical_error",  # singular matrix C in the LSQ subproblem
    7: "numerical_error",  # rank-deficient equality constraint subproblem
    8: "numerical_error",  # positive directional derivative for the line search
    9: "max_iterations",   # iteration limit reached
}


def map_status(mode: int, violation: float, feas_tol: float) -> str:
    """Normalised status of an SLSQP exit mode.

    Mode 8 (the line search found no descent) at a point that still violates
    the constraints by more than ``feas_tol`` is reported as ``"infeasible"``:
    that is how SLSQP ends on inconsistent constraints after its own
    relaxation of the QP.  Unknown modes map to ``"error"``.
    """
    status = STATUS_MAP.get(int(mode), "error")
    if status == "numerical_error" and int(mode) == 8 and violation > feas_tol:
        return "infeasible"
    return status


class _NonFinite(Exception):
    """Raised inside a callback when f, g or a derivative is NaN/inf."""


class _Stop(Exception):
    pass


class Slsqp(Backend):
    """SciPy SLSQP with exact CasADi derivatives (``"slsqp"``).

    Options
    -------
    tol : float
        SLSQP's ``ftol`` (default 1e-10): the objective (scaled) must change by
        less than this, with the constraints satisfied, to stop.
    max_iter : int
        Iteration limit (default 500).
    feas_tol : float
        Constraint violation above which a failed run is called infeasible
        (default 1e-6, scaled units).
    max_wall_time : float or None
        Stop after this many seconds (status ``"max_time"``).
    expand : bool
        Evaluate SX (expanded) functions, faster for small NLPs (default True).
    """

    name = "slsqp"
    needs_hessian = False
    handles_bounds = True
    returns_multipliers = True
    dense = True
    max_variables = 3000    # SLSQP factorises dense (n x n) matrices every iteration
    option_defaults = {"tol": 1e-10, "max_iter": 500, "feas_tol": 1e-6, "max_wall_time": None,
                       "expand": True, "max_variables": 3000}

    def solve(self, nlp: NLP, progress: ProgressCallback | None = None) -> NLPResult:
        from scipy.optimize import minimize

        t_start = time.perf_counter()
        opts = self.options
        work = nlp
        if opts["expand"]:
            try:
                work = nlp.expanded()
            except Exception:  # noqa: BLE001 - fall back to the MX functions
                work = nlp
        fun = work.functions
        lbg, ubg = np.asarray(nlp.lbg, float), np.asarray(nlp.ubg, float)
        eq = np.flatnonzero((lbg == ubg) & np.isfinite(lbg))
        lo = np.flatnonzero((lbg != ubg) & np.isfinite(lbg))
        up = np.flatnonzero((lbg != ubg) & np.isfinite(ubg))
        lbx, ubx = np.asarray(nlp.lbx, float), np.asarray(nlp.ubx, float)
        x0 = np.clip(np.asarray(nlp.x0, float), lbx, ubx)

        cache: dict[str, Any] = {"gx": None, "g": None, "jx": None, "j": None}
        state = {"x": x0.copy(), "it": 0, "reason": None}

        def check(name, v, x):
            if not np.all(np.isfinite(v)):
                state["reason"] = f"{name} is NaN/inf at an iterate of SLSQP"
                raise _NonFinite(state["reason"])
            return v

        def g_at(x):
            if cache["gx"] is None or not np.array_equal(cache["gx"], x):
                cache["g"] = check("g(x)", fun.g(x), x)
                cache["gx"] = x.copy()
            return cache["g"]

        def j_at(x):
            if cache["jx"] is None or not np.array_equal(cache["jx"], x):
                cache["j"] = check("the Jacobian of g", fun.jac_g(x).toarray(), x)
                cache["jx"] = x.copy()
            return cache["j"]

        def f(x):
            return check("f(x)", np.array(fun.f(x)), x).item()

        def df(x):
            return check("grad f(x)", fun.grad_f(x), x)

        cons = []
        if eq.size:
            cons.append({"type": "eq", "fun": lambda x: g_at(x)[eq] - lbg[eq],
                         "jac": lambda x: j_at(x)[eq]})
        if lo.size or up.size:
            cons.append({"type": "ineq",
                         "fun": lambda x: np.concatenate([g_at(x)[lo] - lbg[lo], ubg[up] - g_at(x)[up]]),
                         "jac": lambda x: np.vstack([j_at(x)[lo], -j_at(x)[up]])})

        deadline = None if opts["max_wall_time"] is None else t_start + float(opts["max_wall_time"])

        def callback(intermediate_result):
            x = np.asarray(intermediate_result.x, float).copy()
            state["x"] = x
            state["it"] += 1
            if progress is not None:
                inf = nlp.violation(x, g_at(x))
                progress(state["it"], float(intermediate_result.fun) * nlp.f_scale, inf, {})
            if deadline is not None and time.perf_counter() > deadline:
                state["reason"] = "max_time"
                raise StopIteration

        bounds = list(zip(lbx, ubx))
        res = None
        native: Any = None
        message = ""
        interrupted = False
        from .threads import blas_threads

        try:
            with warnings.catch_warnings(), blas_threads(1):
                warnings.simplefilter("ignore", RuntimeWarning)
                res = minimize(f, x0, jac=df, bounds=bounds, constraints=cons, method="SLSQP",
                               callback=callback,
                               options={"ftol": float(opts["tol"]), "maxiter": int(opts["max_iter"]),
                                        "disp": False})
        except _NonFinite as exc:
            native, message = "non_finite", str(exc)
        except KeyboardInterrupt:
            interrupted = True
            native, message = "interrupted", "interrupted by the user"
        except Exception as exc:  # noqa: BLE001 - a solver failure becomes a status
            native, message = "exception", f"SLSQP failed: {type(exc).__name__}: {exc}"
        elapsed = time.perf_counter() - t_start

        if res is not None:
            x = np.asarray(res.x, float)
            native = int(res.status)
            message = str(res.message)
            iterations = int(res.nit)
        else:
            x = state["x"]
            iterations = state["it"]
        try:
            g = fun.g(x)
            fx = fun.f(x)
        except Exception:  # noqa: BLE001
            g, fx = np.full(nlp.m, math.nan), math.nan
        viol = nlp.violation(x, g) if np.all(np.isfinite(g)) else math.inf

        if res is None:
            status = "interrupted" if interrupted else ("numerical_error" if native == "non_finite"
                                                        else "error")
        elif state["reason"] == "max_time":
            status, message = "max_time", f"wall-time limit {opts['max_wall_time']} s reached"
        else:
            status = map_status(native, viol, float(opts["feas_tol"]))
            if status == "optimal" and viol > float(opts["feas_tol"]):
                status = "numerical_error"
                message += f" (but the constraint violation is {viol:.2e})"

        lam_g = lam_x = None
        if res is not None and getattr(res, "multipliers", None) is not None:
            mu = np.asarray(res.multipliers, float)
            lam_g = np.zeros(nlp.m)
            k = eq.size
            lam_g[eq] = -mu[:k]
            lam_g[lo] -= mu[k:k + lo.size]
            lam_g[up] += mu[k + lo.size:k + lo.size + up.size]
            try:
                r = fun.grad_f(x) + fun.jac_g(x).T @ lam_g
                scale = np.maximum(1.0, np.abs(x))
                at_bound = (np.abs(x - lbx) <= 1e-9 * scale) | (np.abs(x - ubx) <= 1e-9 * scale)
                lam_x = np.where(at_bound, -r, 0.0)
            except Exception:  # noqa: BLE001
                lam_x = None
        return NLPResult(x=x, f=float(fx), g=np.asarray(g, float), status=status, message=message,
                         native_status=native, lam_g=lam_g, lam_x=lam_x, iterations=iterations,
                         solve_time=elapsed, backend=self.name,
                         stats={"n_eq": int(eq.size), "n_ineq": int(lo.size + up.size),
                                "max_violation": float(viol)})
