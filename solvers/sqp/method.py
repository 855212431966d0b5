"""ocpkit's own SQP method (backend ``"sqp"``); QP subproblems by OSQP.

One iteration at ``(x, lam_g, lam_x)``:

1. Evaluate ``f, g, grad f, J`` and the exact Hessian of the Lagrangian
   ``H = hess(f + lam_g^T g)`` (CasADi, :mod:`solvers.sqp.evaluator`), or a damped BFGS
   matrix; rows of ``g`` with a Jacobian entry above ``scale_max_gradient`` at the start
   are scaled down (as IPOPT's gradient-based scaling).
2. Exact step: on the active set of the previous step, the KKT point of the QP
   with the exact Hessian plus the least inertia-correcting ``delta I``
   (:func:`solvers.sqp.active_set.active_set_step`); when it is primal and dual feasible
   for the QP, OSQP is skipped.
3. Otherwise convexify for OSQP (sparse positive-definiteness test; the
   augmented-Lagrangian term ``rho J_A^T J_A`` on the equality and previously
   active rows, then if needed ``delta I``), solve the QP with OSQP
   (:mod:`solvers.sqp.osqp_qp`: fixed pattern, values updated, warm start,
   polishing, tolerance tied to the current KKT error), refine it exactly
   (:func:`solvers.sqp.active_set.refine`) and take the exact step of 2. from the
   active set OSQP found (``delta`` floors when the active-set iteration does not
   converge); the convexified step only when that fails.
   An inconsistent QP is relaxed by the residual of a least-squares normal step
   (:mod:`solvers.sqp.restoration`; the l1-elastic QP of :mod:`solvers.sqp.elastic` with
   ``restoration=False`` or when the normal step fails); when the normal step cannot reduce
   the linearised violation the problem is declared locally infeasible.
4. Globalise with the l1 merit ``f + nu ||c(x)||_1``, Armijo backtracking and a
   second-order correction when the full step is rejected.  NaN/inf at a trial
   point is treated as a rejected step.
5. Stop when the scaled KKT error (stationarity, primal feasibility,
   complementarity, as IPOPT scales them) is below ``tol``.

``max_wall_time`` is checked inside the iteration too (OSQP's ``time_limit``, the
active-set rounds, the line search): :class:`solvers.sqp.osqp_qp.DeadlineReached` ends the
run as ``max_time`` with the last accepted iterate.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import scipy.sparse as sp

from ocp.nlp import NLP, NLPResult, ProgressCallback

from ..base import Backend
from . import osqp_qp as _osqp_qp
from .active_set import InertiaControl, active_set_step, initial_active_set, primal_active_set_step, refine
from .elastic import _Elastic
from .evaluator import _csc_values_in_order, _Evaluator
from .kkt import is_positive_definite
from .osqp_qp import INF, DeadlineReached, OsqpSubproblem, Pattern, QPSolution, check_deadline
from .restoration import NormalStep, relax, relaxation


def _single_threaded_blas():
    """One BLAS thread: the dense factorisations here are small, and threaded BLAS on a
    loaded machine is 30x slower for them (measured: 0.09 s vs 0.003 s for n = 345)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # optional dependency
        import contextlib

        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")


class Sqp(Backend):
    """Sequential quadratic programming with OSQP subproblems (``"sqp"``).

    Options
    -------
    tol : float
        Scaled KKT tolerance (default 1e-8).
    acceptable_tol : float
        KKT error accepted when the method cannot make progress (default 1e-6).
    max_iter : int
        Iteration limit (default 500).
    hessian : {"exact", "bfgs"}
        Exact Hessian of the Lagrangian (default) or damped BFGS (Powell).
    convexify : {"auto", "delta"}
        ``"auto"``: augmented-Lagrangian ``rho J_A^T J_A`` first, then ``delta I``;
        ``"delta"``: ``delta I`` only.
    refine : bool
        Refine each OSQP solution by an active-set KKT solve (default True).
    polish : bool
        OSQP solution polishing (default True).
    qp_max_iter : int
        OSQP iteration limit per QP (default 20000).
    soc : bool
        Second-order correction (default True).
    newton_step : bool
        On the active set the regularised QP found, use the exact-Hessian step when
        the KKT matrix has the right inertia and no Levenberg-Marquardt damping is in
        force (default True).
    max_wall_time : float or None
        Wall-time limit in seconds, also checked inside an iteration (OSQP's ``time_limit``,
        the active-set rounds, the line search).
    scale_max_gradient : float
        Gradient-based row scaling as IPOPT's: a constraint row whose Jacobian at the start
        has max|entry| above this is scaled down to it (default 1000; IPOPT uses 100, which here changed
        the path on other problems; 0 = off).
    expand : bool
        Use SX (expanded) functions (default True).
    nan_limit : int
        Stop with ``numerical_error`` after this many consecutive iterations whose
        line search met NaN/inf (default 8).
    primal_active_set : bool
        When the primal-dual active-set loop fails on the QP with the exact Hessian (degenerate
        working sets: bang-bang controls), solve it by a primal active-set method from the
        convexified QP's exact solution (default True; after 3 failures in a row only every
        10th iteration).
    globalization : {"merit", "filter"}
        ``"merit"`` (default): l1 merit function with Armijo backtracking; ``"filter"``: the
        filter of Waechter & Biegler (2006) with the switching condition, the l1 merit as the
        fallback when the filter rejects every step length (measured: cart-pole 24 instead of
        105 iterations, but orbit-raising ends at another local optimum; docs/backends.md).
    restoration : bool
        An inconsistent QP is relaxed by the residual of the least-squares normal step
        (:mod:`solvers.sqp.restoration`, default True); False: the l1-elastic QP instead.
    bounds : {"active-set", "barrier"}
        ``"active-set"`` (default): bounds and inequality rows are QP constraints;
        ``"barrier"``: a primal-dual log barrier on them, one SQP per barrier parameter
        (:mod:`solvers.sqp.barrier`; needs ``pypardiso``).  Measured: free-flying-robot, which
        the active-set mode does not finish, in 75 iterations (docs/backends.md).
    """

    name = "sqp"
    needs_hessian = True
    handles_bounds = True
    returns_multipliers = True
    option_defaults = {"tol": 1e-8, "acceptable_tol": 1e-6, "max_iter": 500, "hessian": "exact",
                       "convexify": "auto", "refine": True, "polish": True, "qp_max_iter": 20000,
                       "soc": True, "newton_step": True, "max_wall_time": None, "expand": True, "nan_limit": 8,
                       "scale_max_gradient": 1000.0, "primal_active_set": True, "globalization": "merit", "restoration": True, "bounds": "active-set",
                       "print_level": 0}

    #: options with a fixed set of values
    option_choices = {"hessian": ("exact", "bfgs"), "convexify": ("auto", "delta"),
                      "globalization": ("merit", "filter"), "bounds": ("active-set", "barrier")}

    def __init__(self, **options: Any):
        super().__init__(**options)
        from ocp.errors import MethodOptionError

        for key, allowed in self.option_choices.items():
            if self.options[key] not in allowed:
                raise MethodOptionError(
                    f"solver 'sqp': option {key}={self.options[key]!r} is not one of "
                    f"{', '.join(repr(a) for a in allowed)}")
        if self.options["bounds"] == "barrier":
            try:
                import pypardiso

                pypardiso.PyPardisoSolver(mtype=-2)      # loads MKL's mkl_rt
            except Exception as exc:  # noqa: BLE001 (ImportError, or MKL not found)
                raise MethodOptionError(
                    "solver 'sqp': bounds='barrier' solves its KKT systems with PARDISO, which is not "
                    f"available here ({type(exc).__name__}: {exc}); install it with "
                    "pip install 'ocpkit[barrier]' (pypardiso and MKL), or use bounds='active-set'") from exc

    # ------------------------------------------------------------------------------------
    def solve(self, nlp: NLP, progress: ProgressCallback | None = None) -> NLPResult:
        t_start = time.perf_counter()
        try:
            with _single_threaded_blas():
                if self.options["bounds"] == "barrier":
                    from .barrier import solve_barrier

                    return solve_barrier(self, nlp, progress, t_start)
                return self._solve(nlp, progress, t_start)
        except KeyboardInterrupt:
            x = getattr(self, "_last_x", np.asarray(nlp.x0, float))
            return self._result(nlp, x, None, None, "interrupted", "interrupted by the user",
                                "interrupted", getattr(self, "_k", 0), t_start, [])

    def _result(self, nlp, x, lam_g, lam_x, status, message, native, it, t_start, log, stats=None):
        sg = getattr(getattr(self, "_ev", None), "sg", None)
        if lam_g is not None and sg is not None:
            lam_g = lam_g * sg               # multipliers of the NLP's (unscaled) rows
        try:
            f, g = self._ev.fg_raw(x)
        except Exception:  # noqa: BLE001
            f, g = math.nan, np.full(nlp.m, math.nan)
        return NLPResult(x=np.asarray(x, float), f=float(f), g=np.asarray(g, float), status=status,
                         message=message, native_status=native, lam_g=lam_g, lam_x=lam_x,
                         iterations=int(it), solve_time=time.perf_counter() - t_start,
                         backend=self.name, log="\n".join(log), stats=dict(stats or {}))

    def _solve(self, nlp: NLP, progress, t_start) -> NLPResult:
        o = self.options
        tol, acc_tol = float(o["tol"]), float(o["acceptable_tol"])
        n, m = nlp.n, nlp.m
        lbx, ubx = np.asarray(nlp.lbx, float), np.asarray(nlp.ubx, float)
        lbg, ubg = np.asarray(nlp.lbg, float), np.asarray(nlp.ubg, float)
        ev = self._ev = _Evaluator(nlp, bool(o["expand"]))
        bar = getattr(self, "_barrier", None)
        if bar is not None:
            ev = self._ev = bar.wrap(ev)
        log: list[str] = []
        deadline = None if o["max_wall_time"] is None else t_start + float(o["max_wall_time"])
        x = np.clip(np.asarray(nlp.x0, float), lbx, ubx)
        self._last_x = x
        lam_g = np.zeros(m) if nlp.lam_g0 is None else np.asarray(nlp.lam_g0, float).copy()
        lam_x = np.zeros(n) if nlp.lam_x0 is None else np.asarray(nlp.lam_x0, float).copy()
        eq_g = lbg == ubg
        fixed_x = lbx == ubx

        f, g = ev.fg(x)
        if not (math.isfinite(f) and np.all(np.isfinite(g))):
            return self._result(nlp, x, None, None, "numerical_error",
                                "f or g is NaN/inf at the initial point", "nan_at_start", 0, t_start, log)
        grad, J = ev.derivatives(x)
        if not (np.all(np.isfinite(grad)) and np.all(np.isfinite(J.data))):
            return self._result(nlp, x, None, None, "numerical_error",
                                "a derivative is NaN/inf at the initial point", "nan_at_start", 0, t_start, log)
        # gradient-based row scaling (as IPOPT's gradient-based nlp scaling, threshold 1000
        # instead of its 100): a row whose
        # Jacobian at the start has max|entry| > scale_max_gradient is multiplied by
        # scale_max_gradient / max|entry|.  Without it one badly scaled row dominates the l1
        # merit (orbit-raising: the terminal row has g_scale 1e-6 because the guess satisfies
        # it exactly, and a step of 3.5e-4 made its violation 3.8e-3 -> alpha = 1/64 forever).
        gmax = float(o["scale_max_gradient"] or 0.0)
        if gmax > 0 and m > 0:
            Ja = abs(J).tocsr()
            rmax = np.asarray(Ja.max(axis=1).todense()).ravel()
            sg = np.where(rmax > gmax, gmax / np.maximum(rmax, 1e-300), 1.0)
            sg = np.maximum(sg, 1e-8)
            if getattr(self, "_sg_fixed", None) is not None:
                sg = self._sg_fixed          # barrier stages: the first stage's row scaling
            if np.any(sg < 1.0):
                ev.sg = sg
                lbg, ubg = lbg * sg, ubg * sg
                g = g * sg
                J = J.copy()
                J.data = J.data * sg[J.indices]
                lam_g = lam_g / sg

        # ---- fixed patterns -----------------------------------------------------------
        jr, jc = ev.j_rows, ev.j_cols
        hr, hc = ev.h_rows, ev.h_cols
        use_al = o["convexify"] == "auto" and m > 0
        pr, pc = [hr[hr <= hc]], [hc[hr <= hc]]
        pr.append(np.arange(n)); pc.append(np.arange(n))
        if o["hessian"] == "bfgs":
            iu = np.triu_indices(n)
            pr.append(iu[0]); pc.append(iu[1])
            use_al = False
        if use_al:
            Jones = sp.csc_matrix((np.ones(len(jr)), (jr, jc)), shape=(m, n))
            JTJ = (Jones.T @ Jones).tocoo()
            keep = JTJ.row <= JTJ.col
            if keep.sum() > 50 * max(1, len(hr) + len(jr) + n):
                use_al = False           # too dense: delta * I only
            else:
                pr.append(JTJ.row[keep]); pc.append(JTJ.col[keep])
        P_pat = Pattern(np.concatenate(pr), np.concatenate(pc), (n, n))
        A_pat = Pattern(np.concatenate([jr, m + np.arange(n)]), np.concatenate([jc, np.arange(n)]),
                        (m + n, n))
        h_up = hr <= hc
        h_pos = P_pat.positions(hr[h_up], hc[h_up])
        diag_pos = P_pat.positions(np.arange(n), np.arange(n))
        j_pos = A_pat.positions(jr, jc)
        i_pos = A_pat.positions(m + np.arange(n), np.arange(n))
        qp_eps = 1e-4
        settings = {"verbose": False, "polishing": bool(o["polish"]), "warm_starting": True,
                    "eps_abs": qp_eps, "eps_rel": qp_eps, "max_iter": int(o["qp_max_iter"]),
                    "adaptive_rho": True, "polish_refine_iter": 10, "eps_prim_inf": 1e-7,
                    "eps_dual_inf": 1e-7}
        qp = OsqpSubproblem(P_pat, A_pat, settings)
        qp.deadline = deadline

        delta_big = math.inf            # set per iteration: 0.11 max|H|

        def bounded(step):
            """An exact step that needs ``delta > delta_big`` is no Newton step (far from a local
            minimiser, strongly indefinite reduced Hessian, a short gradient-like step): none."""
            return None if step is None or step[3] > delta_big else step

        inertia = "pardiso" if bar is not None else "finsler"

        def ass(*a, **k):
            return bounded(active_set_step(*a, deadline=deadline, inertia=inertia, **k))
        elastic: OsqpSubproblem | None = None
        normal: NormalStep | None = None      # least-squares normal step (restoration)
        pas_failures = 0                      # consecutive failures of the primal active-set step
        restoring = False

        def A_values(Jm):
            Ax = np.zeros(A_pat.nnz)
            Ax[j_pos] = _csc_values_in_order(Jm, jr, jc)
            Ax[i_pos] = 1.0
            return Ax

        def violation1(gv):
            return float(np.sum(np.maximum(0.0, np.maximum(lbg - gv, gv - ubg))))

        def cannot_reduce(v_now, v_lin):
            """At an infeasible point (never at a feasible one: there d = 0 is feasible for the QP,
            so an "infeasible" QP verdict is OSQP's inaccurate detection), the linearised
            constraints cannot reduce the l1 violation: a stationary point of the infeasibility."""
            return v_now > tol and prim > max(tol, 1e-6) and v_now - v_lin <= 1e-7 * max(1.0, v_now)

        def kkt(x, grad, J, g, lam_g, lam_x):
            r = grad + J.T @ lam_g + lam_x
            s_max = 100.0
            s_d = max(s_max, (np.abs(lam_g).sum() + np.abs(lam_x).sum()) / max(1, n + m)) / s_max
            stat = float(np.abs(r).max(initial=0.0)) / s_d
            prim = max(float(np.max(np.maximum(0.0, np.maximum(lbx - x, x - ubx)), initial=0.0)),
                       float(np.max(np.maximum(0.0, np.maximum(lbg - g, g - ubg)), initial=0.0)))
            comp = 0.0
            for val, lam, lo, up in ((g, lam_g, lbg, ubg), (x, lam_x, lbx, ubx)):
                pos, neg = lam > 0, lam < 0
                # wrong-sign multipliers (bound on that side is infinite) count fully
                c_up = np.where(pos, lam * np.where(np.isfinite(up), np.abs(up - val), 1.0), 0.0)
                c_lo = np.where(neg, -lam * np.where(np.isfinite(lo), np.abs(val - lo), 1.0), 0.0)
                c = np.maximum(c_up, c_lo)
                if c.size:
                    comp = max(comp, float(c.max()))
            comp /= s_d
            return max(stat, prim, comp), stat, prim, comp

        Hbfgs = None
        if o["hessian"] == "bfgs":
            Hbfgs = np.eye(n)

        nu = 1.0
        filt: list[tuple[float, float]] = []   # filter entries (theta, f) with their margins
        theta0 = violation1(g)
        theta_max, theta_min = 1e4 * max(1.0, theta0), 1e-4 * max(1.0, theta0)
        lm = 0.0
        delta_last = 0.0
        rho_al = 0.0
        d_prev = np.zeros(n)
        y_prev = np.zeros(m + n)
        nan_streak = 0
        nan_iterations = 0              # iterations whose line search met NaN/inf
        total_qp_iter = 0
        act_prev = None                 # active set of the last step (for the exact step)
        ictl = InertiaControl()         # inertia correction of the exact step
        if bar is not None:
            bar.clamp(x, g)
            err, stat, prim, comp = kkt(x, grad - bar.grad(x, g, J), J, g, lam_g + bar.lam_g(), lam_x + bar.lam_x())
            err = max(err, bar.comp_error(x, g))
        else:
            err, stat, prim, comp = kkt(x, grad, J, g, lam_g, lam_x)
        status, native, message = None, None, ""
        acceptable_count = 0
        it = 0
        log.append(f"{'iter':>4} {'objective':>15} {'inf_pr':>9} {'kkt':>9} {'step':>9} "
                   f"{'alpha':>8} {'delta':>8} {'lm':>8} {'qp_it':>6} {'rho':>8}")
        if progress is not None:
            progress(0, f * nlp.f_scale, prim, {"kkt": err})
        try:
            for it in range(1, int(o["max_iter"]) + 1):
                self._k = it - 1
                if err <= tol:
                    it -= 1
                    status, native, message = "optimal", "converged", f"KKT error {err:.2e} <= tol {tol:g}"
                    break
                if deadline is not None and time.perf_counter() > deadline:
                    it -= 1
                    status, native, message = "max_time", "max_time", f"wall-time limit {o['max_wall_time']} s"
                    break
                # ---- Hessian ----------------------------------------------------------------
                if Hbfgs is None:
                    H = ev.hessian(x, lam_g)
                    if not np.all(np.isfinite(H.data)):
                        status, native = "numerical_error", "nan_hessian"
                        message = "the Hessian of the Lagrangian is NaN/inf at the current iterate"
                        it -= 1
                        break
                    hv = _csc_values_in_order(H, hr, hc)
                    Hx = P_pat.scatter(h_pos, hv[h_up])
                    Hfull = H
                else:
                    Hfull = sp.csc_matrix(Hbfgs)
                    iu = np.triu_indices(n)
                    Hx = P_pat.scatter(P_pat.positions(iu[0], iu[1]), Hbfgs[iu])
                hscale = max(1.0, float(np.abs(Hfull.data).max(initial=0.0)))

                # ---- QP data ------------------------------------------------------------------
                l_qp = np.concatenate([lbg - g, lbx - x])
                u_qp = np.concatenate([ubg - g, ubx - x])
                l_qp[:m][~np.isfinite(lbg)] = -INF
                u_qp[:m][~np.isfinite(ubg)] = INF
                l_qp[m:][~np.isfinite(lbx)] = -INF
                u_qp[m:][~np.isfinite(ubx)] = INF
                if bar is not None:
                    bar.qp_bounds(l_qp, u_qp, m)
                Ax = A_values(J)
                Aop = A_pat.matrix.copy()
                Aop.data = Ax
                v1 = violation1(g)              # the l1 violation at x (the merit's, the QPs')
                relaxed = False
                qp_iter_normal = 0
                if restoring:
                    # inconsistent linearisation (see :mod:`solvers.sqp.restoration`): the rows
                    # relaxed by the residual of the least-squares normal step
                    if normal is None:
                        normal = NormalStep(jr, jc, m, n, settings)
                        normal.qp.deadline = deadline
                    d_r = normal.solve(_csc_values_in_order(J, jr, jc), l_qp, u_qp)
                    qp_iter_normal = normal.iterations
                    total_qp_iter += qp_iter_normal
                    if d_r is not None:
                        r_star = relaxation(J @ d_r, l_qp[:m], u_qp[:m])
                        r1 = float(np.abs(r_star).sum())
                        if cannot_reduce(v1, r1):
                            status, native = "infeasible", "infeasible_stationary"
                            message = (f"locally infeasible: the linearised constraints cannot reduce the "
                                       f"violation ({v1:.3e}, l1; least-squares normal step)")
                            it -= 1
                            break
                        l_qp, u_qp = relax(l_qp, u_qp, r_star, m)
                        relaxed = True
                        if _osqp_qp._DEBUG:
                            print(f"     restoration: v1={v1:.3e} relaxed by {r1:.3e} ({qp_iter_normal} OSQP it., "
                                  f"refined {normal.refined})")
                        if r1 <= 1e-3 * v1:
                            restoring = False     # (nearly) consistent: the plain QP next iteration
                # ---- exact step on the previous active set (no QP solve when it is the QP's) ---
                # the KKT system of the active set with the exact Hessian (+ the smallest inertia-
                # correcting delta I): when the previous QP's active set still gives a primal and
                # dual feasible point of this QP, that is a local QP solution and OSQP is skipped
                exact = None
                newton = False
                qp_iter = qp_iter_normal
                delta_big = 0.11 * hscale
                if Hbfgs is None and o["newton_step"]:
                    # first iteration: from the equality rows and the bounds the multipliers mark;
                    # a step rejected for its large delta leaves the convexified QP below (the
                    # augmented-Lagrangian term on the active rows) to make more progress (cart-pole)
                    start0 = act_prev if act_prev is not None else initial_active_set(l_qp, u_qp, np.concatenate([lam_g, lam_x]))
                    exact = ass(Hfull, grad, Aop, l_qp, u_qp, start0, m, ictl, shift=lm,
                                            max_rounds=8)
                if exact is not None:
                    sol = QPSolution(exact[0], exact[1], "solved", 0, refined=True, osqp_status="skipped")
                    newton = True
                    rho_used = 0.0
                    q = grad
                else:
                    q = grad.copy()
                    Px = Hx.copy()
                    Preg = Hfull
                    delta = 0.0
                    rho_used = 0.0
                    eps_pd = 1e-10 * hscale
                    if Hbfgs is None and not is_positive_definite(Hfull + eps_pd * sp.identity(n, format="csc")):
                        added = False
                        if use_al:
                            # augmented-Lagrangian term rho/2 |J_A d - b_A|^2 (see _al_rows)
                            wg, wx, tgt_g, tgt_x = _al_rows(x, g, y_prev, lbx, ubx, lbg, ubg, fixed_x, eq_g, m)
                            JW = sp.diags(np.sqrt(wg)) @ J
                            B = (JW.T @ JW).tocsc() + sp.diags(wx)
                            rho = max(rho_al / 10.0, hscale) if rho_al > 0 else hscale
                            tiny = 1e-9 * hscale * sp.identity(n, format="csc")
                            rho, added = _al_penalty(Hfull, B, tiny, rho, eps_pd, n, deadline)
                            if not added:
                                # negative curvature inside the null space: keep a moderate AL term
                                # (it removes the curvature across the constraints) and add delta I
                                rho = 10.0 * hscale
                            rho_al = rho_used = rho
                            base = Hfull + rho * B + tiny
                            Mu = sp.triu(rho * B + tiny).tocoo()
                            Px = Hx + P_pat.scatter(P_pat.positions(Mu.row, Mu.col), Mu.data)
                            q = grad - rho * (J.T @ (wg * tgt_g) + wx * tgt_x)
                            Preg = base
                        else:
                            base = Hfull
                        if not added:
                            delta = max(1e-8 * hscale, delta_last / 4.0) if delta_last > 0 else 1e-4 * hscale
                            delta = _delta_search(base, delta, eps_pd, n, deadline)
                            delta_last = delta
                            Px = Px.copy()
                            Px[diag_pos] += delta
                            Preg = base + delta * sp.identity(n, format="csc")
                    else:
                        delta_last = delta_last / 4.0 if delta_last > 1e-12 else 0.0

                    def al_true_y(dd, yy):
                        """Multipliers of the QP without the augmented-Lagrangian term."""
                        if rho_used == 0.0:
                            return yy
                        yy = yy.copy()
                        rg = J @ dd - tgt_g
                        yy[:m] += rho_used * wg * rg
                        yy[m:] += rho_used * wx * (dd - tgt_x)
                        return yy

                    if lm > 0:
                        # Levenberg-Marquardt term, grown after short steps (see the line search)
                        Px = Px.copy()
                        Px[diag_pos] += lm
                        Preg = Preg + lm * sp.identity(n, format="csc")

                    # ---- QP -----------------------------------------------------------------------
                    # adaptive QP tolerance: with the exact refinement OSQP only has to find the
                    # active set, so start loose (tied to the KKT error) and tighten only when the
                    # refinement fails
                    eps_qp = float(np.clip(0.1 * err, 1e-6, qp_eps)) if o["refine"] else float(np.clip(0.01 * err, 1e-10, qp_eps))
                    qp.update(Px=Px, Ax=Ax, q=q, l=l_qp, u=u_qp)
                    sol, qp_iter_main = _solve_qp(qp, Preg, q, Aop, l_qp, u_qp, eps_qp, d_r if relaxed else d_prev,
                                                  y_prev, o["refine"], fallback=relaxed)
                    qp_iter += qp_iter_main
                    total_qp_iter += qp_iter_main
                    if not newton and o["newton_step"] and Hbfgs is None and sol.status in ("solved", "inaccurate"):
                        # OSQP (on the convexified QP) found the active set; on it, take the
                        # exact-Hessian step with the least inertia-correcting delta -> Newton's
                        # convergence despite the full-space convexification
                        start = refine.last_active if sol.refined else initial_active_set(l_qp, u_qp, sol.y)
                        exact = ass(Hfull, grad, Aop, l_qp, u_qp, start, m, ictl, shift=lm,
                                                max_rounds=25)
                        if exact is None and int(o["print_level"]) > 1:
                            print("     exact step rejected:", active_set_step.reason)
                        if (exact is None and o["primal_active_set"] and sol.refined
                                and (pas_failures < 3 or it % 10 == 0)):
                            # degenerate working sets (bang-bang): a primal active-set method from
                            # the convexified QP's exact solution keeps the working set consistent.
                            # After 3 failures in a row only every 10th iteration tries it (a
                            # failure costs up to 400 KKT solves and changes nothing: free-flying
                            # robot, where it never succeeds, runs 2x as many iterations per second)
                            exact = bounded(primal_active_set_step(Hfull, grad, Aop, l_qp, u_qp, start, sol.d, m,
                                                                   ictl, shift=lm, deadline=deadline,
                                                                   inertia=inertia))
                            pas_failures = 0 if exact is not None else pas_failures + 1
                            if int(o["print_level"]) > 1:
                                print("     primal active-set step:", f"{primal_active_set_step.iterations} iterations"
                                      if exact is not None else primal_active_set_step.reason)
                        floor = 1e-6 * hscale
                        while exact is None and floor <= 0.11 * hscale:
                            # the exact QP is too far from convex for the active-set iteration:
                            # the least delta (from 1e-6 |H| up, 10x) at which it converges
                            exact = ass(Hfull, grad, Aop, l_qp, u_qp, start, m, ictl,
                                                    shift=lm, max_rounds=6, delta_floor=floor)
                            floor *= 10.0
                        if exact is not None:
                            sol.d, sol.y, sol.refined = exact[0], exact[1], True
                            newton = True
                        elif int(o["print_level"]) > 1:
                            print("     exact step with delta floor rejected:", active_set_step.reason)
                if newton:
                    act_prev = exact[2]
                    delta = exact[3]
                    Preg = Hfull + (delta + lm) * sp.identity(n, format="csc")
                elif sol.refined:
                    act_prev = refine.last_active
                use_elastic = False
                normal_only = False
                if sol.status == "infeasible" or (sol.status in ("inaccurate", "failed") and not sol.refined):
                    use_elastic = True
                    if relaxed:
                        # the relaxed QP failed too (OSQP): the normal step alone, a pure
                        # feasibility step (the multipliers stay)
                        use_elastic = False
                        normal_only = True
                        sol = QPSolution(d_r, y_prev.copy(), "solved", 0, osqp_status=sol.osqp_status)
                        newton = False
                        rho_used = 0.0
                        Preg = sp.csc_matrix((n, n))
                    elif o["restoration"] and m > 0 and not restoring:
                        # (restoring here means the normal step itself failed: the elastic QP)
                        # the same iteration again with the relaxed rows
                        restoring = True
                        log.append(f"{it:4d} inconsistent QP ({sol.osqp_status}, {qp_iter} OSQP it.): "
                                   f"least-squares relaxation from the next iteration")
                        if int(o["print_level"]) > 0:
                            print(log[-1])
                        continue
                elif sol.status in ("unbounded", "nonconvex"):
                    status, native = "numerical_error", f"qp_{sol.status}"
                    message = f"the QP subproblem is {sol.status} (OSQP: {sol.osqp_status})"
                    break
                if use_elastic:
                    if elastic is None:
                        elastic = _Elastic(P_pat, A_pat, settings, m, n)
                        elastic.qp.deadline = deadline
                    nu_el = max(nu, 10.0)
                    best = None
                    for _ in range(4):
                        esol, s1 = elastic.solve(Px, Ax, q, l_qp, u_qp, nu_el)
                        total_qp_iter += esol.iterations
                        qp_iter += esol.iterations
                        if esol.status not in ("solved", "inaccurate"):
                            break
                        best = (esol, s1)
                        if s1 <= 1e-9 * max(1.0, v1) or nu_el >= 1e8:
                            break
                        if v1 - s1 > 0.1 * v1:
                            break
                        nu_el *= 10.0
                    if best is None:
                        status, native = "numerical_error", "qp_failed"
                        message = f"the QP subproblem failed (OSQP: {sol.osqp_status}) and so did the elastic QP"
                        break
                    esol, s1 = best
                    if cannot_reduce(v1, s1):
                        status, native = "infeasible", "infeasible_stationary"
                        message = (f"locally infeasible: the linearised constraints cannot reduce the "
                                   f"violation ({v1:.3e}, l1) even with penalty {nu_el:.1e}")
                        break
                    d, y = esol.d[:n], esol.y[:m + n].copy()
                    nu = max(nu, nu_el)
                    s_lin = s1
                else:
                    d, y = (sol.d, sol.y) if newton else (sol.d, al_true_y(sol.d, sol.y))
                if bar is not None:
                    a_max = bar.step_to_boundary(x, g, J, d)
                    d = a_max * d
                else:
                    a_max = 1.0
                    d = np.clip(x + d, lbx, ubx) - x
                if not use_elastic:
                    # the relaxed QP reduces the linearised violation only to that of its step
                    s_lin = min(violation1(g + J @ d), v1) if (relaxed or a_max < 1.0) else 0.0

                # ---- merit / line search -------------------------------------------------------
                dHd = float(d @ (Preg @ d))
                gd = float(grad @ d)
                # penalty: at least the multipliers (exactness) and Nocedal-Wright (18.36);
                # allowed to decrease (Powell's averaging) so that one early large multiplier
                # does not keep the merit function stiff for the rest of the run
                ymax = float(np.abs(y[:m]).max(initial=0.0))
                nu_req = 1.01 * ymax + 1e-8
                if v1 - s_lin > 1e-14:
                    nu_req = max(nu_req, (gd + 0.5 * max(dHd, 0.0)) / (0.9 * (v1 - s_lin)))
                if use_elastic:
                    nu_req = max(nu_req, nu)
                nu = nu_req if nu_req > nu else max(nu_req, 0.5 * (nu + nu_req))
                phi0 = f + nu * v1
                D = gd - nu * (v1 - s_lin)
                if D > 0:
                    D = -max(1e-12, 0.5 * max(dHd, 0.0))
                alpha = 1.0
                if _osqp_qp._DEBUG:
                    ft1, gt1 = ev.fg(x + d)
                    print(f"     ls: nu={nu:.2e} v1={v1:.3e} lin={violation1(g + J @ d):.3e} v1(x+d)={violation1(gt1):.3e} "
                          f"gd={gd:.2e} dHd={dHd:.2e} D={D:.2e} f={f:.6e} f(x+d)={ft1:.6e} |d|={np.abs(d).max():.2e}")
                nan_hit = False
                accepted = False
                soc_used = False
                x_new = f_new = g_new = None
                f_type_step = False

                def acceptable(ft, gt, a, mode):
                    """Acceptance of a trial point: l1 merit (Armijo) or the filter of Waechter &
                    Biegler (2006), with the switching condition for f-type steps."""
                    nonlocal f_type_step
                    if mode == "merit":
                        return ft + nu * violation1(gt) <= phi0 + 1e-4 * a * D + 1e-14 * abs(phi0)
                    th = violation1(gt)
                    if th > theta_max:
                        return False
                    for thj, fj in filt:
                        if th >= thj and ft >= fj:
                            return False
                    if gd < 0 and v1 <= theta_min and (a * -gd) ** 2.3 > v1 ** 1.1:
                        f_type_step = True
                        return ft <= f + 1e-4 * a * gd + 1e-14 * abs(f)
                    f_type_step = False
                    return th <= (1 - 1e-5) * v1 or ft <= f - 1e-5 * v1

                mode = o["globalization"]
                while True:
                    if alpha < 1e-12:
                        if mode == "filter":
                            # the filter rejects every step length: the l1 merit decides instead
                            # (this method's substitute for a feasibility restoration phase)
                            mode, alpha = "merit", 1.0
                            continue
                        break
                    check_deadline(deadline)
                    xt = x + alpha * d
                    ft, gt = ev.fg(xt)
                    if not (math.isfinite(ft) and np.all(np.isfinite(gt))):
                        nan_hit = True
                        alpha *= 0.5
                        continue
                    if acceptable(ft, gt, alpha, mode):
                        accepted, x_new, f_new, g_new = True, xt, ft, gt
                        break
                    if alpha == 1.0 and o["soc"] and not use_elastic and not normal_only and m > 0:
                        # second-order correction: same QP, constraints shifted by g(x+d) - g - J d
                        shift = gt - g - J @ d
                        l2, u2 = l_qp.copy(), u_qp.copy()
                        l2[:m] = np.where(l2[:m] > -INF, l2[:m] - shift, -INF)
                        u2[:m] = np.where(u2[:m] < INF, u2[:m] - shift, INF)
                        if newton:
                            # the same KKT system (same active set and delta), shifted right-hand side
                            ex2 = ass(Hfull, grad, Aop, l2, u2, act_prev, m, ictl,
                                                  shift=lm, max_rounds=3, fixed_delta=delta)
                            s2 = QPSolution(ex2[0], ex2[1], "solved", 0) if ex2 is not None else None
                        else:
                            qp.update(l=l2, u=u2)
                            s2 = qp.solve(x0=d, y0=y)
                            total_qp_iter += s2.iterations
                            qp_iter += s2.iterations
                        if s2 is not None and s2.status in ("solved", "inaccurate"):
                            d2, y2 = s2.d, s2.y
                            if o["refine"] and not newton:
                                dr, yr, ok = refine(Preg, q, Aop, l2, u2, d2, y2)
                                if ok:
                                    d2, y2 = dr, yr
                            d2 = np.clip(x + d2, lbx, ubx) - x
                            xs = x + d2
                            fs_, gs_ = ev.fg(xs)
                            if math.isfinite(fs_) and np.all(np.isfinite(gs_)):
                                if acceptable(fs_, gs_, 1.0, mode):
                                    accepted, x_new, f_new, g_new = True, xs, fs_, gs_
                                    # keep the multipliers of the main QP (those of the
                                    # shifted QP are a worse estimate)
                                    d, soc_used = d2, True
                                    break
                    alpha *= 0.5
                if not accepted:
                    if err <= acc_tol:
                        status, native = "acceptable", "line_search_stalled"
                        message = f"no further progress; KKT error {err:.2e} <= acceptable_tol {acc_tol:g}"
                    elif nan_hit:
                        status, native = "numerical_error", "nan_in_line_search"
                        message = "the line search met NaN/inf in f or g at every trial point"
                    else:
                        status, native = "numerical_error", "line_search_failed"
                        message = f"the line search failed (KKT error {err:.2e})"
                    it -= 1
                    break
                if mode == "filter" and not f_type_step:
                    filt.append(((1 - 1e-5) * v1, f - 1e-5 * v1))
                nan_streak = nan_streak + 1 if nan_hit else 0
                nan_iterations += int(nan_hit)
                step_alpha = 1.0 if soc_used else alpha
                lm_used = lm
                # Levenberg-Marquardt parameter as a trust-region surrogate: grow it after a
                # short step, shrink it after a full step the merit accepted without correction
                if bar is not None:
                    pass                  # no Levenberg-Marquardt term with the barrier (hscale is Sigma's)
                elif step_alpha < 0.5:
                    lm = min(max(1e-4 * hscale, 4.0 * lm), 1e8 * hscale)
                elif step_alpha == 1.0:
                    lm = lm / 4.0 if lm > 1e-9 * hscale else 0.0
                s_vec = x_new - x
                x_old, grad_old, J_old = x, grad, J
                if bar is not None:
                    bar.accept(x, g, J, x_new, g_new)
                x, f, g = x_new, f_new, g_new
                self._last_x = x
                # the QP multipliers are the estimate at the new point whatever the step length
                # (damping them with alpha keeps stale multipliers in the Hessian after short steps)
                if bar is not None and a_max < 1.0:
                    # a step cut to the boundary: the multipliers move as far (IPOPT's alpha_y)
                    ab = a_max * step_alpha
                    y = np.concatenate([lam_g + ab * (y[:m] - lam_g), lam_x + ab * (y[m:] - lam_x)])
                lam_g, lam_x = y[:m].copy(), y[m:].copy()
                d_prev, y_prev = d.copy(), y.copy()
                grad, J = ev.derivatives(x)
                if not (np.all(np.isfinite(grad)) and np.all(np.isfinite(J.data))):
                    status, native = "numerical_error", "nan_derivative"
                    message = "a derivative (gradient or Jacobian) is NaN/inf at the accepted iterate"
                    break
                if Hbfgs is not None:
                    Hbfgs = _damped_bfgs(Hbfgs, s_vec, (grad + J.T @ lam_g) - (grad_old + J_old.T @ lam_g))
                if bar is not None:
                    err, stat, prim, comp = kkt(x, grad - bar.grad(x, g, J), J, g, lam_g + bar.lam_g(), lam_x + bar.lam_x())
                    err = max(err, bar.comp_error(x, g))
                else:
                    err, stat, prim, comp = kkt(x, grad, J, g, lam_g, lam_x)
                step = float(np.abs(s_vec).max(initial=0.0))
                log.append(f"{it:4d} {f * nlp.f_scale:15.8e} {prim:9.2e} {err:9.2e} {step:9.2e} "
                           f"{step_alpha:8.2e} {delta:8.1e} {lm_used:8.1e} {qp_iter:6d} {rho_used:8.1e} {'r' if sol.refined else '-'}{'N' if newton else ''}{' soc' if soc_used else ''}"
                           f"{' el' if use_elastic else ''}{' ns' if normal_only else ' rl' if relaxed else ''}{' nan' if nan_hit else ''}")
                if int(o["print_level"]) > 0:
                    print(log[-1])
                if progress is not None:
                    progress(it, f * nlp.f_scale, prim, {"step": step, "alpha": step_alpha, "qp_iterations": qp_iter,
                                                          "kkt": err, "delta": delta})
                if nan_streak >= int(o["nan_limit"]):
                    status, native = "numerical_error", "nan_streak"
                    message = (f"the line search met NaN/inf of f or g in {nan_streak} consecutive iterations; "
                               "the iterates are pushed out of the functions' domain")
                    break
                if err <= acc_tol:
                    acceptable_count += 1
                else:
                    acceptable_count = 0
            else:
                if err <= tol:
                    status, native, message = "optimal", "converged", f"KKT error {err:.2e} <= tol {tol:g}"
                else:
                    status, native = "max_iterations", "max_iter"
                    message = f"iteration limit {o['max_iter']} reached (KKT error {err:.2e})"
                    if nan_iterations:
                        message += (f"; the line search met NaN/inf of f or g in {nan_iterations} iterations "
                                    "(the iterates press against the functions' domain)")
                    it = int(o["max_iter"])
        except DeadlineReached:
            # the limit passed inside an iteration: the last accepted iterate is returned
            it -= 1
            status, native = "max_time", "max_time"
            message = f"wall-time limit {o['max_wall_time']} s (inside iteration {it + 1})"
        if status is None:
            status, native, message = "error", "unknown", "the SQP loop ended without a status"
        stats = {"kkt_error": float(err), "stationarity": float(stat), "primal_infeasibility": float(prim),
                 "complementarity": float(comp), "qp_iterations": int(total_qp_iter), "penalty": float(nu)}
        log.append(f"status {status}: {message}")
        return self._result(nlp, x, lam_g, lam_x, status, message, native, it, t_start, log, stats)


def _damped_bfgs(B: np.ndarray, s: np.ndarray, yv: np.ndarray) -> np.ndarray:
    """Powell-damped BFGS update of ``B`` (stays positive definite)."""
    Bs = B @ s
    sBs = float(s @ Bs)
    if sBs <= 1e-16:
        return B
    sy = float(s @ yv)
    theta = 1.0 if sy >= 0.2 * sBs else 0.8 * sBs / (sBs - sy)
    r = theta * yv + (1 - theta) * Bs
    return B - np.outer(Bs, Bs) / sBs + np.outer(r, r) / float(s @ r)


# ---- pieces of Sqp._solve ----------------------------------------------------------------------
def _al_rows(x, g, y_prev, lbx, ubx, lbg, ubg, fixed_x, eq_g, m):
    """Weights (0/1) and targets ``(wg, wx, tgt_g, tgt_x)`` of the augmented-Lagrangian term.

    The rows are the equality rows, and the rows/bounds active in the previous QP (multipliers
    ``y_prev``) that the iterate sits on: on ``{J_A d = b_A}`` the term
    ``rho/2 |J_A d - b_A|^2`` vanishes, so the QP solution is the Newton step; for a bound the
    iterate sits on (``b = 0``) that stops being active the term is a proximal term
    ``rho/2 d_i^2``.
    """
    yg, yx = y_prev[:m], y_prev[m:]
    on_lo_g = np.isfinite(lbg) & (np.abs(g - lbg) <= 1e-9 * (1 + np.abs(lbg)))
    on_up_g = np.isfinite(ubg) & (np.abs(g - ubg) <= 1e-9 * (1 + np.abs(ubg)))
    act_lo_g = (yg < 0) & on_lo_g
    act_up_g = (yg > 0) & on_up_g
    act_lo_x = (yx < 0) & np.isfinite(lbx) & (x == lbx)
    act_up_x = (yx > 0) & np.isfinite(ubx) & (x == ubx)
    wg = (eq_g | act_lo_g | act_up_g).astype(float)
    wx = (fixed_x | act_lo_x | act_up_x).astype(float)
    tgt_g = np.where(eq_g | act_lo_g, lbg - g, np.where(act_up_g, ubg - g, 0.0))
    tgt_x = np.where(fixed_x | act_lo_x, lbx - x, np.where(act_up_x, ubx - x, 0.0))
    tgt_g = np.where(np.isfinite(tgt_g), tgt_g, 0.0)
    tgt_x = np.where(np.isfinite(tgt_x), tgt_x, 0.0)
    return wg, wx, tgt_g, tgt_x


def _al_penalty(Hfull, B, tiny, rho, eps_pd, n, deadline):
    """``(rho, True)`` for the first of ``rho, 10 rho, 100 rho, 1000 rho`` at which
    ``Hfull + rho B + tiny + eps_pd I`` is positive definite, else ``(10000 rho, False)``; raises
    :class:`~solvers.sqp.osqp_qp.DeadlineReached` when ``deadline`` passes."""
    added = False
    for _ in range(4):
        check_deadline(deadline)
        M = Hfull + rho * B + tiny
        if is_positive_definite(M + eps_pd * sp.identity(n, format="csc")):
            added = True
            break
        rho *= 10.0
    return rho, added


def _delta_search(base, delta, eps_pd, n, deadline):
    """The first of ``delta, 8 delta, 64 delta, ...`` at which ``base + (delta + eps_pd) I``
    is positive definite, or the first value above 1e20 (returned untested); raises
    :class:`~solvers.sqp.osqp_qp.DeadlineReached` when ``deadline`` passes."""
    while not is_positive_definite(base + (delta + eps_pd) * sp.identity(n, format="csc")):
        delta *= 8.0
        check_deadline(deadline)
        if delta > 1e20:
            break
    return delta


def _solve_qp(qp, Preg, q, Aop, l_qp, u_qp, eps_qp, x_ws, y_ws, use_refine, fallback=False):
    """Solve the QP (data already in ``qp``) by OSQP at tolerance ``eps_qp``, warm-started from
    ``(x_ws, y_ws)``, and refine the solution exactly (:func:`refine`, ``P = Preg``); while the
    refinement fails, tighten the tolerance 1000x (down to 1e-10) and solve again from the last
    solution; with ``fallback`` (the caller has another step: the relaxed QP's normal step) not
    after OSQP reached its iteration limit.  Returns ``(solution, OSQP iterations)``."""
    qp_iter = 0
    while True:
        qp.set_tolerance(eps_qp)
        sol = qp.solve(x0=x_ws, y0=y_ws)
        qp_iter += sol.iterations
        if sol.status in ("solved", "inaccurate") and use_refine:
            d_r, y_r, ok = refine(Preg, q, Aop, l_qp, u_qp, sol.d, sol.y)
            if ok:
                sol.d, sol.y, sol.refined = d_r, y_r, True
        if sol.refined or not use_refine or eps_qp <= 1e-10 or sol.status not in ("solved", "inaccurate"):
            break
        if fallback and "maximum iterations" in sol.osqp_status:
            break          # ADMM is not converging on this QP, and the caller has another step
        eps_qp = max(1e-10, eps_qp * 1e-3)
        x_ws, y_ws = sol.d, sol.y
    return sol, qp_iter
