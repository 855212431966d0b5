"""Globalisation of the SQP step: the filter line search (default) and the l1 merit.

``"filter"``: the filter of Waechter & Biegler (2006, IPOPT's), with the objective ``f``
and the l1 violation ``theta`` of the rows (the iterates keep the variable bounds): a trial
point is acceptable when the filter does not dominate it and, under the switching condition
``alpha (-grad^T d)^s_phi > delta theta^s_theta`` with ``theta <= theta_min``, when it satisfies
the Armijo condition on ``f`` (an *f-step*, which leaves the filter unchanged); otherwise when it
reduces ``theta`` or ``f`` by a margin (the filter is then augmented).  ``"merit"``: Armijo
backtracking on ``phi = f + nu theta`` with the penalty ``nu`` kept above the multipliers.
Both try a second-order correction (:class:`LineSearch` gets it as a callback) when the full
step is rejected; the filter search falls back to the merit search when the filter rejects
every step length (this method has no feasibility restoration phase of its own).

NaN/inf at a trial point is a rejected step length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np


@dataclass
class Trial:
    x: np.ndarray
    f: float
    g: np.ndarray
    theta: float
    alpha: float
    soc: bool = False
    f_step: bool = False


class LineSearch:
    """Filter (or merit) line search state kept over the iterations (the filter, ``nu``)."""

    gamma_theta, gamma_phi, eta = 1e-5, 1e-8, 1e-4
    s_theta, s_phi, delta_sw = 1.1, 2.3, 1.0

    def __init__(self, mode: str, theta0: float):
        self.mode = mode
        self.theta_max = 1e4 * max(1.0, theta0)
        self.theta_min = 1e-4 * max(1.0, theta0)
        self.filter: list[tuple[float, float]] = []
        self.nu = 1.0
        self.nan_hit = False

    # -- acceptance tests --------------------------------------------------------------------
    def _filter_ok(self, theta: float, f: float) -> bool:
        if theta > self.theta_max:
            return False
        return all(theta < tj or f < fj for tj, fj in self.filter)

    def _accept_filter(self, f0, th0, gd, ft, tht, alpha) -> tuple[bool, bool]:
        """(accepted, f-step) of a trial point under the filter rules."""
        if not self._filter_ok(tht, ft):
            return False, False
        switching = gd < 0 and alpha * (-gd) ** self.s_phi > self.delta_sw * th0 ** self.s_theta
        if switching and th0 <= self.theta_min:
            return ft <= f0 + self.eta * alpha * gd + 1e-14 * abs(f0), True
        return (tht <= (1 - self.gamma_theta) * th0 or ft <= f0 - self.gamma_phi * th0), False

    def _accept_merit(self, f0, th0, D, ft, tht, alpha) -> bool:
        phi0 = f0 + self.nu * th0
        return ft + self.nu * tht <= phi0 + self.eta * alpha * D + 1e-14 * abs(phi0)

    def alpha_min(self, th0: float, gd: float) -> float:
        """IPOPT's smallest step length before the search gives up (times ``alpha_min_frac``)."""
        if gd < 0:
            a = min(self.gamma_theta, self.gamma_phi * th0 / -gd)
            if th0 <= self.theta_min:
                a = min(a, self.delta_sw * th0 ** self.s_theta / (-gd) ** self.s_phi)
        else:
            a = self.gamma_theta
        return max(0.05 * a, 1e-14)

    # -- the search ------------------------------------------------------------------------
    def reset(self) -> None:
        """An empty filter (a new barrier problem)."""
        self.filter = []

    def search(self, x: np.ndarray, d: np.ndarray, f0: float, th0: float, gd: float, dHd: float,
               lin_theta: float, y_max: float, evaluate: Callable, soc: Callable | None,
               clip: Callable, alpha0: float = 1.0, fallback: bool = True,
               reduce_theta: bool = False) -> Trial | None:
        """A trial point the globalisation accepts, or None.

        ``evaluate(x) -> (f, g, theta)`` (None for NaN/inf, False for a point rejected for
        another reason), ``soc(g_trial) -> x_corrected``
        (or None), ``lin_theta`` the violation of the linearised rows after the step (0 for a
        consistent QP), ``y_max`` the largest multiplier (for ``nu``), ``clip`` projects onto the
        bounds, ``alpha0`` the first step length (the fraction to the boundary), ``fallback``
        the merit search after a failed filter search; ``reduce_theta`` asks every accepted
        point to reduce the violation (a restoration step).
        """
        self.nan_hit = False
        # the merit's penalty and model decrease (also for the filter's fallback)
        nu_req = y_max * 1.1 + 1e-8
        if nu_req > self.nu:
            self.nu = max(nu_req, 1.5 * self.nu)
        D = gd - self.nu * (th0 - lin_theta)
        if D > 0:
            D = -max(1e-12, 0.5 * max(dHd, 0.0))
        modes = (["filter", "merit"] if fallback else ["filter"]) if self.mode == "filter" else ["merit"]
        for mode in modes:
            alpha = alpha0
            amin = self.alpha_min(th0, gd) if mode == "filter" else 1e-12
            while alpha >= amin:
                xt = clip(x + alpha * d)
                ev = evaluate(xt)
                if ev is None or ev is False:       # None: NaN/inf; False: rejected otherwise
                    self.nan_hit = self.nan_hit or ev is None
                    alpha *= 0.5
                    continue
                ft, gt, tht = ev
                if mode == "filter":
                    ok, fstep = self._accept_filter(f0, th0, gd, ft, tht, alpha)
                else:
                    ok, fstep = self._accept_merit(f0, th0, D, ft, tht, alpha), True
                if reduce_theta and tht >= th0:
                    ok = False
                if ok:
                    return self._accepted(Trial(xt, ft, gt, tht, alpha, False, fstep), mode, f0, th0)
                if alpha == alpha0 and soc is not None and tht >= th0 * (1 - 1e-12):
                    xs = soc(gt)
                    if xs is not None:
                        ev2 = evaluate(xs)
                        if ev2 is not None and ev2 is not False:
                            fs, gs, ths = ev2
                            if mode == "filter":
                                ok, fstep = self._accept_filter(f0, th0, gd, fs, ths, alpha0)
                            else:
                                ok, fstep = self._accept_merit(f0, th0, D, fs, ths, alpha0), True
                            if ok:
                                return self._accepted(Trial(xs, fs, gs, ths, alpha0, True, fstep), mode, f0, th0)
                alpha *= 0.5
        return None

    def _accepted(self, t: Trial, mode: str, f0: float, th0: float) -> Trial:
        if mode == "filter" and not t.f_step:
            self.filter.append(((1 - self.gamma_theta) * th0, f0 - self.gamma_phi * th0))
        return t


def l1_violation(g: np.ndarray, lbg: np.ndarray, ubg: np.ndarray) -> float:
    return float(np.sum(np.maximum(0.0, np.maximum(lbg - g, g - ubg))))


def finite_or_none(f: float, g: np.ndarray) -> bool:
    return math.isfinite(f) and bool(np.all(np.isfinite(g)))
