"""The active-set phase of the SQP method: QP steps by working-set rounds, OSQP when they do
not settle, the filter (or l1 merit) line search.

One iteration at ``(x, lam_g, lam_x)``:

1. The QP step by working-set rounds on the fixed-pattern KKT matrix
   (:mod:`solvers.sqp.working_set`), from the working set of the last step (a warm start: the
   one the start multipliers mark).  Each round is one numeric MUMPS factorisation whose inertia
   decides the regularisation ``delta I``.
2. When the rounds do not settle, OSQP (set up once, warm-started, at most ``qp_max_iter``
   iterations at a loose tolerance; :mod:`solvers.sqp.osqp_qp`) proposes the active set, and the
   working-set rounds finish it; when that fails too, OSQP's own step is taken.  A
   Levenberg-Marquardt term (``lm_init``, shrunk by ``lm_decrease`` after full steps, grown
   after short ones) keeps the next QPs well posed.
3. An inconsistent QP (its rows cannot all hold) is relaxed by the residual of the
   least-squares step (:mod:`solvers.sqp.restoration`); a linearisation that cannot reduce the
   violation ends the solve as locally ``infeasible``.
4. The line search (:mod:`solvers.sqp.linesearch`), with a second-order correction from the
   same factorisation.
"""

from __future__ import annotations

import os

import numpy as np

from .context import Context, Point, Stop
from .linesearch import LineSearch, l1_violation
from .osqp_qp import OsqpStep
from .restoration import least_squares_step, relaxed_targets
from .working_set import QPData, Step, WorkingSet, initial_working_set

_DEBUG = bool(os.environ.get("SQP_DEBUG"))

HEADER = (f"{'iter':>4} {'objective':>15} {'inf_pr':>9} {'kkt':>9} {'step':>9} "
          f"{'alpha':>8} {'delta':>8} {'lm':>8} {'ws':>4} {'qp_it':>6}")


def osqp_working_set(Jd: np.ndarray, d: np.ndarray, y: np.ndarray, qp: QPData, m: int,
                     rel: float = 1e-6, tol: float = 1e-3) -> WorkingSet:
    """The working set OSQP's solution marks: a row or bound on its side (to ``tol`` of the
    bound's magnitude, OSQP's accuracy) with a multiplier of that sign above ``rel`` times the
    largest."""
    thr = rel * max(1.0, float(np.abs(y).max(initial=0.0)))

    def sides(v, lo, up, yy):
        lo0, up0 = np.where(np.isfinite(lo), lo, 0.0), np.where(np.isfinite(up), up, 0.0)
        near_up = np.isfinite(up) & (v >= up0 - tol * (1 + np.abs(up0)))
        near_lo = np.isfinite(lo) & (v <= lo0 + tol * (1 + np.abs(lo0)))
        return np.where((yy > thr) & near_up, 1, np.where((yy < -thr) & near_lo, -1, 0)).astype(np.int8)

    return WorkingSet(sides(Jd, qp.lo_g, qp.up_g, y[:m]), sides(d, qp.lo_x, qp.up_x, y[m:]))


class ActiveSetPhase:
    """The SQP iterations of the active-set phase (see the module docstring)."""

    def __init__(self, ctx: Context, theta0: float):
        self.ctx = ctx
        o = ctx.o
        self.ls = LineSearch(o["globalization"], theta0)
        self.lm = 0.0
        self.osqp_prev = (None, None)
        self.nan_streak = 0
        self.nan_iterations = 0
        self.rounds = 0
        self.restoring = False

    def qp_data(self, p: Point, lo_g=None, up_g=None) -> QPData:
        c = self.ctx
        return QPData(p.hv, p.jv, p.grad, c.lbg - p.g if lo_g is None else lo_g,
                      c.ubg - p.g if up_g is None else up_g, c.lbx - p.x, c.ubx - p.x, c.eq_g, c.fixed_x)

    # -- the QP step ---------------------------------------------------------------------
    def qp_step(self, p: Point, ws: WorkingSet, allow_osqp: bool = True):
        """``(step, flag, qp_iterations, qp)``: the working-set step; when its rounds do not
        settle and the QP is inconsistent, the step of the QP relaxed by the least-squares step
        (flag ``"r"``); otherwise OSQP's active set finished by the working-set rounds (``"o"``)
        or OSQP's own step (``"O"``).  None when nothing solved the QP (only without OSQP)."""
        ctx = self.ctx
        o = ctx.o
        rounds = int(o["qp_rounds"])
        qp = self.qp_data(p)
        flag = ""
        if self.restoring:
            qp = self._relaxed_qp(p, qp)
            flag = "r"
        step = ctx.wss.solve(qp, ws, max_rounds=rounds, deadline=ctx.deadline, shift=self.lm)
        if step is not None and step.converged:
            return step, flag, 0, qp
        if not self.restoring:
            # the rounds did not settle: an inconsistent QP (no point satisfies its rows and
            # bounds) is relaxed by the least-squares step's residual
            relaxed = self._relaxed_qp(p, qp)
            if self.restoring:
                qp, flag = relaxed, "r"
                step = ctx.wss.solve(qp, ws, max_rounds=rounds, deadline=ctx.deadline, shift=self.lm)
                if step is not None and step.converged:
                    return step, flag, 0, qp
        if not allow_osqp:
            return None, flag, 0, qp
        if ctx.osqp is None:
            ev = ctx.ev
            ctx.osqp = ctx.built["osqp"] = OsqpStep(ctx.n, ctx.m, ev.h_rows, ev.h_cols, ev.j_rows, ev.j_cols,
                                                    int(o["qp_max_iter"]))
        osqp = ctx.osqp
        d_ws = self.osqp_prev[0] if step is None else step.d
        y_ws = self.osqp_prev[1] if step is None else np.concatenate([step.y, step.z])
        do, yo, status = osqp.solve(p.hv, p.jv, p.grad, qp.lo_g, qp.up_g, qp.lo_x, qp.up_x, d_ws, y_ws,
                                    ctx.deadline, self.lm)
        qp_it = osqp.last_iterations
        if status != "solved":
            if step is None:
                raise Stop("numerical_error", "qp_failed",
                           f"neither the working-set step nor OSQP solved the QP (OSQP: {status})")
            return step, flag + "u", qp_it, qp
        self.osqp_prev = (do, yo)
        ws_o = osqp_working_set(ctx.kkt.jac_times(p.jv, do), do, yo, qp, ctx.m)
        if _DEBUG:
            print(f"    OSQP: {qp_it} it, delta_p={osqp.delta_p:.1e}, working set rows={int((ws_o.side_g != 0).sum())} "
                  f"bounds={int((ws_o.side_x != 0).sum())}")
        step2 = ctx.wss.solve(qp, ws_o, max_rounds=rounds, deadline=ctx.deadline, shift=self.lm)
        if step2 is not None and step2.converged:
            return step2, flag + "o", qp_it, qp
        return Step(np.clip(do, qp.lo_x, qp.up_x), yo[:ctx.m], yo[ctx.m:], ws_o, False, 0, osqp.delta_p), flag + "O", qp_it, qp

    def _relaxed_qp(self, p: Point, qp: QPData) -> QPData:
        """The QP with its rows relaxed by the residual of the least-squares step; sets
        :attr:`restoring` while the residual is significant, and ends the solve as
        ``infeasible`` when the least-squares step cannot reduce the violation."""
        ctx = self.ctx
        d_ls, ok = least_squares_step(ctx.kkt, qp, ctx.deadline)
        Jd = ctx.kkt.jac_times(p.jv, d_ls)
        v_now = l1_violation(p.g, ctx.lbg, ctx.ubg)
        v_lin = l1_violation(p.g + Jd, ctx.lbg, ctx.ubg)
        lo_g, up_g, r1 = relaxed_targets(Jd, qp.lo_g, qp.up_g, qp.eq_g)
        tol = float(ctx.o["tol"])
        if not ok or r1 <= 1e-8 * max(1.0, v_now):
            # consistent (to rounding), or no least-squares step: the QP as it is
            self.restoring = False
            return qp
        prim = float(np.max(np.maximum(0.0, np.maximum(ctx.lbg - p.g, p.g - ctx.ubg)), initial=0.0))
        if prim > max(1e3 * tol, 1e-6) and v_now - v_lin <= 1e-7 * v_now:
            raise Stop("infeasible", "infeasible_stationary",
                       f"locally infeasible: the linearised constraints cannot reduce the violation "
                       f"({v_now:.3e}, l1; least-squares step)")
        self.restoring = r1 > 1e-3 * v_now
        return self.qp_data(p, lo_g, up_g)

    # -- one iteration -------------------------------------------------------------------
    def iteration(self, p: Point, ws: WorkingSet, allow_osqp: bool = True, require_full: bool = False):
        """``(new point, working set, log fields)``, or None when the line search found no
        acceptable point (or, with ``require_full``, the QP needed OSQP or the step was cut)."""
        ctx = self.ctx
        o = ctx.o
        if not np.all(np.isfinite(p.hv)):
            raise Stop("numerical_error", "nan_hessian", "the Hessian of the Lagrangian is NaN/inf at the current iterate")
        step, flag, qp_it, qp = self.qp_step(p, ws, allow_osqp)
        if step is None:
            return None
        self.rounds += step.rounds
        kkt = ctx.kkt
        d, y, z = step.d, step.y, step.z
        gd = float(p.grad @ d)
        dHd = float(d @ kkt.hess_times(p.hv, d))
        Jd = kkt.jac_times(p.jv, d)
        lin_theta = l1_violation(p.g + Jd, ctx.lbg, ctx.ubg)
        y_max = float(np.abs(y).max(initial=0.0))
        theta = ctx.theta(p.g)
        restoration = "r" in flag
        use_soc = o["soc"] and ctx.m > 0 and "O" not in flag and not restoration

        def evaluate(xt):
            r = ctx.fg(xt)
            return None if r is None else (r[0], r[1], ctx.theta(r[1]))

        def soc(gt):
            d2, _, _ = ctx.wss.resolve(gt - p.g - Jd)
            return ctx.clip(p.x + d2)

        trial = self.ls.search(p.x, d, p.f, theta, gd, dHd, lin_theta, y_max, evaluate,
                               soc if use_soc else None, ctx.clip, reduce_theta=restoration)
        if trial is None or (require_full and trial.alpha < 1.0):
            return None
        lm_used = self.lm
        if "o" in flag.lower():
            self.lm = max(4.0 * self.lm, float(o["lm_init"]))
        elif trial.alpha < 0.5:
            self.lm = 4.0 * self.lm if self.lm > 0 else 0.0
        elif trial.alpha == 1.0:
            self.lm = self.lm * float(o["lm_decrease"]) if self.lm > 1e-8 else 0.0
        self.nan_streak = self.nan_streak + 1 if self.ls.nan_hit else 0
        self.nan_iterations += int(self.ls.nan_hit)
        new = ctx.point(trial.x, y, z)
        step_norm = float(np.abs(trial.x - p.x).max(initial=0.0))
        fields = (step_norm, trial.alpha, kkt.delta, lm_used, step.rounds, qp_it,
                  flag + (" soc" if trial.soc else "") + (" nan" if self.ls.nan_hit else ""))
        return new, step.ws, fields

    # -- the loop ------------------------------------------------------------------------
    def run(self, p: Point, ws: WorkingSet | None):
        """Iterate to ``tol`` (or a failure); returns ``(status, native, message)``."""
        ctx = self.ctx
        o = ctx.o
        tol, acc_tol = float(o["tol"]), float(o["acceptable_tol"])
        max_iter = int(o["max_iter"])
        if ws is None:
            ws = initial_working_set(self.qp_data(p), p.lam_g, p.lam_x)
        err, stat, prim, comp = ctx.kkt_error(p)
        self.last = (err, stat, prim, comp)
        while True:
            if err <= tol:
                return "optimal", "converged", f"KKT error {err:.2e} <= tol {tol:g}"
            if ctx.it >= max_iter:
                return "max_iterations", "max_iter", self._limit_message(err)
            if ctx.out_of_time():
                return "max_time", "max_time", f"wall-time limit {o['max_wall_time']} s"
            out = self.iteration(p, ws)
            if out is None:
                if err <= acc_tol:
                    return ("acceptable", "line_search_stalled",
                            f"no further progress; KKT error {err:.2e} <= acceptable_tol {acc_tol:g}")
                if self.ls.nan_hit:
                    return "numerical_error", "nan_in_line_search", "the line search met NaN/inf in f or g at every trial point"
                return "numerical_error", "line_search_failed", f"the line search failed (KKT error {err:.2e})"
            p, ws, fields = out
            err, stat, prim, comp = ctx.kkt_error(p)
            self.last = (err, stat, prim, comp)
            self.report(p, err, prim, fields)
            if self.nan_streak >= int(o["nan_limit"]):
                return ("numerical_error", "nan_streak",
                        f"the line search met NaN/inf of f or g in {self.nan_streak} consecutive iterations; "
                        "the iterates are pushed out of the functions' domain")

    def report(self, p: Point, err: float, prim: float, fields) -> None:
        step_norm, alpha, delta, lm, rounds, qp_it, flag = fields
        self.ctx.accepted(p, f"{p.f * self.ctx.nlp.f_scale:15.8e} {prim:9.2e} {err:9.2e} {step_norm:9.2e} "
                             f"{alpha:8.2e} {delta:8.1e} {lm:8.1e} {rounds:4d} {qp_it:6d} {flag}",
                          prim, {"step": step_norm, "alpha": alpha, "qp_iterations": qp_it, "kkt": err, "delta": delta})

    def _limit_message(self, err: float) -> str:
        msg = f"iteration limit {self.ctx.o['max_iter']} reached (KKT error {err:.2e})"
        if self.nan_iterations:
            msg += (f"; the line search met NaN/inf of f or g in {self.nan_iterations} iterations "
                    "(the iterates press against the functions' domain)")
        return msg
