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
    """The primal-dual iterate of the interior-point phase: ``x``, the slacks ``s`` of the
    inequality rows, the row multipliers ``y`` and one multiplier ``z`` per finite bound.

    The bounds of ``x`` and ``s`` are held as one list of *pairs* into ``v = [x; s]``: index
    ``idx``, side ``sgn`` (+1 lower, -1 upper) and bound ``bnd``, so that the slack of a pair is
    ``sgn (v[idx] - bnd)`` and every barrier quantity is one vector operation.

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
    lam_x : numpy.ndarray, optional
        Start bound multipliers (a warm start: ``z`` from their signs, at least ``push``).
    push : float
        IPOPT's bound push (1e-2; a warm start: 1e-9, as IPOPT's ``warm_start_bound_push``).
    """

    kappa_sigma = 1e10

    def __init__(self, lbx, ubx, lbg, ubg, x, g, y, mu: float = 0.1, lam_x=None, push: float = 1e-2):
        n, m = len(lbx), len(lbg)
        self.n, self.m = n, m
        self.fixed = lbx == ubx
        self.eq = lbg == ubg
        lx, ux = _relaxed(lbx, ubx, self.fixed)
        lg, ug = _relaxed(lbg, ubg, self.eq)
        self.lg = lg
        ineq = ~self.eq
        # inequality rows with at least one finite side get a slack; free rows stay out
        self.rows = ineq & (np.isfinite(lg) | np.isfinite(ug))
        self.free_rows = ineq & ~self.rows
        hasL, hasU = np.isfinite(lx) & ~self.fixed, np.isfinite(ux) & ~self.fixed
        hasGL, hasGU = self.rows & np.isfinite(lg), self.rows & np.isfinite(ug)
        iL, iU, jL, jU = (np.flatnonzero(a) for a in (hasL, hasU, hasGL, hasGU))
        self.idx = np.concatenate([iL, iU, n + jL, n + jU])
        self.sgn = np.concatenate([np.ones(len(iL)), -np.ones(len(iU)), np.ones(len(jL)), -np.ones(len(jU))])
        self.bnd = np.concatenate([lx[iL], ux[iU], lg[jL], ug[jU]])
        self.on_x = self.idx < n
        self.x = np.where(self.fixed, lbx, _push(np.asarray(x, float), np.where(hasL, lx, -np.inf),
                                                  np.where(hasU, ux, np.inf), push))
        self.s = np.where(self.rows, _push(np.asarray(g, float), np.where(hasGL, lg, -np.inf),
                                           np.where(hasGU, ug, np.inf), push), 0.0)
        self.y = np.where(self.free_rows, 0.0, np.asarray(y, float))
        if lam_x is None:
            self.z = np.ones(len(self.idx))
        else:
            # z_U - z_L = lam_x on the variables, v_U - v_L = y on the rows
            lam = np.concatenate([np.asarray(lam_x, float), self.y])[self.idx]
            self.z = np.maximum(-self.sgn * lam, push)
        self.mu = float(mu)
        self.tau = max(0.99, 1.0 - self.mu)      # the fraction to the boundary

    # -- slacks and weights ------------------------------------------------------------------
    def slack(self, x=None, s=None) -> np.ndarray:
        """The slack of every pair (at ``(x, s)``, default the iterate)."""
        v = np.concatenate([self.x if x is None else x, self.s if s is None else s])
        return self.sgn * (v[self.idx] - self.bnd)

    def _spread(self, w: np.ndarray):
        """``(per variable, per row)`` sums of the pair values ``w``."""
        t = np.bincount(self.idx, w, minlength=self.n + self.m)
        return t[:self.n], t[self.n:]

    def sigmas(self):
        return self._spread(self.z / self.slack())

    def barrier_value(self, x, s) -> float:
        """``-mu sum(log slacks)`` at ``(x, s)``; nan outside the relaxed bounds."""
        sl = self.slack(x, s)
        if np.any(sl <= 0):
            return float("nan")
        return -self.mu * float(np.log(sl).sum())

    def barrier_gradients(self, mu=None):
        """``(d/dx, d/ds)`` of the barrier term at the iterate (parameter ``mu``)."""
        mu = self.mu if mu is None else mu
        return self._spread(-mu * self.sgn / self.slack())

    def residual_rows(self, g):
        """``c = [g_E - b; g_I - s]`` (0 on free rows)."""
        return np.where(self.eq, g - self.lg, np.where(self.rows, g - self.s, 0.0))

    def bound_multipliers(self):
        """``(per variable, per row)`` of ``-sgn z``: ``z_U - z_L`` in IPOPT's convention."""
        return self._spread(-self.sgn * self.z)

    # -- multipliers of the NLP --------------------------------------------------------------
    def lam_x(self, grad=None, JTy=None):
        """Bound multipliers ``z_U - z_L``; a fixed variable's from stationarity (when ``grad``
        and ``J^T y`` are given)."""
        lx = self.bound_multipliers()[0]
        if grad is not None:
            lx = np.where(self.fixed, -(grad + JTy), lx)
        return lx

    def lam_g(self):
        return self.y.copy()

    def active_set(self) -> WorkingSet:
        """Bounds and row sides whose multiplier exceeds the slack (IPOPT's active-set guess)."""
        act = self.z > self.slack()
        side = np.zeros(self.n + self.m, np.int8)
        side[self.idx[act]] = -self.sgn[act].astype(np.int8)
        return WorkingSet(side[self.n:].copy(), side[:self.n].copy())

    # -- the step --------------------------------------------------------------------------
    def pair_steps(self, dx, ds):
        """The slack steps of the pairs."""
        return self.sgn * np.concatenate([dx, ds])[self.idx]

    def dual_steps(self, dx, ds, mu=None):
        mu = self.mu if mu is None else mu
        sl = self.slack()
        return mu / sl - self.z - self.z / sl * self.pair_steps(dx, ds)

    def fraction_to_boundary(self, dx, ds) -> float:
        return _fraction(self.slack(), self.pair_steps(dx, ds), self.tau)

    def dual_fraction(self, dz) -> float:
        return _fraction(self.z, dz, self.tau)

    def accept(self, x, s, alpha, dy, dz, alpha_z):
        self.x, self.s = x, s
        self.y = self.y + alpha * dy
        self.z = self.z + alpha_z * dz
        self.safeguard()

    def safeguard(self):
        """IPOPT's bound on the primal-dual deviation: ``z`` within ``[mu / (k s), k mu / s]``."""
        k, mu = self.kappa_sigma, self.mu
        sl = self.slack()
        self.z = np.clip(self.z, mu / (k * sl), k * mu / sl)

    def complementarity(self):
        """All products slack x multiplier."""
        return self.slack() * self.z

    def gap(self) -> float:
        """The duality gap ``sum(s z)``: about the barrier's bias of the objective."""
        return float(self.complementarity().sum())

    # -- optimality ------------------------------------------------------------------------
    def dual_residuals(self, grad, JTy):
        """``(stationarity in x, in s)``: ``grad f + J^T y - z_L + z_U`` and ``-y - v_L + v_U``."""
        bx, bs = self.bound_multipliers()
        return grad + JTy + bx, np.where(self.rows, -self.y + bs, 0.0)

    def errors(self, grad, JTy, g, mu: float):
        """``(total, stationarity, feasibility, complementarity)`` of the barrier problem with
        parameter ``mu`` (``mu = 0``: the NLP), IPOPT's scaling of the dual quantities."""
        rx, rs = self.dual_residuals(grad, JTy)
        c = self.residual_rows(g)
        zsum = float(np.abs(self.z).sum())
        nz = len(self.z)
        s_max = 100.0
        s_d = max(s_max, (np.abs(self.y).sum() + zsum) / max(1, self.m + nz)) / s_max
        s_c = max(s_max, zsum / max(1, nz)) / s_max
        stat = max(float(np.abs(rx[~self.fixed]).max(initial=0.0)), float(np.abs(rs).max(initial=0.0))) / s_d
        feas = float(np.abs(c).max(initial=0.0))
        comp = float(np.abs(self.complementarity() - mu).max(initial=0.0)) / s_c
        return max(stat, feas, comp), stat, feas, comp


def _fraction(v: np.ndarray, dv: np.ndarray, tau: float) -> float:
    """The largest step in (0, 1] keeping ``v + a dv >= (1 - tau) v``."""
    neg = dv < 0
    if not neg.any():
        return 1.0
    r = -v[neg] / dv[neg]
    return min(1.0, tau * float(r.min()))


class MuRule:
    """The barrier parameter.

    ``"monotone"``: IPOPT's monotone (Fiacco-McCormick) rule, ``mu <- max(mu_min, min(0.2 mu,
    mu^1.5))`` whenever the barrier problem is solved to ``10 mu``.  ``"adaptive"``: IPOPT's
    free mode with the quality-function oracle (Nocedal, Waechter & Waltz 2009): the step is
    affine in ``mu`` (one factorisation, two solves), ``mu = sigma mean(s z)`` with ``sigma`` in
    ``[1e-6, 100]`` minimising the linearised primal and dual infeasibility and the
    complementarity after the step (IPOPT's golden section in ``sigma``), at most 1000 times
    the first mean complementarity.  IPOPT's "obj-constr-filter" safeguard: an iterate makes
    progress when no earlier accepted one is better in both the objective and the violation
    (margin ``1e-5 min(1, KKT error)``); without progress the fixed mode takes over at
    ``mu = mean(s z)`` with the monotone rule, and hands back as soon as an iterate makes
    progress.  The fraction to the boundary is ``max(0.99, 1 - KKT error)`` in the free mode,
    ``max(0.99, 1 - mu)`` in the fixed mode."""

    def __init__(self, strategy: str, mu_min: float):
        self.free = strategy == "adaptive"
        self.adaptive = self.free
        self.mu_min = mu_min
        self.mu_max = None
        self.entries: list[tuple[float, float]] = []

    def _progress(self, f: float, theta: float, err: float) -> bool:
        margin = 1e-5 * min(1.0, err)
        return all(f + margin < fj or theta + margin < tj for fj, tj in self.entries)

    def update(self, bar, f: float, theta: float, err: float, barrier_error) -> None:
        """Before a step: the mode, the fixed mode's ``mu`` and the fraction to the boundary
        (the free mode's ``mu`` comes from the oracle once the step is known)."""
        if self.mu_max is None:
            cs = bar.complementarity()
            self.mu_max = 1e3 * float(cs.mean()) if cs.size else 1e5
        if self.adaptive:
            progress = self._progress(f, theta, err)
            if progress:
                self.entries.append((f, theta))
                self.free = True
            elif self.free:
                self.free = False
                cs = bar.complementarity()
                bar.mu = min(self.mu_max, max(self.mu_min, float(cs.mean()) if cs.size else self.mu_min))
                bar.tau = max(0.99, 1.0 - bar.mu)
                return
        if self.free:
            bar.tau = max(0.99, 1.0 - err)
            return
        while bar.mu > self.mu_min and barrier_error(bar.mu) <= 10.0 * bar.mu:
            bar.mu = max(self.mu_min, min(0.2 * bar.mu, bar.mu ** 1.5))
        bar.tau = max(0.99, 1.0 - bar.mu)


HEADER = (f"{'iter':>4} {'objective':>15} {'inf_pr':>9} {'kkt':>9} {'mu':>8} {'step':>9} "
          f"{'alpha':>8} {'delta':>8}")


class InteriorPhase:
    """The interior-point iterations (see the module docstring), with the crossover to the
    active-set phase: once ``mu <= crossover_mu``, an active-set iteration from
    :meth:`Barrier.active_set` is tried (working-set rounds only, no OSQP); when it solves the QP
    and its full step is accepted with a smaller KKT error, the active-set phase takes over."""

    def __init__(self, ctx, crossover: bool, warm: bool = False):
        self.ctx = ctx
        self.crossover = crossover
        self.warm = warm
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
        if self.warm:
            # IPOPT's warm start (ocpkit's Ipopt(warm_start=True)): the given multipliers, bound
            # push 1e-9, mu_init 1e-6
            bar = Barrier(ctx.lbx, ctx.ubx, ctx.lbg, ctx.ubg, p0.x, p0.g, p0.lam_g, float(o["warm_mu"]), p0.lam_x,
                          float(o["warm_push"]))
        else:
            bar = Barrier(ctx.lbx, ctx.ubx, ctx.lbg, ctx.ubg, p0.x, p0.g, p0.lam_g, float(o["mu_init"]))
        self.bar = bar
        # the barrier's bias of the objective is about the duality gap sum(s z), (number of
        # bounds) x mu (robot-arm, 8000 bounds: 2.9e-6 relative at mu = 2.5e-9): the solve ends
        # at KKT error <= tol once the gap is below 1e-7 |f| (or mu at its floor tol / 1000)
        mu_min = mu_final = tol * 1e-3
        x, s = bar.x, bar.s
        free_x = ~bar.fixed
        work_g = ~bar.free_rows
        rows = bar.rows
        f, g, grad, jv, hv = ev.all(x, bar.y)
        if not self.warm:
            # IPOPT's least-squares multipliers: min |grad f + J^T y - z|, dropped when above 1000
            y = self._least_squares_multipliers(bar, grad, jv, free_x, work_g)
            if y is not None and float(np.abs(y).max(initial=0.0)) <= 1e3:
                bar.y = y
                f, g, grad, jv, hv = ev.all(x, bar.y)
        ls = LineSearch("filter", float(np.abs(bar.residual_rows(g)).sum()))
        inertia = InertiaState()              # this phase's memory of the inertia correction
        mu_rule = MuRule(o["warm_mu_strategy"] if self.warm else o["mu_strategy"], mu_min)
        x_mu = float(o["crossover_mu"]) if self.crossover else -1.0
        JTy = kkt.jac_t_times(jv, bar.y)
        err, stat, prim, comp = bar.errors(grad, JTy, g, 0.0)
        while True:
            ctx.x, ctx.lam_g, ctx.lam_x = bar.x, bar.lam_g(), bar.lam_x(grad, JTy)
            self.last = (err, stat, prim, comp)
            if err <= tol and (bar.mu <= mu_final or bar.gap() <= 1e-7 * max(1.0, abs(f))):
                return "optimal", "converged", f"KKT error {err:.2e} <= tol {tol:g}"
            if ctx.it >= int(o["max_iter"]):
                return "max_iterations", "max_iter", f"iteration limit {o['max_iter']} reached (KKT error {err:.2e})"
            if ctx.out_of_time():
                return "max_time", "max_time", f"wall-time limit {o['max_wall_time']} s"
            mu_before = bar.mu
            mu_rule.update(bar, f, float(np.abs(bar.residual_rows(g)).sum()), err,
                           lambda mu: bar.errors(grad, JTy, g, mu)[0])
            if bar.mu <= x_mu and bar.mu not in self.tried:
                out = self._crossover(bar, Point(x, bar.lam_g(), bar.lam_x(grad, JTy), f, g, grad, jv, hv), err)
                if out is not None:
                    return out
            sx, ss = bar.sigmas()
            c = bar.residual_rows(g)
            ssafe = np.where(rows, ss, 1.0)
            row_diag = np.where(rows, 1.0 / ssafe, 0.0)
            st = kkt.factor(hv, jv, free_x, work_g, ctx.deadline, 0.0, sx, row_diag, inertia, working_set=False)
            if st != "ok":
                raise Stop("numerical_error", "no_inertia", f"interior-point KKT matrix: {st}")
            # the step is affine in mu: solution(mu) = sol0 + mu sol1 (one factorisation)
            bx, bs = bar.barrier_gradients(1.0)
            rx0 = np.where(free_x, grad + JTy, 0.0)
            rs0 = np.where(rows, -bar.y, 0.0)

            def rhs_for(cc, rx, rs):
                return np.concatenate([-rx, np.where(bar.eq, -cc, np.where(rows, -cc - rs / ssafe, 0.0))])

            def solve_for(cc, rx, rs):
                return kkt.solve(rhs_for(cc, rx, rs))

            sol = None
            if mu_rule.free:
                # both right-hand sides in one MUMPS call; the refinement on the combination
                r0 = rhs_for(c, rx0, rs0)
                r1 = rhs_for(np.zeros_like(c), np.where(free_x, bx, 0.0), np.where(rows, bs, 0.0))
                both = kkt.solve(np.column_stack([r0, r1]), refine=0)
                sol0, sol1 = both[:, 0], both[:, 1]
                bar.mu = min(mu_rule.mu_max, self._quality_mu(bar, sol0, sol1, grad, JTy, c, rs0, bs, ssafe, free_x,
                                                              work_g, mu_min))
                sol = kkt.refine(r0 + bar.mu * r1, sol0 + bar.mu * sol1)
            if bar.mu != mu_before:
                ls.reset()
            mu = bar.mu
            gbx, gbs = mu * bx, mu * bs
            rbx = np.where(free_x, grad + JTy + gbx, 0.0)
            rbs = np.where(rows, -bar.y + gbs, 0.0)

            def split(sol, rs):
                dx = np.where(free_x, sol[:n], 0.0)
                dy = np.where(work_g, sol[n:], 0.0)
                ds = np.where(rows, (dy - rs) / ssafe, 0.0)
                return dx, ds, dy

            def direction(cc):
                return split(solve_for(cc, rbx, rbs), rbs)

            dx, ds, dy = split(solve_for(c, rbx, rbs) if sol is None else sol, rbs)
            dz = bar.dual_steps(dx, ds)
            a_max = bar.fraction_to_boundary(dx, ds)
            a_z = bar.dual_fraction(dz)
            phi0 = f + bar.barrier_value(x, s)
            th0 = float(np.abs(c).sum())
            gd = float((grad + gbx) @ dx + gbs @ ds)

            def residual(gt, st_):
                return np.where(bar.eq, gt - bar.lg, np.where(rows, gt - st_, 0.0))

            def evaluate(v):
                bv = bar.barrier_value(v[:n], v[n:])
                if not np.isfinite(bv):
                    return False          # outside the relaxed bounds (rounding): rejected, no NaN
                r = ctx.fg(v[:n])
                if r is None:
                    return None
                return r[0] + bv, r[1], float(np.abs(residual(r[1], v[n:])).sum())

            def soc(gt):
                dx2, ds2, _ = direction(a_max * c + residual(gt, s + a_max * ds))
                a2 = bar.fraction_to_boundary(dx2, ds2)
                return np.concatenate([x + a2 * dx2, s + a2 * ds2])

            trial = ls.search(np.concatenate([x, s]), np.concatenate([dx, ds]), phi0, th0, gd, 0.0, 0.0, 0.0,
                              evaluate, soc if o["soc"] else None, lambda v: v, alpha0=a_max, fallback=False)
            if trial is None:
                if ls.nan_hit:
                    raise Stop("numerical_error", "nan_in_line_search",
                               f"the interior-point line search met NaN/inf in f or g (KKT error {err:.2e}, "
                               f"mu {bar.mu:.1e}): the iterates press against the functions' domain")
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

    def _crossover(self, bar, p, err):
        """One exact active-set step from the barrier's active set; taken when the QP is solved
        without inertia correction (an isolated local solution: on flat, singular arcs the
        barrier's curvature is what makes the steps well posed) and the full step cuts the KKT
        error tenfold.  ``("switch", ...)`` or None."""
        from .active_set import ActiveSetPhase

        ctx = self.ctx
        self.tried.add(bar.mu)
        phase = ActiveSetPhase(ctx, ctx.theta(p.g))
        out = phase.iteration(p, bar.active_set(), allow_osqp=False, require_full=True)
        e_new = None if out is None else ctx.kkt_error(out[0])
        if _DEBUG:
            print(f"    crossover at mu={bar.mu:.1e}: {'no step' if out is None else f'delta={out[2][2]:.1e} kkt {err:.2e} -> {e_new[0]:.2e}'}")
        if out is not None and out[2][2] == 0.0 and e_new[0] <= 0.1 * err:
            phase.report(out[0], e_new[0], e_new[2], out[2])
            return "switch", (out[0], out[1], phase), None
        return None

    def _quality_mu(self, bar, sol0, sol1, grad, JTy, c, rs0, bs, ssafe, free_x, work_g, mu_min):
        """The quality-function oracle (:class:`MuRule`)."""
        n = self.ctx.n
        sl, z = bar.slack(), bar.z
        cs = sl * z
        if cs.size == 0:
            return mu_min
        avg = float(cs.mean())
        rows = bar.rows
        rx, rs = bar.dual_residuals(grad, JTy)
        rd = np.concatenate([rx[free_x], rs[rows]])
        dual2, prim2 = float(rd @ rd) / max(1, rd.size), float(c @ c) / max(1, c.size)
        # the pair slack steps and the dual steps are affine in mu as well
        sol0x, sol1x = np.where(free_x, sol0[:n], 0.0), np.where(free_x, sol1[:n], 0.0)
        y0, y1 = np.where(work_g, sol0[n:], 0.0), np.where(work_g, sol1[n:], 0.0)
        ds0 = np.where(rows, (y0 - rs0) / ssafe, 0.0)
        ds1 = np.where(rows, (y1 - bs) / ssafe, 0.0)
        p0, p1 = bar.pair_steps(sol0x, ds0), bar.pair_steps(sol1x, ds1)
        w = z / sl
        dz0, dz1 = -z - w * p0, 1.0 / sl - w * p1

        def q(sigma: float) -> float:
            """The quality function at ``sigma``."""
            mu = sigma * avg
            dp = p0 + mu * p1
            dz = dz0 + mu * dz1
            ap = _fraction(sl, dp, bar.tau)
            ad = _fraction(z, dz, bar.tau)
            prod = (sl + ap * dp) * (z + ad * dz)
            return (1 - ad) ** 2 * dual2 + (1 - ap) ** 2 * prim2 + float(prod @ prod) / prod.size

        # IPOPT's search: which side of sigma = 1 the minimum lies on, then a golden section in
        # sigma (at most 8 steps, to 1e-2 of the interval's top)
        lo, hi = (1e-6, 1.0) if q(1.0 - 1e-4) < q(1.0) else (1.0, 100.0)
        gr = 0.5 * (np.sqrt(5.0) - 1.0)
        a, b = hi - gr * (hi - lo), lo + gr * (hi - lo)
        qa, qb = q(a), q(b)
        for _ in range(8):
            if hi - lo <= 1e-2 * hi:
                break
            if qa <= qb:
                hi, b, qb = b, a, qa
                a = hi - gr * (hi - lo)
                qa = q(a)
            else:
                lo, a, qa = a, b, qb
                b = lo + gr * (hi - lo)
                qb = q(b)
        sigma = a if qa <= qb else b
        return max(mu_min, sigma * avg)

    def _least_squares_multipliers(self, bar, grad, jv, free_x, work_g):
        kkt = self.ctx.kkt
        n = self.ctx.n
        st = kkt.factor(np.zeros(len(kkt.h_rows)), jv, free_x, work_g, self.ctx.deadline, 0.0, 1.0, None,
                        InertiaState())
        if st != "ok":
            return None
        r = np.where(free_x, grad + bar.bound_multipliers()[0], 0.0)
        sol = kkt.solve(np.concatenate([-r, np.zeros(self.ctx.m)]))
        return np.where(work_g, sol[n:], 0.0)
