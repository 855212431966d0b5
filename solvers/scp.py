"""Sequential convex programming in the SCvx style (``"scp"``).

Mao, Szmuk, Acikmese, "Successive convexification of non-convex optimal
control problems and its convergence properties" (CDC 2016) and
"Successive convexification: a superlinearly convergent algorithm for
non-convex optimal control problems" (arXiv:1804.06539, 2018).

At the iterate ``x_k`` the convex subproblem in the step ``d`` is ::

    min  grad_f(x_k)^T d + 1/2 d^T H d + w * (sum(t) + sum(p + q))
    s.t. g_i(x_k) + J_i(x_k) d - p_i + q_i = lbg_i,   p, q >= 0    (equality rows)
         lbg_i - t_i <= g_i(x_k) + J_i(x_k) d <= ubg_i + t_i, t >= 0 (inequality rows)
         lbx - x_k <= d <= ubx - x_k                              (hard bounds)
         ||d|| <= r                                               (trust region, inf or 2 norm)

``t, p, q`` are the virtual controls (slacks).

``H`` (option ``quadratic``) is the objective's exact Hessian when that is
constant (a quadratic objective; made positive semidefinite by an eigenvalue
clip), plus by default the positive part of the diagonal of the Hessian of
``lam^T g`` at the last subproblem's multipliers; ``"auto"`` is classic SCvx
(no constraint curvature), ``"gershgorin"`` the whole Lagrangian Hessian
shifted to diagonal dominance.  The virtual controls make every subproblem
feasible; their weight ``w`` is an exact penalty: a point where they vanish
and the step is zero is a KKT point of the NLP when ``w`` exceeds the largest
multiplier.  Termination is on the NLP's KKT residual with the subproblem's
multipliers (trust region inactive, virtual controls below ``feas_tol``).

The subproblem is a cvxpy problem built ONCE with Parameters (DPP): the
Jacobian enters as a parameter vector of its nonzeros (the fixed CasADi
sparsity pattern) scattered by a constant sparse matrix, so cvxpy compiles
once and each iteration only sets parameter values.  Clarabel (default) or
OSQP solves it.

Trust-region rule (SCvx): with the penalised merit
``phi(x) = f(x) + w * sum(max(0, lbg - g, g - ubg))`` and its convex model
``L``, ``rho = (phi(x_k) - phi(z)) / (phi(x_k) - L(z))``; reject if
``rho < rho0`` (shrink ``r /= alpha``), accept and shrink if ``rho < rho1``,
accept if ``rho < rho2``, accept and grow ``r *= beta`` otherwise.  A trial
point where f or g is NaN/inf is rejected like a bad step.

Suits smooth, moderately nonlinear problems with a reasonable initial guess,
in particular linear or convex-quadratic objectives with nonlinear
constraints (SCvx's design case).  Not for strongly nonconvex objectives: the
objective model is its convex part, and convergence near a solution is slow
(at best linear) for problems whose solution is not a vertex of the
linearised constraints (measured in docs/backend-pyomo-scp.md: the quadrotor
from its default guess is 24 % above the optimum after 300 iterations; from a
guess within 1 % it converges to 1.7e-8).
"""

from __future__ import annotations

import math
import time
import warnings
from typing import Any

import numpy as np
import scipy.sparse as sp

from ocp.errors import OcpWarning, SolverError
from ocp.nlp import NLP, NLPResult, ProgressCallback

from .base import Backend

SUITS = ("smooth, moderately nonlinear NLPs with a reasonable initial guess; linear or convex "
         "quadratic objectives with nonlinear constraints. Not for strongly nonconvex objectives "
         "(the objective model is linear or its convex part), and expect linear convergence on "
         "problems whose solution is not a vertex of the linearised constraints")


class SCPWarning(OcpWarning):
    """The SCP backend met a problem outside the class it suits (see ``solvers.scp.SUITS``)."""


def _viol(g: np.ndarray, lo: np.ndarray, up: np.ndarray) -> np.ndarray:
    return np.maximum(0.0, np.maximum(lo - g, g - up))


class SCP(Backend):
    """Sequential convex programming, SCvx-style, convex subproblems by cvxpy (``"scp"``).

    Options
    -------
    max_iter : int
        Iteration limit (subproblems solved), default 300.
    kkt_tol : float
        Stop ("optimal") when the NLP's stationarity residual
        ``||grad f + J^T lam_g + lam_x||_inf`` at the iterate, with the
        multipliers of the subproblem solved there, is below
        ``kkt_tol * (1 + ||grad f||_inf)``, the violation below ``feas_tol``
        and the trust region inactive (default 1e-8).
    tol : float
        Model-stationarity tolerance: also stop when the step is below
        ``tol * (1 + ||x_k||_inf)`` or the predicted merit reduction below
        ``tol * (1 + |phi|)`` with the trust region inactive ("optimal" if the
        violation is below ``feas_tol``, else "infeasible"; default 1e-9).
    second_order_correction : bool
        When a step is poor (rho < rho1), re-solve the subproblem with the
        constraint values seen at the trial point (default True).
    feas_tol : float
        Largest constraint violation (scaled) accepted as feasible (default 1e-8).
    penalty : float
        Weight ``w`` of the virtual controls (default 100; must exceed the
        largest multiplier of the scaled NLP for the exact-penalty argument).
    trust_region : float
        Initial radius (scaled variables; default 0.1).
    trust_norm : {"inf", "2"}
    r_min, r_max : float
        Radius limits (default 1e-12, 1e3).
    rho0, rho1, rho2, alpha, beta : float
        SCvx trust-region parameters (default 0, 0.25, 0.7, 2, 3.2).
    quadratic : {"diagonal", "auto", "gershgorin", "none"}
        Objective model.  "auto" = classic SCvx: the exact Hessian of the
        objective when it is constant (PSD part), linear otherwise.
        "diagonal" (default) adds the positive part of the diagonal of the
        Hessian of ``lam^T g`` (plus of f when f is not quadratic), with the
        multipliers of the last subproblem, as a cvxpy parameter.
        "gershgorin" adds the whole Lagrangian Hessian made diagonally
        dominant (PSD) by the smallest diagonal shift.  "none" = linear.
    qp_solver : {"CLARABEL", "OSQP"}
    qp_tol : float
        Tolerance passed to the convex solver (default 1e-10).
    max_wall_time : float or None
    """

    name = "scp"
    needs_hessian = False           # first derivatives only ("diagonal" uses the Hessian's diagonal)
    handles_bounds = True           # bounds are hard constraints of every subproblem
    returns_multipliers = True      # duals of the last convex subproblem (trust region inactive)
    handles_nonconvex_objective = False
    option_defaults = {"max_iter": 300, "tol": 1e-9, "feas_tol": 1e-8, "penalty": 100.0,
                       "trust_region": 0.1, "trust_norm": "inf", "r_min": 1e-12, "r_max": 1e3,
                       "rho0": 0.0, "rho1": 0.25, "rho2": 0.7, "alpha": 2.0, "beta": 3.2,
                       "quadratic": "diagonal", "qp_solver": "CLARABEL", "qp_tol": 1e-10,
                       "kkt_tol": 1e-8, "second_order_correction": True,
                       "max_wall_time": None}

    # -- the subproblem ------------------------------------------------------------------
    def _build(self, nlp: NLP):
        import cvxpy as cp

        fn = nlp.functions
        n, m = nlp.n, nlp.m
        spJ = fn.jac_sparsity
        rows = np.asarray(spJ.get_triplet()[0], int)
        cols = np.asarray(spJ.get_triplet()[1], int)
        nnz = len(rows)
        lbg, ubg = np.asarray(nlp.lbg, float), np.asarray(nlp.ubg, float)
        lbx, ubx = np.asarray(nlp.lbx, float), np.asarray(nlp.ubx, float)
        eq = np.isfinite(lbg) & (lbg == ubg)
        ie = np.flatnonzero(eq)
        iu = np.flatnonzero(np.isfinite(ubg) & ~eq)
        il = np.flatnonzero(np.isfinite(lbg) & ~eq)
        rows_t = np.union1d(iu, il)
        pos = {r: k for k, r in enumerate(rows_t)}
        d = cp.Variable(n, name="step")
        t = cp.Variable(len(rows_t), nonneg=True, name="virtual_control_ineq")
        vp = cp.Variable(len(ie), nonneg=True, name="virtual_control_eq_plus")
        vm = cp.Variable(len(ie), nonneg=True, name="virtual_control_eq_minus")
        P = {"grad": cp.Parameter(n, name="grad"),
             "c": cp.Parameter(m, name="c"), "jnz": cp.Parameter(nnz, name="jac_nonzeros"),
             "r": cp.Parameter(nonneg=True, name="radius")}
        cons = []
        h_const = self._constant_hessian(nlp)
        obj = P["grad"] @ d
        if h_const is not None:
            obj = obj + 0.5 * cp.quad_form(d, cp.psd_wrap(h_const)) if h_const.nnz else obj
        quad = str(self.options["quadratic"])
        if quad not in ("auto", "none", "diagonal", "gershgorin"):
            raise SolverError(f"solver 'scp': quadratic={quad!r}; use 'auto', 'none', 'diagonal' or "
                              "'gershgorin'")
        if quad == "diagonal":
            P["hdiag"] = cp.Parameter(n, nonneg=True, name="hess_diag")
            obj = obj + 0.5 * cp.sum(cp.multiply(P["hdiag"], cp.square(d)))
        pairs = None
        if quad == "gershgorin":
            hi, hj = (np.asarray(a, int) for a in fn.hess_sparsity.get_triplet())
            keep = hi < hj
            pairs = (hi[keep], hj[keep])
            P["ap"] = cp.Parameter(int(keep.sum()), nonneg=True, name="hess_pos")
            P["am"] = cp.Parameter(int(keep.sum()), nonneg=True, name="hess_neg")
            P["he"] = cp.Parameter(n, nonneg=True, name="hess_excess")
            terms = [cp.sum(cp.multiply(P["he"], cp.square(d)))]
            if keep.any():
                terms += [cp.sum(cp.multiply(P["ap"], cp.square(d[pairs[0]] + d[pairs[1]]))),
                          cp.sum(cp.multiply(P["am"], cp.square(d[pairs[0]] - d[pairs[1]])))]
            obj = obj + 0.5 * sum(terms[1:], terms[0])
        P["w"] = cp.Parameter(nonneg=True, name="penalty")
        if len(rows_t):
            obj = obj + P["w"] * cp.sum(t)
        if len(ie):
            obj = obj + P["w"] * (cp.sum(vp) + cp.sum(vm))
        if m:
            if nnz:
                S = sp.csr_matrix((np.ones(nnz), (rows, np.arange(nnz))), shape=(m, nnz))
                v = P["c"] + S @ cp.multiply(P["jnz"], d[cols])
            else:
                v = P["c"] + 0 * cp.sum(d)
            tu = np.array([pos[r] for r in iu], int)
            tl = np.array([pos[r] for r in il], int)
            c_eq = v[ie] - lbg[ie] - vp + vm == 0 if len(ie) else None
            c_up = v[iu] <= ubg[iu] + t[tu] if len(iu) else None
            c_lo = v[il] >= lbg[il] - t[tl] if len(il) else None
            cons += [c for c in (c_eq, c_up, c_lo) if c is not None]
        else:
            c_eq = c_up = c_lo = None
        bu = np.flatnonzero(np.isfinite(ubx))
        bl = np.flatnonzero(np.isfinite(lbx))
        P["dup"] = cp.Parameter(len(bu), name="ubx_minus_xk")
        P["dlo"] = cp.Parameter(len(bl), name="lbx_minus_xk")
        b_up = d[bu] <= P["dup"] if len(bu) else None
        b_lo = d[bl] >= P["dlo"] if len(bl) else None
        cons += [c for c in (b_up, b_lo) if c is not None]
        if str(self.options["trust_norm"]) in ("inf", "linf", "l_inf"):
            cons += [d <= P["r"], -d <= P["r"]]
        elif str(self.options["trust_norm"]) in ("2", "l2"):
            cons += [cp.norm(d, 2) <= P["r"]]
        else:
            raise SolverError(f"solver 'scp': trust_norm={self.options['trust_norm']!r}; use 'inf' or '2'")
        prob = cp.Problem(cp.Minimize(obj), cons)
        if not prob.is_dpp():  # pragma: no cover - a construction error of ours
            raise SolverError("solver 'scp': the convex subproblem is not DPP (internal error)")
        sub = {"prob": prob, "d": d, "t": t, "P": P, "iu": iu, "il": il, "ie": ie, "c_eq": c_eq, "c_up": c_up, "c_lo": c_lo,
               "bu": bu, "bl": bl, "pairs": pairs, "b_up": b_up, "b_lo": b_lo, "H": h_const, "rows_t": rows_t}
        return sub

    def _constant_hessian(self, nlp: NLP):
        """The objective's Hessian if it is constant (PSD part), else ``None`` (or 0 if 'none')."""
        import casadi as ca

        if self.options["quadratic"] == "none":
            return None
        ex = nlp.expanded()
        H = ca.hessian(ex.f, ex.x)[0]
        if ca.depends_on(H, ex.x):
            return None
        Hd = np.asarray(ca.Function("H", [ex.x], [H])(np.zeros(nlp.n)), float)
        if not np.any(Hd):
            return sp.csc_matrix((nlp.n, nlp.n))
        idx = np.flatnonzero(np.any(Hd != 0, axis=0) | np.any(Hd != 0, axis=1))
        blk = 0.5 * (Hd[np.ix_(idx, idx)] + Hd[np.ix_(idx, idx)].T)
        lam, V = np.linalg.eigh(blk)
        if lam.min() < -1e-12 * max(1.0, abs(lam).max()):
            warnings.warn("solver 'scp': the objective's Hessian is indefinite; only its positive "
                          f"semidefinite part is used. SCP suits {SUITS}", SCPWarning, stacklevel=4)
        blk = (V * np.maximum(lam, 0.0)) @ V.T
        full = np.zeros((nlp.n, nlp.n))
        full[np.ix_(idx, idx)] = 0.5 * (blk + blk.T)
        return sp.csc_matrix(full)

    def _solve_sub(self, sub) -> tuple[bool, str]:
        import cvxpy as cp

        name = str(self.options["qp_solver"]).upper()
        tol = float(self.options["qp_tol"])
        kw: dict[str, Any]
        if name == "CLARABEL":
            kw = {"tol_gap_abs": tol, "tol_gap_rel": tol, "tol_feas": tol, "max_iter": 500}
        elif name == "OSQP":
            # OSQP (first order) does not reach 1e-10; polishing recovers the active set
            eps = max(tol, 1e-7)
            kw = {"eps_abs": eps, "eps_rel": eps, "max_iter": 50000, "polish": True}
        else:
            raise SolverError(f"solver 'scp': qp_solver={name!r}; use 'CLARABEL' or 'OSQP'")
        try:
            with warnings.catch_warnings():  # "inaccurate" is recorded in the status counts instead
                warnings.simplefilter("ignore", UserWarning)
                sub["prob"].solve(solver=name, warm_start=True, **kw)
        except cp.error.SolverError as exc:
            return False, f"{name} failed: {exc}"
        st = sub["prob"].status
        self._qp_status[st] = self._qp_status.get(st, 0) + 1
        return st in ("optimal", "optimal_inaccurate") and sub["d"].value is not None, st

    # -- the iteration -------------------------------------------------------------------
    def solve(self, nlp: NLP, progress: ProgressCallback | None = None) -> NLPResult:
        o = self.options
        t0 = time.perf_counter()
        fn = nlp.functions
        lbx, ubx = np.asarray(nlp.lbx, float), np.asarray(nlp.ubx, float)
        lbg, ubg = np.asarray(nlp.lbg, float), np.asarray(nlp.ubg, float)
        x = np.clip(np.asarray(nlp.x0, float), lbx, ubx)
        w = float(o["penalty"])
        tol, ftol = float(o["tol"]), float(o["feas_tol"])
        r = float(o["trust_region"])
        log_lines = [" iter   objective      infeas     merit        step       radius     rho    "
                     "stationarity"]

        def result(status, msg, x, it, lam_g=None, lam_x=None, extra=None):
            f, g = _safe_eval(fn, x, nlp.m)
            stats = {"scp_radius": float(r), "scp_build_time_s": build_time,
                     "scp_max_virtual_control": float(np.max(_viol(g, lbg, ubg), initial=0.0)),
                     "scp_penalty": w,
                     "scp_subproblem_status": ", ".join(f"{k}: {v}" for k, v in self._qp_status.items())}
            stats.update(extra or {})
            return NLPResult(x=x, f=f, g=g, lam_g=lam_g, lam_x=lam_x, status=status, message=msg,
                             native_status=status, iterations=it, backend=self.name,
                             solve_time=time.perf_counter() - t0, log="\n".join(log_lines),
                             stats=stats)

        build_time = 0.0
        self._qp_status: dict[str, int] = {}
        f, g = _safe_eval(fn, x, nlp.m)
        if not (math.isfinite(f) and np.all(np.isfinite(g))):
            return result("numerical_error", "solver 'scp': f or g is NaN/inf at the initial point", x, 0)
        try:
            tb = time.perf_counter()
            sub = self._build(nlp)
            build_time = time.perf_counter() - tb
        except SolverError as exc:
            return result("error", str(exc), x, 0)
        P = sub["P"]
        H = sub["H"]
        P["w"].value = w
        # the objective's own curvature is already in H when it is constant: do not count it twice
        sigma_f = 0.0 if H is not None else 1.0
        rows, cols = (np.asarray(a, int) for a in fn.jac_sparsity.get_triplet())

        kkt_tol = float(o["kkt_tol"])

        def merit(f, g):
            return f + w * float(np.sum(_viol(g, lbg, ubg)))

        def model(dz, grad, J):
            """The convex model of the merit at x + dz."""
            val = f + grad @ dz + w * float(np.sum(_viol(g + J @ dz, lbg, ubg)))
            if H is not None and H.nnz:
                val += 0.5 * float(dz @ (H @ dz))
            if "hdiag" in P:
                val += 0.5 * float(np.sum(P["hdiag"].value * dz * dz))
            if "he" in P:
                pi, pj = sub["pairs"]
                val += 0.5 * float(np.sum(P["he"].value * dz * dz)
                                   + np.sum(P["ap"].value * (dz[pi] + dz[pj]) ** 2)
                                   + np.sum(P["am"].value * (dz[pi] - dz[pj]) ** 2))
            return val

        phi = merit(f, g)
        lam_g = lam_x = None
        lam_for_hess = np.zeros(nlp.m)
        n_qp_fail = 0
        n_nan = 0
        it = 0
        for it in range(1, int(o["max_iter"]) + 1):
            if o["max_wall_time"] is not None and time.perf_counter() - t0 > float(o["max_wall_time"]):
                return result("max_time", "solver 'scp': wall-time limit reached; last accepted iterate "
                              "kept", x, it - 1, lam_g, lam_x)
            grad = fn.grad_f(x)
            J = fn.jac_g(x)
            jnz = _nonzeros_in_pattern(J, rows, cols)
            P["grad"].value = grad
            P["jnz"].value = jnz
            P["c"].value = g
            P["dup"].value = (ubx - x)[sub["bu"]]
            P["dlo"].value = (lbx - x)[sub["bl"]]
            P["r"].value = r
            if "hdiag" in P:
                Hl = fn.hess_lag(x, lam_for_hess, sigma_f)
                P["hdiag"].value = np.maximum(Hl.diagonal(), 0.0)
            if "he" in P:
                _gershgorin(P, fn.hess_lag(x, lam_for_hess, sigma_f), sub["pairs"])
            ok, qst = self._solve_sub(sub)
            if not ok:
                n_qp_fail += 1
                if n_qp_fail > 5 or r <= float(o["r_min"]):
                    return result("numerical_error", f"solver 'scp': the convex subproblem failed "
                                  f"({qst}); last accepted iterate kept", x, it, lam_g, lam_x)
                r = max(r / float(o["alpha"]), float(o["r_min"]))
                continue
            n_qp_fail = 0
            z = np.clip(x + np.asarray(sub["d"].value, float), lbx, ubx)
            dz = z - x
            step = float(np.max(np.abs(dz), initial=0.0))
            Lz = model(dz, grad, J)
            pred = phi - Lz
            lam_g, lam_x = self._duals(sub, nlp)
            # first-order optimality of the NLP at x_k with the subproblem's multipliers
            stat = float(np.max(np.abs(grad + J.T @ lam_g + lam_x), initial=0.0))
            viol_k = float(np.max(_viol(g, lbg, ubg), initial=0.0))
            kkt_scale = 1.0 + float(np.max(np.abs(grad), initial=0.0))
            tr_active = step >= 0.99 * r
            if progress is not None:
                try:
                    progress(it, f * nlp.f_scale, viol_k, {"radius": r, "step": step, "stationarity": stat})
                except KeyboardInterrupt:
                    return result("interrupted", "solver 'scp': interrupted by the user", x, it,
                                  lam_g, lam_x, {})
            if viol_k <= ftol and stat <= kkt_tol * kkt_scale and not tr_active:
                log_lines.append(f"{it:5d} {f:14.8e} {viol_k:10.3e} {phi:12.6e} {step:10.3e} "
                                 f"{r:10.3e} {'kkt':>8s} {stat:9.2e}")
                return result("optimal", "solver 'scp': converged (KKT conditions hold to kkt_tol, "
                              "virtual controls vanish)", x, it, lam_g, lam_x,
                              {"scp_stationarity": stat})
            fz, gz = _safe_eval(fn, z, nlp.m)
            finite = math.isfinite(fz) and bool(np.all(np.isfinite(gz)))
            phiz = merit(fz, gz) if finite else math.inf
            n_nan += 0 if finite else 1
            rho = _ratio(phi, phiz, pred)
            soc = ""
            if finite and rho < float(o["rho1"]) and bool(o["second_order_correction"]) and nlp.m:
                # second-order correction: the same model at x_k, with the constraint curvature
                # seen at z moved into the constant term (counters the Maratos effect)
                P["c"].value = gz - J @ dz
                ok2, _ = self._solve_sub(sub)
                P["c"].value = g
                if ok2:
                    z2 = np.clip(x + np.asarray(sub["d"].value, float), lbx, ubx)
                    f2, g2 = _safe_eval(fn, z2, nlp.m)
                    if math.isfinite(f2) and np.all(np.isfinite(g2)):
                        phi2 = merit(f2, g2)
                        rho2 = _ratio(phi, phi2, pred)
                        if rho2 > rho:
                            z, fz, gz, phiz, rho, soc = z2, f2, g2, phi2, rho2, "s"
                            dz = z - x
                            step = float(np.max(np.abs(dz), initial=0.0))
            log_lines.append(f"{it:5d} {f:14.8e} {viol_k:10.3e} {phi:12.6e} {step:10.3e} "
                             f"{r:10.3e} {rho:7.3g}{soc or ' '} {stat:9.2e}")
            # the model predicts no decrease although KKT is not met to kkt_tol: stationary for
            # the convex model (e.g. an infeasible stationary point of the penalty)
            step_small = step <= tol * (1.0 + float(np.max(np.abs(x), initial=0.0)))
            if (pred <= tol * (1.0 + abs(phi)) or step_small) and not tr_active:
                if finite and phiz <= phi:
                    x, f, g, phi = z, fz, gz, phiz
                viol = float(np.max(_viol(g, lbg, ubg), initial=0.0))
                if viol <= ftol and stat <= 1e3 * kkt_tol * kkt_scale:
                    status = "optimal" if stat <= kkt_tol * kkt_scale else "acceptable"
                    return result(status, "solver 'scp': converged (the convex model predicts no "
                                  f"further decrease; stationarity {stat:.2g})", x, it, lam_g, lam_x,
                                  {"scp_stationarity": stat})
                if viol <= ftol:
                    why = (f"; {n_nan} trial points gave NaN/inf in f or g" if n_nan else "")
                    return result("numerical_error", "solver 'scp': the convex model predicts no "
                                  f"further decrease but the KKT residual is {stat:.3g}: the "
                                  f"linearisation is unreliable here{why}. The last finite "
                                  f"iterate is kept. SCP suits {SUITS}", x, it, lam_g, lam_x,
                                  {"scp_stationarity": stat, "scp_nan_trials": n_nan})
                return result("infeasible", f"solver 'scp': converged to a point where the virtual "
                              f"controls do not vanish (max violation {viol:.3g} > feas_tol = "
                              f"{ftol:g}): the problem is (locally) infeasible from this guess. SCP "
                              f"suits {SUITS}", x, it, lam_g, lam_x)
            # SCvx trust-region update
            if rho < float(o["rho0"]):
                r = r / float(o["alpha"])
            else:
                x, f, g, phi = z, fz, gz, phiz
                lam_for_hess = lam_g if lam_g is not None else lam_for_hess
                if rho < float(o["rho1"]):
                    r = r / float(o["alpha"])
                elif rho >= float(o["rho2"]):
                    r = r * float(o["beta"])
            r = min(r, float(o["r_max"]))
            if r < float(o["r_min"]):
                if n_nan:
                    return result("numerical_error", f"solver 'scp': {n_nan} trial points gave NaN/inf in "
                                  "f or g and the trust region collapsed; the last finite iterate is "
                                  "kept", x, it, lam_g, lam_x)
                viol = float(np.max(_viol(g, lbg, ubg), initial=0.0))
                return result("numerical_error", f"solver 'scp': the trust region collapsed "
                              f"(r < r_min = {float(o['r_min']):g}, max violation {viol:.3g}); the "
                              f"linear model does not predict the merit here. SCP suits {SUITS}",
                              x, it, lam_g, lam_x)
        viol = float(np.max(_viol(g, lbg, ubg), initial=0.0))
        return result("max_iterations", f"solver 'scp': iteration limit {int(o['max_iter'])} reached "
                      f"(max violation {viol:.3g}); last accepted iterate kept", x, it, lam_g, lam_x)

    @staticmethod
    def _duals(sub, nlp: NLP):
        """Multipliers (L = f + lam_g^T g + lam_x^T x) from the subproblem's duals."""
        lam_g = np.zeros(nlp.m)
        lam_x = np.zeros(nlp.n)
        for con, idx, sgn, out in ((sub["c_eq"], sub["ie"], 1.0, lam_g), (sub["c_up"], sub["iu"], 1.0, lam_g), (sub["c_lo"], sub["il"], -1.0, lam_g),
                                   (sub["b_up"], sub["bu"], 1.0, lam_x), (sub["b_lo"], sub["bl"], -1.0, lam_x)):
            if con is None or con.dual_value is None:
                continue
            out[idx] += sgn * np.asarray(con.dual_value, float).reshape(-1)
        return lam_g, lam_x


def _gershgorin(P: dict, Hl: sp.csc_matrix, pairs) -> None:
    """Parameters of 1/2 d^T M d, M = H + the smallest diagonal shift making it diagonally dominant.

    d^T M d = sum_{i<j} [max(H_ij,0) (d_i + d_j)^2 + max(-H_ij,0) (d_i - d_j)^2] + sum_i e_i d_i^2,
    e_i = max(H_ii - sum_{j != i} |H_ij|, 0): positive semidefinite by construction, equal to H
    where H is already diagonally dominant.
    """
    H = sp.csc_matrix(Hl)
    pi, pj = pairs
    hij = np.asarray(H[pi, pj], float).reshape(-1) if len(pi) else np.zeros(0)
    A = abs(H)
    off = np.asarray(A.sum(axis=1)).reshape(-1) - abs(H.diagonal())
    P["ap"].value = np.maximum(hij, 0.0)
    P["am"].value = np.maximum(-hij, 0.0)
    P["he"].value = np.maximum(H.diagonal() - off, 0.0)


def _ratio(phi: float, phiz: float, pred: float) -> float:
    """SCvx ratio of actual to predicted merit reduction (-inf for a non-finite trial point)."""
    if not math.isfinite(phiz):
        return -math.inf
    actual = phi - phiz
    if pred <= 0.0:
        return 1.0 if actual >= 0.0 else -math.inf
    return actual / pred


def _nonzeros_in_pattern(J: sp.csc_matrix, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Values of ``J`` at the (row, col) triplets of the fixed pattern (0 where absent)."""
    if J.nnz == len(rows):  # CasADi's structural pattern, nonzeros in the same (CSC) order
        return np.asarray(J.data, float)
    return np.asarray(sp.csc_matrix(J)[rows, cols], float).reshape(-1)


def _safe_eval(fn, x: np.ndarray, m: int) -> tuple[float, np.ndarray]:
    try:
        with np.errstate(all="ignore"):
            f = fn.f(x)
            g = fn.g(x)
    except Exception:  # noqa: BLE001 - CasADi raises on some invalid evaluations
        return math.nan, np.full(m, math.nan)
    return f, g
