"""Problems with known solutions for the transcription tests and benchmarks.

* :class:`LinearQuadratic` -- x' = u, J = 1/2 int_0^1 x^2 + u^2, x(0) = 1:
  x = cosh(1-t)/cosh(1), u = -sinh(1-t)/cosh(1), lambda = sinh(1-t)/cosh(1),
  J = tanh(1)/2 (Hamiltonian H = 1/2 (x^2 + u^2) + lambda u).
* :class:`Brachistochrone` -- benchmark-problems.md 2a: to (2, 2), g = 9.8,
  tf = 0.8247591431566251 (cycloid), Lagrange form J = int 1 dt so that the
  Hamiltonian of this autonomous free-final-time problem is 0.
* :class:`BrysonDenham` -- l = 1/9, J = 4 exactly (state constraint x <= l).
* :class:`LinearQuadraticBounded` -- the LQ problem with the path constraint
  u >= -1/2: constrained arc [0, t1], analytic path multiplier mu(t).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

import ocp


class LinearQuadratic(ocp.OptimalControlProblem):
    """x' = u, J = 1/2 int x^2 + u^2, x(0) = 1, tf = 1."""

    name = "lq"
    states = [ocp.Variable("x")]
    controls = [ocp.Variable("u")]
    initial = {"x": 1.0}
    t0, tf = 0.0, 1.0
    J = math.tanh(1.0) / 2.0

    def dynamics(self, x, u, t, p):
        return u[0]

    def running_cost(self, x, u, t, p):
        return 0.5 * (x[0] ** 2 + u[0] ** 2)

    @staticmethod
    def exact(t):
        t = np.asarray(t, float)
        c = math.cosh(1.0)
        return {"x": np.cosh(1 - t) / c, "u": -np.sinh(1 - t) / c, "lam": np.sinh(1 - t) / c}


# (phi - sin phi)/(1 - cos phi) = 1, k = 2/(1 - cos phi), tf = phi sqrt(k/g), 30 digits (mpmath)
BRACH_PHI = 2.412011143913525
BRACH_K = 1.145834075063501
BRACH_TF = 0.8247591431566251


class Brachistochrone(ocp.OptimalControlProblem):
    """Brachistochrone to (2, 2) with y downward, g = 9.8, minimum time (Lagrange form)."""

    name = "brachistochrone"
    g = 9.8
    states = [ocp.Variable("x", 0, 20), ocp.Variable("y", 0, 20), ocp.Variable("v", 0, 20)]
    controls = [ocp.Variable("theta", 0, math.pi, guess=1.0)]
    initial = {"x": 0.0, "y": 0.0, "v": 0.0}
    final = {"x": 2.0, "y": 2.0}
    tf = ocp.FreeTime(lower=0.1, upper=10.0, guess=1.0)
    J = BRACH_TF

    def dynamics(self, x, u, t, p):
        return ca.vertcat(x[2] * ca.sin(u[0]), x[2] * ca.cos(u[0]), self.g * ca.cos(u[0]))

    def running_cost(self, x, u, t, p):
        return 1.0

    @staticmethod
    def exact(t):
        """Cycloid x = k(phi - sin phi), y = k(1 - cos phi), phi = t sqrt(g/k), theta = phi/2.

        Costates of H = 1 + lam^T f (H = 0): lam_x = -sin(theta_f)/v_f,
        lam_y = -cos(theta_f)/v_f (constant, from H = H_theta = 0 at tf where
        lam_v = 0) and lam_v = -sin(theta_f - theta)/(g sin theta_f).
        """
        g = 9.8
        t = np.asarray(t, float)
        phi = t * math.sqrt(g / BRACH_K)
        thf = BRACH_PHI / 2.0
        vf = 2.0 * math.sqrt(g * BRACH_K) * math.sin(thf)
        one = np.ones_like(t)
        return {"x": BRACH_K * (phi - np.sin(phi)), "y": BRACH_K * (1 - np.cos(phi)),
                "v": 2.0 * math.sqrt(g * BRACH_K) * np.sin(phi / 2), "theta": phi / 2,
                "lam_x": -math.sin(thf) / vf * one, "lam_y": -math.cos(thf) / vf * one,
                "lam_v": -np.sin(thf - phi / 2) / (g * math.sin(thf))}


class BrachistochroneLooseBounds(Brachistochrone):
    """The brachistochrone with bounds that stay inactive (|x|, |y|, |v| <= 20).

    The benchmark's x, y, v >= 0 are nearly active at the first nodes (x ~ t^3),
    where the interior-point barrier leaves bound multipliers of ~mu / x that
    perturb the costate estimates (1.7e-7 for lambda_x with LG N = 20); with
    these bounds the estimates are at rounding level.
    """

    states = [ocp.Variable("x", -20, 20), ocp.Variable("y", -20, 20), ocp.Variable("v", -20, 20)]


class BrysonDenham(ocp.OptimalControlProblem):
    """Bryson-Denham with l = 1/9: J* = 4 (Bryson & Ho 3.11)."""

    name = "bryson-denham"
    l = 1.0 / 9.0
    states = [ocp.Variable("x", -10, 1.0 / 9.0), ocp.Variable("v", -10, 10)]
    controls = [ocp.Variable("u", -20, 20)]
    initial = {"x": 0.0, "v": 1.0}
    final = {"x": 0.0, "v": -1.0}
    t0, tf = 0.0, 1.0
    J = 4.0

    def dynamics(self, x, u, t, p):
        return ca.vertcat(x[1], u[0])

    def running_cost(self, x, u, t, p):
        return 0.5 * u[0] ** 2


def _lqb_arc():
    from scipy.optimize import brentq

    t1 = brentq(lambda s: math.tanh(1 - s) - 0.5 / (1 - 0.5 * s), 0.0, 0.9, xtol=1e-15)
    return t1, 0.5 / math.sinh(1 - t1)


class LinearQuadraticBounded(LinearQuadratic):
    """x' = u, J = 1/2 int x^2 + u^2, x(0) = 1, tf = 1, path constraint u >= -1/2.

    On [0, t1] (tanh(1 - t1) = 1/2 / (1 - t1/2), t1 = 0.31629) u = -1/2 and
    x = 1 - t/2; on [t1, 1] x = A cosh(1-t), u = -A sinh(1-t) = -lambda,
    A = 1/2 / sinh(1 - t1).  With H = L + lambda u + mu u, H_u = 0 gives the
    multiplier mu = -(lambda + u) = -((t1 - t) - (t1^2 - t^2)/4) <= 0 on the
    arc (lambda' = -x, lambda(t1) = 1/2), 0 after it.
    """

    name = "lq-bounded"
    t1, A = _lqb_arc()
    J = 0.5 * (t1 - t1 ** 2 / 2 + t1 ** 3 / 12) + 0.125 * t1 + 0.25 * A ** 2 * math.sinh(2 * (1 - t1))

    def path_constraints(self, x, u, t, p):
        return [(u[0], -0.5, math.inf)]

    @classmethod
    def exact(cls, t):
        t = np.asarray(t, float)
        t1, A = cls.t1, cls.A
        on = t <= t1
        x = np.where(on, 1 - 0.5 * t, A * np.cosh(1 - t))
        lam = np.where(on, 0.5 + (t1 - t) - 0.25 * (t1 ** 2 - t ** 2), A * np.sinh(1 - t))
        u = np.where(on, -0.5, -A * np.sinh(1 - t))
        mu = np.where(on, -((t1 - t) - 0.25 * (t1 ** 2 - t ** 2)), 0.0)
        return {"x": x, "u": u, "lam": lam, "mu": mu}
