"""Barrier mode of the SQP method (option ``bounds="barrier"``).

The variable bounds and the inequality rows of ``g`` get a primal-dual logarithmic barrier
(IPOPT's treatment, Waechter & Biegler 2006: ``Sigma = z / s``, the barrier gradient
``mu / s``, the dual step and the safeguard ``kappa_sigma``, bounds relaxed by
``1e-8 max(1, |bound|)``), so the QP subproblems keep only equality rows and the
combinatorics of the active set disappear; the step is cut by the fraction-to-the-boundary rule.
The KKT systems are solved with PARDISO (pivoted LDL^T, its inertia read directly;
:func:`solvers.sqp.kkt.pardiso_inertia`).  :func:`solve_barrier` runs one SQP per barrier
parameter ``mu`` (monotone: 0.1, then 0.2 mu down to tol / 1000), each to ``max(tol, 10 mu)``,
with the filter line search.

Rows the start point violates (or puts on their bound) and variables that start exactly on a
bound keep those bounds in the QP (active set), since the barrier needs ``s > 0``.

Measured on free-flying-robot (n = 4606), where the active-set mode does not finish:
docs/backends.md.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import scipy.sparse as sp

from ocp.nlp import NLP, NLPResult, ProgressCallback

class Barrier:
    """Primal-dual log barrier on the variable bounds and the inequality rows of g
    (IPOPT's treatment, Waechter & Biegler 2006, rows without slack variables)."""

    def __init__(self, lbx, ubx, lbg, ubg, mu, x, g, z=None, tau=0.99, kappa_sigma=1e10):
        fixed = lbx == ubx
        # a variable that starts on a bound (a boundary condition on the bound: x(0) = -10 = lower
        # bound) keeps that bound in the QP: in the barrier its multiplier would grow as mu / s
        at_l = x - lbx <= 1e-10 * (1 + np.abs(lbx))
        at_u = ubx - x <= 1e-10 * (1 + np.abs(ubx))
        self.L = np.flatnonzero(np.isfinite(lbx) & ~fixed & ~at_l)
        self.U = np.flatnonzero(np.isfinite(ubx) & ~fixed & ~at_u)
        ineq = lbg < ubg
        # rows violated or on their bound at the start stay in the QP (the barrier needs s > 0)
        self.GL = np.flatnonzero(np.isfinite(lbg) & ineq & (g - lbg > 1e-10 * (1 + np.abs(lbg))))
        self.GU = np.flatnonzero(np.isfinite(ubg) & ineq & (ubg - g > 1e-10 * (1 + np.abs(ubg))))
        # IPOPT's bound_relax_factor: the barrier's bounds are moved out by 1e-8 max(1, |bound|)
        rf = 1e-8
        with np.errstate(invalid="ignore"):
            lbx = np.where(np.isfinite(lbx) & ~fixed, lbx - rf * np.maximum(1, np.abs(lbx)), lbx)
            ubx = np.where(np.isfinite(ubx) & ~fixed, ubx + rf * np.maximum(1, np.abs(ubx)), ubx)
            lbg = np.where(np.isfinite(lbg) & ineq, lbg - rf * np.maximum(1, np.abs(lbg)), lbg)
            ubg = np.where(np.isfinite(ubg) & ineq, ubg + rf * np.maximum(1, np.abs(ubg)), ubg)
        self.lbx, self.ubx, self.lbg0, self.ubg0 = lbx, ubx, lbg, ubg
        self.mu, self.tau, self.ks = mu, tau, kappa_sigma
        self.sg = None
        if z is None:
            z = [np.ones(len(self.L)), np.ones(len(self.U)), np.ones(len(self.GL)), np.ones(len(self.GU))]
        self.z = [zi.copy() for zi in z]
        self.ev = None

    # scaled row bounds (the SQP loop scales g rows after wrap())
    def _gb(self):
        sg = self.ev.sg if self.ev is not None else None
        if sg is None:
            return self.lbg0, self.ubg0
        return self.lbg0 * sg, self.ubg0 * sg

    def slacks(self, x, g):
        lg, ug = self._gb()
        return [x[self.L] - self.lbx[self.L], self.ubx[self.U] - x[self.U],
                g[self.GL] - lg[self.GL], ug[self.GU] - g[self.GU]]

    def value(self, x, g):
        s = self.slacks(x, g)
        if any(np.any(si <= 0) for si in s):
            return np.nan
        sg = self.ev.sg if self.ev is not None else None
        if sg is not None:       # the slacks of the unscaled rows (a constant shift otherwise)
            s[2] = s[2] / sg[self.GL]
            s[3] = s[3] / sg[self.GU]
        return -self.mu * sum(np.log(si).sum() for si in s)

    def _row_coef(self, s):
        """d(barrier)/dg on the rows: -mu/s_l (lower), +mu/s_u (upper)."""
        m = len(self.lbg0)
        c = np.zeros(m)
        np.add.at(c, self.GL, -self.mu / s[2])
        np.add.at(c, self.GU, self.mu / s[3])
        return c

    def grad(self, x, g, J):
        s = self.slacks(x, g)
        gr = np.zeros(len(x))
        np.add.at(gr, self.L, -self.mu / s[0])
        np.add.at(gr, self.U, self.mu / s[1])
        return gr + J.T @ self._row_coef(s)

    def lam_x(self):
        lx = np.zeros(len(self.lbx))
        np.add.at(lx, self.L, -self.z[0])
        np.add.at(lx, self.U, self.z[1])
        return lx

    def lam_g(self):
        lg = np.zeros(len(self.lbg0))
        np.add.at(lg, self.GL, -self.z[2])
        np.add.at(lg, self.GU, self.z[3])
        return lg

    def comp_error(self, x, g):
        s = self.slacks(x, g)
        e = 0.0
        for si, zi in zip(s, self.z):
            if len(si):
                e = max(e, float(np.abs(si * zi - self.mu).max()))
        return e

    def clamp(self, x, g):
        s = self.slacks(x, g)
        self.z = [np.clip(zi, self.mu / (self.ks * si), self.ks * self.mu / si) for si, zi in zip(s, self.z)]

    def accept(self, x, g, J, x_new, g_new):
        """z step for the primal step (linearised slacks), fraction to the boundary, safeguard."""
        dx = x_new - x
        Jd = J @ dx
        s = self.slacks(x, g)
        ds = [dx[self.L], -dx[self.U], Jd[self.GL], -Jd[self.GU]]
        dz = [self.mu / si - zi - (zi / si) * dsi for si, zi, dsi in zip(s, self.z, ds)]
        t = max(self.tau, 1 - self.mu)
        a = 1.0
        for zi, dzi in zip(self.z, dz):
            neg = dzi < 0
            if neg.any():
                a = min(a, float(np.min(-t * zi[neg] / dzi[neg])))
        self.z = [zi + a * dzi for zi, dzi in zip(self.z, dz)]
        self.clamp(x_new, g_new)

    def qp_bounds(self, lo, hi, m):
        lo[m + self.L] = -1e30
        hi[m + self.U] = 1e30
        lo[self.GL] = -1e30
        hi[self.GU] = 1e30

    def step_to_boundary(self, x, g, J, d):
        t = max(self.tau, 1 - self.mu)
        s = self.slacks(x, g)
        Jd = J @ d
        ds = [d[self.L], -d[self.U], Jd[self.GL], -Jd[self.GU]]
        a = 1.0
        who = None
        for k, (si, dsi) in enumerate(zip(s, ds)):
            neg = dsi < 0
            if neg.any():
                r = -t * si[neg] / dsi[neg]
                j = int(np.argmin(r))
                if r[j] < a:
                    a = float(r[j]); who = (k, int(np.flatnonzero(neg)[j]))
        return a

    def wrap(self, ev):
        """``ev`` with the barrier in f, its gradient and the Hessian.  g (scaled) and J at the
        last point are kept, so that the derivatives and the Hessian at an accepted iterate do
        not evaluate f, g and J again."""
        bar = self
        self.ev = ev
        last = {"x": None, "g": None, "J": None, "sg": None}   # sg: the row scaling they carry

        def g_at(x):
            if last["x"] is None or last["sg"] is not ev.sg or not np.array_equal(last["x"], x):
                last["x"], last["J"], last["sg"] = x.copy(), None, ev.sg
                last["g"] = ev.fg(x)[1]
            return last["g"]

        def J_at(x):
            g_at(x)
            if last["J"] is None:
                last["J"] = ev.derivatives(x)
            return last["J"]

        class W:
            def __getattr__(self, k):
                return getattr(ev, k)

            def fg(self, x):
                f, g = ev.fg(x)
                last["x"], last["g"], last["J"], last["sg"] = x.copy(), g, None, ev.sg
                return f + bar.value(x, g), g

            def fg_raw(self, x):
                f, g = ev.fg_raw(x)
                gs = g if ev.sg is None else g * ev.sg
                return f + bar.value(x, gs), g

            def derivatives(self, x):
                gr, J = J_at(x)
                return gr + bar.grad(x, g_at(x), J), J

            def hessian(self, x, lam):
                g = g_at(x)
                H = ev.hessian(x, lam + bar.lam_g())
                s = bar.slacks(x, g)
                dg = np.zeros(len(x))
                np.add.at(dg, bar.L, bar.z[0] / s[0])
                np.add.at(dg, bar.U, bar.z[1] / s[1])
                wr = np.zeros(len(bar.lbg0))
                np.add.at(wr, bar.GL, bar.z[2] / s[2])
                np.add.at(wr, bar.GU, bar.z[3] / s[3])
                Ji = J_at(x)[1][bar.rows]
                Hb = (Ji.T @ sp.diags(wr[bar.rows]) @ Ji)
                return (H + sp.diags(dg) + Hb).tocsc()
        w = W()
        n = len(self.lbx)
        self.rows = np.union1d(self.GL, self.GU)
        Hp = sp.csc_matrix((np.ones(len(ev.h_rows)), (ev.h_rows, ev.h_cols)), shape=(n, n)) + sp.identity(n, format="csc")
        if len(self.rows):
            Jp = sp.csc_matrix((np.ones(len(ev.j_rows)), (ev.j_rows, ev.j_cols)), shape=(len(self.lbg0), n))[self.rows]
            Hp = Hp + abs(Jp.T @ Jp)
        Hp = sp.csc_matrix(Hp); Hp.sort_indices()
        w.j_rows, w.j_cols = ev.j_rows, ev.j_cols
        w.h_rows = Hp.indices.astype(np.int64)
        w.h_cols = np.repeat(np.arange(n), np.diff(Hp.indptr)).astype(np.int64)
        return w


def _interior_start(x: np.ndarray, lbx: np.ndarray, ubx: np.ndarray) -> np.ndarray:
    """IPOPT's bound push (1e-2, at most a quarter of the interval) for the variables not on a bound."""
    x = x.copy()
    w = np.minimum(1e-2 * np.maximum(1.0, np.abs(np.where(np.isfinite(lbx), lbx, 0.0))), 0.25 * (ubx - lbx))
    at_l = x - lbx <= 1e-10 * (1 + np.abs(lbx))
    at_u = ubx - x <= 1e-10 * (1 + np.abs(ubx))
    free = lbx < ubx
    lo = np.isfinite(lbx) & free & ~at_l
    x[lo] = np.maximum(x[lo], (lbx + w)[lo])
    up = np.isfinite(ubx) & free & ~at_u
    wu = np.minimum(1e-2 * np.maximum(1.0, np.abs(np.where(np.isfinite(ubx), ubx, 0.0))), 0.25 * (ubx - lbx))
    x[up] = np.minimum(x[up], (ubx - wu)[up])
    return x


def solve_barrier(sqp, nlp: NLP, progress: ProgressCallback | None, t_start: float) -> NLPResult:
    """The barrier loop: one active-set-free SQP run (``sqp``'s options, the filter line search)
    per ``mu``; the last run's iterate with the barrier multipliers added to ``lam_g``/``lam_x``."""
    from .evaluator import _Evaluator
    from .method import Sqp

    o = sqp.options
    tol = float(o["tol"])
    lbx, ubx = np.asarray(nlp.lbx, float), np.asarray(nlp.ubx, float)
    lbg, ubg = np.asarray(nlp.lbg, float), np.asarray(nlp.ubg, float)
    x_start = _interior_start(np.clip(np.asarray(nlp.x0, float), lbx, ubx), lbx, ubx)
    plain = _Evaluator(nlp, bool(o["expand"]))         # f and g without the barrier
    _, g_start = plain.fg_raw(x_start)
    mu, mu_min = 0.1, tol * 1e-3      # the objective's barrier bias is about (number of bounds) x mu
    x, lam_g, lam_x, z = x_start, nlp.lam_g0, nlp.lam_x0, None
    total, logs, sg_fixed, stages = 0, [], None, 0
    max_iter = int(o["max_iter"])
    while True:
        remaining_time = None
        if o["max_wall_time"] is not None:
            remaining_time = max(1e-3, float(o["max_wall_time"]) - (time.perf_counter() - t_start))
        stage_opts = dict(o, bounds="active-set", globalization="filter", tol=max(tol, 10.0 * mu),
                      max_iter=max(1, max_iter - total), max_wall_time=remaining_time)
        stage = Sqp(**stage_opts)
        bar = Barrier(lbx, ubx, lbg, ubg, mu, x_start, np.asarray(g_start, float), z)
        stage._barrier = bar
        stage._sg_fixed = sg_fixed
        offset = total

        def prog(k, f, inf, extra, _off=offset):
            if progress is not None:
                progress(_off + k, f, inf, dict(extra, mu=mu))
        r = stage.solve(dataclasses.replace(nlp, x0=x, lam_g0=lam_g, lam_x0=lam_x), prog)
        stages += 1
        total += r.iterations
        sg = stage._ev.sg
        sg_fixed = sg if sg is not None else np.ones(len(lbg))
        z = bar.z
        x = np.asarray(r.x, float)
        lam_g = None if r.lam_g is None else np.asarray(r.lam_g, float)
        lam_x = None if r.lam_x is None else np.asarray(r.lam_x, float)
        logs.append(f"barrier mu = {mu:.2e}: {r.status}, {r.iterations} iterations\n{r.log}")
        done = r.status == "optimal" and mu <= mu_min
        if r.status != "optimal" or done or total >= max_iter:
            break
        mu = max(mu_min, 0.2 * mu)
    # multipliers of the original NLP: the barrier's z on the bounds and on the barrier rows
    if lam_g is not None:
        lam_g = lam_g + bar.lam_g() * sg_fixed
    if lam_x is not None:
        lam_x = lam_x + bar.lam_x()
    status, message = r.status, r.message
    if r.status == "optimal" and not done:
        status, message = "max_iterations", f"iteration limit {max_iter} reached in the barrier stage mu = {mu:.1e}"
    elif r.status != "optimal":
        message = f"barrier stage mu = {mu:.1e}: {r.message}"
    stats = dict(r.stats or {}, barrier_stages=stages, mu=mu)
    f, g = plain.fg_raw(x)          # the stage's r.f contains the barrier term
    return NLPResult(x=x, f=float(f), g=np.asarray(g, float), status=status, message=message, native_status=r.native_status,
                     lam_g=lam_g, lam_x=lam_x, iterations=total, solve_time=time.perf_counter() - t_start,
                     backend=sqp.name, log="\n".join(logs), stats=stats)
