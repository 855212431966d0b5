"""The interior-point phase of the SQP method: a primal-dual barrier on the bounds and the
inequality rows (Waechter & Biegler 2006, IPOPT's algorithm), on the same fixed-pattern KKT
matrix and MUMPS factorisation as the working-set steps.

Inequality rows get slacks ``s`` (``g_I(x) - s = 0``, ``lbg <= s <= ubg``); eliminating the slack
step leaves the KKT matrix of :mod:`solvers.sqp.kkt` with ``Sigma_x = z_L / (x - l) + z_U / (u - x)``
added to the Hessian's diagonal and ``-1 / Sigma_s`` on the diagonal of the inequality rows, so
the pattern is the working-set pattern and one iteration is one numeric factorisation (plus
IPOPT's inertia correction).  The barrier parameter follows IPOPT's monotone rule
(``mu <- max(tol / 10, min(0.2 mu, mu^1.5))`` once the barrier problem is solved to ``10 mu``),
the step is cut by the fraction to the boundary ``tau = max(0.99, 1 - mu)``, globalised by the
filter line search on the barrier objective with a second-order correction, and the bound
multipliers are kept within ``[mu / (1e10 slack), 1e10 mu / slack]``.  Bounds are relaxed by
``1e-8 max(1, |bound|)`` as IPOPT's ``bound_relax_factor``; the start is pushed ``1e-2`` into the
bounds (IPOPT's ``bound_push``).

:class:`Barrier` holds the iterate of this phase; :meth:`Barrier.active_set` is the active-set
estimate (a bound or a row side whose multiplier exceeds its slack) from which the working-set
phase (:mod:`solvers.sqp.iteration`) takes over.
"""

from __future__ import annotations

import os

import numpy as np

from .kkt import InertiaState
from .working_set import WorkingSet


_DEBUG = bool(os.environ.get("SQP_DEBUG"))


def _relaxed(lo, up, fixed):
    rf = 1e-8
    with np.errstate(invalid="ignore"):
        lo = np.where(np.isfinite(lo) & ~fixed, lo - rf * np.maximum(1.0, np.abs(lo)), lo)
        up = np.where(np.isfinite(up) & ~fixed, up + rf * np.maximum(1.0, np.abs(up)), up)
    return lo, up


def _push(v, lo, up, k=1e-2):
    """IPOPT's bound push of ``v`` into ``[lo, up]`` (``bound_push = bound_frac = 1e-2``)."""
    lo_f, up_f = np.isfinite(lo), np.isfinite(up)
    lo0, up0 = np.where(lo_f, lo, 0.0), np.where(up_f, up, 0.0)
    width = np.where(lo_f & up_f, up0 - lo0, np.inf)
    pl = np.minimum(k * np.maximum(1.0, np.abs(lo0)), k * width)
    pu = np.minimum(k * np.maximum(1.0, np.abs(up0)), k * width)
    v = np.where(lo_f, np.maximum(v, lo0 + pl), v)
    v = np.where(up_f, np.minimum(v, up0 - pu), v)
    return v


class Barrier:
    """The primal-dual iterate ``(x, s, y, z_L, z_U, v_L, v_U)`` of the interior-point phase.

    Parameters
    ----------
    lbx, ubx, lbg, ubg : numpy.ndarray
        Bounds (rows already scaled).
    x, g : numpy.ndarray
        Start and its rows.
    y : numpy.ndarray
        Start multipliers of the rows.
    mu : float
        Initial barrier parameter.
    """

    kappa_sigma = 1e10

    def __init__(self, lbx, ubx, lbg, ubg, x, g, y, mu: float = 0.1):
        n, m = len(lbx), len(lbg)
        self.fixed = lbx == ubx
        self.eq = lbg == ubg
        lx, ux = _relaxed(lbx, ubx, self.fixed)
        ineq = ~self.eq
        lg, ug = _relaxed(lbg, ubg, self.eq)
        self.lx, self.ux, self.lg, self.ug = lx, ux, lg, ug
        self.hasL = np.isfinite(lx) & ~self.fixed
        self.hasU = np.isfinite(ux) & ~self.fixed
        # inequality rows with at least one finite side get a slack; free rows stay out
        self.rows = ineq & (np.isfinite(lg) | np.isfinite(ug))
        self.free_rows = ineq & ~self.rows
        self.hasGL = self.rows & np.isfinite(lg)
        self.hasGU = self.rows & np.isfinite(ug)
        self.x = np.where(self.fixed, lbx, _push(np.asarray(x, float), np.where(self.hasL, lx, -np.inf),
                                                  np.where(self.hasU, ux, np.inf)))
        self.s = _push(np.asarray(g, float), np.where(self.hasGL, lg, -np.inf), np.where(self.hasGU, ug, np.inf))
        self.y = np.where(self.free_rows, 0.0, np.asarray(y, float))
        self.zL = np.where(self.hasL, 1.0, 0.0)
        self.zU = np.where(self.hasU, 1.0, 0.0)
        self.vL = np.where(self.hasGL, 1.0, 0.0)
        self.vU = np.where(self.hasGU, 1.0, 0.0)
        self.mu = float(mu)
        self.n, self.m = n, m

    # -- slacks and weights ------------------------------------------------------------------
    def slacks(self, x=None, s=None):
        x = self.x if x is None else x
        s = self.s if s is None else s
        with np.errstate(invalid="ignore"):
            sL = np.where(self.hasL, x - self.lx, 1.0)
            sU = np.where(self.hasU, self.ux - x, 1.0)
            tL = np.where(self.hasGL, s - self.lg, 1.0)
            tU = np.where(self.hasGU, self.ug - s, 1.0)
        return sL, sU, tL, tU

    def sigmas(self):
        sL, sU, tL, tU = self.slacks()
        sx = np.where(self.hasL, self.zL / sL, 0.0) + np.where(self.hasU, self.zU / sU, 0.0)
        ss = np.where(self.hasGL, self.vL / tL, 0.0) + np.where(self.hasGU, self.vU / tU, 0.0)
        return sx, ss

    def barrier_value(self, x, s) -> float:
        """``-mu sum(log slacks)`` at ``(x, s)``; nan outside the relaxed bounds."""
        sL, sU, tL, tU = self.slacks(x, s)
        parts = [sL[self.hasL], sU[self.hasU], tL[self.hasGL], tU[self.hasGU]]
        if any(np.any(p <= 0) for p in parts):
            return float("nan")
        return -self.mu * float(sum(np.log(p).sum() for p in parts))

    def barrier_gradients(self):
        """``(d/dx, d/ds)`` of the barrier term at the iterate."""
        sL, sU, tL, tU = self.slacks()
        mu = self.mu
        gx = np.where(self.hasL, -mu / sL, 0.0) + np.where(self.hasU, mu / sU, 0.0)
        gs = np.where(self.hasGL, -mu / tL, 0.0) + np.where(self.hasGU, mu / tU, 0.0)
        return gx, gs

    def residual_rows(self, g):
        """``c = [g_E - b; g_I - s]`` (0 on free rows)."""
        return np.where(self.eq, g - self.lg, np.where(self.rows, g - self.s, 0.0))

    # -- multipliers of the NLP --------------------------------------------------------------
    def lam_x(self, grad=None, JTy=None):
        """Bound multipliers ``z_U - z_L``; a fixed variable's from stationarity (when ``grad``
        and ``J^T y`` are given)."""
        lx = np.where(self.hasU, self.zU, 0.0) - np.where(self.hasL, self.zL, 0.0)
        if grad is not None:
            lx = np.where(self.fixed, -(grad + JTy), lx)
        return lx

    def lam_g(self):
        return self.y.copy()

    def active_set(self) -> WorkingSet:
        """Bounds and row sides whose multiplier exceeds the slack (IPOPT's active-set guess)."""
        sL, sU, tL, tU = self.slacks()
        sx = np.zeros(self.n, np.int8)
        sx[self.hasL & (self.zL > sL)] = -1
        sx[self.hasU & (self.zU > sU)] = 1
        sg = np.zeros(self.m, np.int8)
        sg[self.hasGL & (self.vL > tL)] = -1
        sg[self.hasGU & (self.vU > tU)] = 1
        return WorkingSet(sg, sx)

    # -- the step --------------------------------------------------------------------------
    def dual_steps(self, dx, ds):
        sL, sU, tL, tU = self.slacks()
        mu = self.mu
        dzL = np.where(self.hasL, mu / sL - self.zL - self.zL / sL * dx, 0.0)
        dzU = np.where(self.hasU, mu / sU - self.zU + self.zU / sU * dx, 0.0)
        dvL = np.where(self.hasGL, mu / tL - self.vL - self.vL / tL * ds, 0.0)
        dvU = np.where(self.hasGU, mu / tU - self.vU + self.vU / tU * ds, 0.0)
        return dzL, dzU, dvL, dvU

    def fraction_to_boundary(self, dx, ds) -> float:
        tau = max(0.99, 1.0 - self.mu)
        sL, sU, tL, tU = self.slacks()
        a = 1.0
        for mask, sl, dv in ((self.hasL, sL, dx), (self.hasU, sU, -dx), (self.hasGL, tL, ds), (self.hasGU, tU, -ds)):
            neg = mask & (dv < 0)
            if neg.any():
                a = min(a, float(np.min(-tau * sl[neg] / dv[neg])))
        return a

    def dual_fraction(self, dz) -> float:
        tau = max(0.99, 1.0 - self.mu)
        a = 1.0
        for mask, v, dv in zip((self.hasL, self.hasU, self.hasGL, self.hasGU), (self.zL, self.zU, self.vL, self.vU), dz):
            neg = mask & (dv < 0)
            if neg.any():
                a = min(a, float(np.min(-tau * v[neg] / dv[neg])))
        return a

    def accept(self, x, s, alpha, dy, dz, alpha_z):
        self.x, self.s = x, s
        self.y = self.y + alpha * dy
        self.zL, self.zU, self.vL, self.vU = (v + alpha_z * d for v, d in zip((self.zL, self.zU, self.vL, self.vU), dz))
        self.safeguard()

    def safeguard(self):
        """IPOPT's bound on the primal-dual deviation: ``z`` within ``[mu / (k s), k mu / s]``."""
        k, mu = self.kappa_sigma, self.mu
        sL, sU, tL, tU = self.slacks()
        self.zL = np.where(self.hasL, np.clip(self.zL, mu / (k * sL), k * mu / sL), 0.0)
        self.zU = np.where(self.hasU, np.clip(self.zU, mu / (k * sU), k * mu / sU), 0.0)
        self.vL = np.where(self.hasGL, np.clip(self.vL, mu / (k * tL), k * mu / tL), 0.0)
        self.vU = np.where(self.hasGU, np.clip(self.vU, mu / (k * tU), k * mu / tU), 0.0)

    def complementarity(self):
        """All products slack x multiplier of the bounded quantities."""
        sL, sU, tL, tU = self.slacks()
        return np.concatenate([(sL * self.zL)[self.hasL], (sU * self.zU)[self.hasU],
                               (tL * self.vL)[self.hasGL], (tU * self.vU)[self.hasGU]])

    def max_complementarity(self) -> float:
        return float(self.complementarity().max(initial=0.0))

    # -- optimality ------------------------------------------------------------------------
    def errors(self, grad, JTy, g, mu: float):
        """``(total, stationarity, feasibility, complementarity)`` of the barrier problem with
        parameter ``mu`` (``mu = 0``: the NLP), IPOPT's scaling of the dual quantities."""
        sL, sU, tL, tU = self.slacks()
        rx = grad + JTy - np.where(self.hasL, self.zL, 0.0) + np.where(self.hasU, self.zU, 0.0)
        rs = np.where(self.rows, -self.y - np.where(self.hasGL, self.vL, 0.0) + np.where(self.hasGU, self.vU, 0.0), 0.0)
        c = self.residual_rows(g)
        zsum = (np.abs(self.zL).sum() + np.abs(self.zU).sum() + np.abs(self.vL).sum() + np.abs(self.vU).sum())
        nz = int(self.hasL.sum() + self.hasU.sum() + self.hasGL.sum() + self.hasGU.sum())
        s_max = 100.0
        s_d = max(s_max, (np.abs(self.y).sum() + zsum) / max(1, self.m + nz)) / s_max
        s_c = max(s_max, zsum / max(1, nz)) / s_max
        stat = max(float(np.abs(rx[~self.fixed]).max(initial=0.0)), float(np.abs(rs).max(initial=0.0))) / s_d
        feas = float(np.abs(c).max(initial=0.0))
        comp = 0.0
        for mask, sl, v in ((self.hasL, sL, self.zL), (self.hasU, sU, self.zU), (self.hasGL, tL, self.vL), (self.hasGU, tU, self.vU)):
            if mask.any():
                comp = max(comp, float(np.abs(sl[mask] * v[mask] - mu).max()))
        comp /= s_c
        return max(stat, feas, comp), stat, feas, comp


class MuRule:
    """The barrier parameter: ``"monotone"`` (Fiacco-McCormick, IPOPT's monotone rule) or
    ``"adaptive"``: in the free mode ``mu = sigma * mean(s z)`` with LOQO's centring
    ``sigma = 0.1 min(0.05 (1 - xi) / xi, 2)^3``, ``xi = min(s z) / mean(s z)``, IPOPT's
    "kkt-error" safeguard: when the KKT error has not fallen below 0.9999 times the reference in
    4 iterations, the monotone rule takes over from ``0.8 mean(s z)`` until its barrier problem
    is solved."""

    def __init__(self, strategy: str, mu_min: float):
        self.free = strategy == "adaptive"
        self.adaptive = self.free
        self.mu_min = mu_min
        self.ref = None
        self.count = 0

    def free_update(self, bar, err: float) -> None:
        if self.ref is None or err <= 0.9999 * self.ref:
            self.ref, self.count = err, 0
        else:
            self.count += 1
            if self.count >= 4:
                self.free = False                          # the monotone safeguard
                cs = bar.complementarity()
                bar.mu = max(self.mu_min, 0.8 * float(cs.mean()) if cs.size else self.mu_min)
                return
        cs = bar.complementarity()
        if cs.size == 0:
            bar.mu = self.mu_min
            return
        avg = float(cs.mean())
        xi = max(float(cs.min()) / max(avg, 1e-300), 1e-300)
        sigma = 0.1 * min(0.05 * (1.0 - xi) / xi, 2.0) ** 3
        bar.mu = max(self.mu_min, sigma * avg)

    def solved_subproblem(self, err: float) -> None:
        if self.adaptive:
            self.free, self.ref, self.count = True, err, 0


HEADER = (f"{'iter':>4} {'objective':>15} {'inf_pr':>9} {'kkt':>9} {'mu':>8} {'step':>9} "
          f"{'alpha':>8} {'delta':>8}")


class InteriorPhase:
    """The interior-point iterations (see the module docstring), with the crossover to the
    active-set phase: once ``mu <= crossover_mu``, an active-set iteration from
    :meth:`Barrier.active_set` is tried (working-set rounds only, no OSQP); when it solves the QP
    and its full step is accepted with a smaller KKT error, the active-set phase takes over."""

    def __init__(self, ctx, crossover: bool):
        self.ctx = ctx
        self.crossover = crossover
        self.tried: set[float] = set()       # barrier parameters with a crossover attempt

    def run(self, p0):
        """``(status, native, message)`` when the solve ends here, or ``("switch", point, ws)``."""
        from .active_set import ActiveSetPhase
        from .context import Point, Stop
        from .linesearch import LineSearch

        ctx = self.ctx
        o, nlp, kkt, ev = ctx.o, ctx.nlp, ctx.kkt, ctx.ev
        tol = float(o["tol"])
        n = ctx.n
        bar = self.bar = Barrier(ctx.lbx, ctx.ubx, ctx.lbg, ctx.ubg, p0.x, p0.g, p0.lam_g, float(o["mu_init"]))
        # the barrier's bias of the objective is about (number of active bounds) x mu: the solve
        # ends at mu <= tol / 1000 (robot-arm, 4000 bounds: 2.9e-6 relative at mu = 2.5e-9)
        mu_min = mu_final = tol * 1e-3
        x, s = bar.x, bar.s
        free_x = ~bar.fixed
        work_g = ~bar.free_rows
        rows = bar.rows
        f, g, grad, jv, hv = ev.all(x, bar.y)
        if not ctx.warm:
            # IPOPT's least-squares multipliers: min |grad f + J^T y - z|, dropped when above 1000
            y = self._least_squares_multipliers(bar, grad, jv, free_x, work_g)
            if y is not None and float(np.abs(y).max(initial=0.0)) <= 1e3:
                bar.y = y
                f, g, grad, jv, hv = ev.all(x, bar.y)
        ls = LineSearch("filter", float(np.abs(bar.residual_rows(g)).sum()))
        inertia = InertiaState()              # this phase's memory of the inertia correction
        mu_rule = MuRule(o["mu_strategy"], mu_min)
        x_mu = float(o["crossover_mu"]) if self.crossover else -1.0
        JTy = kkt.jac_t_times(jv, bar.y)
        err, stat, prim, comp = bar.errors(grad, JTy, g, 0.0)
        while True:
            ctx.x, ctx.lam_g, ctx.lam_x = bar.x, bar.lam_g(), bar.lam_x(grad, JTy)
            self.last = (err, stat, prim, comp)
            if err <= tol and (bar.mu <= mu_final or bar.max_complementarity() <= mu_final):
                return "optimal", "converged", f"KKT error {err:.2e} <= tol {tol:g}"
            if ctx.it >= int(o["max_iter"]):
                return "max_iterations", "max_iter", f"iteration limit {o['max_iter']} reached (KKT error {err:.2e})"
            if ctx.out_of_time():
                return "max_time", "max_time", f"wall-time limit {o['max_wall_time']} s"
            mu_before = bar.mu
            if mu_rule.free:
                mu_rule.free_update(bar, err)
            if not mu_rule.free:
                while bar.mu > mu_min and bar.errors(grad, JTy, g, bar.mu)[0] <= 10.0 * bar.mu:
                    bar.mu = max(mu_min, min(0.2 * bar.mu, bar.mu ** 1.5))
                    mu_rule.solved_subproblem(err)
            if bar.mu != mu_before:
                ls.reset()
            if bar.mu <= x_mu and bar.mu not in self.tried:
                # the crossover: one exact active-set step from the barrier's active set; taken
                # when the QP is solved without inertia correction (an isolated local solution:
                # on flat, singular arcs the barrier's curvature is what makes the steps well
                # posed) and the full step cuts the KKT error tenfold
                self.tried.add(bar.mu)
                p = Point(x, bar.lam_g(), bar.lam_x(grad, JTy), f, g, grad, jv, hv)
                phase = ActiveSetPhase(ctx, ctx.theta(g))
                out = phase.iteration(p, bar.active_set(), allow_osqp=False, require_full=True)
                e_new = None if out is None else ctx.kkt_error(out[0])
                if _DEBUG:
                    print(f"    crossover at mu={bar.mu:.1e}: {'no step' if out is None else f'delta={out[2][2]:.1e} kkt {err:.2e} -> {e_new[0]:.2e}'}")
                if out is not None and out[2][2] == 0.0:
                    if e_new[0] <= 0.1 * err:
                        phase.report(out[0], e_new[0], e_new[2], out[2])
                        return "switch", (out[0], out[1], phase), None
            sx, ss = bar.sigmas()
            gbx, gbs = bar.barrier_gradients()
            rbx = np.where(free_x, grad + JTy + gbx, 0.0)
            rbs = np.where(rows, -bar.y + gbs, 0.0)
            c = bar.residual_rows(g)
            ssafe = np.where(rows, ss, 1.0)
            row_diag = np.where(rows, 1.0 / ssafe, 0.0)
            st = kkt.factor(hv, jv, free_x, work_g, ctx.deadline, 0.0, sx, row_diag, inertia)
            if st != "ok":
                raise Stop("numerical_error", "no_inertia", f"interior-point KKT matrix: {st}")

            def direction(cc):
                rhs2 = np.where(bar.eq, -cc, np.where(rows, -cc - rbs / ssafe, 0.0))
                sol = kkt.solve(np.concatenate([-rbx, rhs2]))
                dx = np.where(free_x, sol[:n], 0.0)
                dy = np.where(work_g, sol[n:], 0.0)
                ds = np.where(rows, (dy - rbs) / ssafe, 0.0)
                return dx, ds, dy

            dx, ds, dy = direction(c)
            dz = bar.dual_steps(dx, ds)
            a_max = bar.fraction_to_boundary(dx, ds)
            a_z = bar.dual_fraction(dz)
            phi0 = f + bar.barrier_value(x, s)
            th0 = float(np.abs(c).sum())
            gd = float((grad + gbx) @ dx + gbs @ ds)

            def residual(gt, st_):
                return np.where(bar.eq, gt - bar.lg, np.where(rows, gt - st_, 0.0))

            def evaluate(v):
                r = ctx.fg(v[:n])
                if r is None:
                    return None
                bv = bar.barrier_value(v[:n], v[n:])
                if not np.isfinite(bv):
                    return None
                return r[0] + bv, r[1], float(np.abs(residual(r[1], v[n:])).sum())

            def soc(gt):
                dx2, ds2, _ = direction(a_max * c + residual(gt, s + a_max * ds))
                a2 = bar.fraction_to_boundary(dx2, ds2)
                return np.concatenate([x + a2 * dx2, s + a2 * ds2])

            trial = ls.search(np.concatenate([x, s]), np.concatenate([dx, ds]), phi0, th0, gd, 0.0, 0.0, 0.0,
                              evaluate, soc if o["soc"] else None, lambda v: v, alpha0=a_max, fallback=False)
            if trial is None:
                raise Stop("numerical_error", "line_search_failed",
                           f"the interior-point line search failed (KKT error {err:.2e}, mu {bar.mu:.1e})")
            alpha = trial.alpha
            xn, sn = trial.x[:n], trial.x[n:]
            step = float(np.abs(xn - x).max(initial=0.0))
            bar.accept(xn, sn, alpha, dy, dz, a_z)
            x, s = bar.x, bar.s
            f, g, grad, jv, hv = ev.all(x, bar.y)
            if not (np.all(np.isfinite(grad)) and np.all(np.isfinite(jv))):
                raise Stop("numerical_error", "nan_derivative",
                           "a derivative (gradient or Jacobian) is NaN/inf at the accepted iterate")
            JTy = kkt.jac_t_times(jv, bar.y)
            p = Point(x, bar.lam_g(), bar.lam_x(grad, JTy), f, g, grad, jv, hv)
            err, stat, prim, comp = bar.errors(grad, JTy, g, 0.0)
            ctx.accepted(p, f"{f * nlp.f_scale:15.8e} {prim:9.2e} {err:9.2e} {bar.mu:8.1e} {step:9.2e} "
                            f"{alpha:8.2e} {kkt.delta:8.1e}{' soc' if trial.soc else ''}",
                         prim, {"step": step, "alpha": alpha, "qp_iterations": 0, "kkt": err, "mu": bar.mu})

    def _least_squares_multipliers(self, bar, grad, jv, free_x, work_g):
        kkt = self.ctx.kkt
        n = self.ctx.n
        st = kkt.factor(np.zeros(len(kkt.h_rows)), jv, free_x, work_g, self.ctx.deadline, 0.0, 1.0, None,
                        InertiaState())
        if st != "ok":
            return None
        r = np.where(free_x, grad - np.where(bar.hasL, bar.zL, 0.0) + np.where(bar.hasU, bar.zU, 0.0), 0.0)
        sol = kkt.solve(np.concatenate([-r, np.zeros(self.ctx.m)]))
        return np.where(work_g, sol[n:], 0.0)
