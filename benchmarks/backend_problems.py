"""Small problems with known optima used to compare NLP backends.

Used by ``tests/test_backend_slsqp_sqp.py`` and ``benchmarks/backends.py``.
They are defined here (not in ``problems/``) because they are fixtures of the
backend comparison; the project's problem library may hold its own versions.
"""

from __future__ import annotations

import math

import casadi as ca

import ocp


class LinearQuadratic(ocp.OptimalControlProblem):
    """x' = u, J = 1/2 int_0^1 (x^2 + u^2) dt, x(0) = 1, x(1) free; J* = tanh(1)/2."""

    name = "lq"
    states = [ocp.Variable("x")]
    controls = [ocp.Variable("u")]
    initial = {"x": 1.0}
    tf = 1.0
    published_optimum = 0.5 * math.tanh(1.0)

    def dynamics(self, x, u, t, p):
        return u[0]

    def running_cost(self, x, u, t, p):
        return 0.5 * (x[0] ** 2 + u[0] ** 2)


class Brachistochrone(ocp.OptimalControlProblem):
    """Brachistochrone to (2, 2), g = 9.8, y downward (benchmark-problems.md 2a); tf* = 0.824759143157."""

    name = "brachistochrone"
    states = [ocp.Variable("x", 0, 20), ocp.Variable("y", 0, 20), ocp.Variable("v", 0, 20)]
    controls = [ocp.Variable("theta", 0, 2 * math.pi, guess=1.0)]
    initial = {"x": 0.0, "y": 0.0, "v": 0.0}
    final = {"x": 2.0, "y": 2.0}
    tf = ocp.FreeTime(lower=0.0, upper=10.0, guess=1.0)
    published_optimum = 0.824759143157

    def dynamics(self, x, u, t, p):
        v, th = x[2], u[0]
        return ca.vertcat(v * ca.sin(th), v * ca.cos(th), 9.8 * ca.cos(th))

    def terminal_cost(self, t0, x0, tf, xf, p):
        return tf

    def guess(self):
        """Straight line at the energy-conserving final speed (v = 0 everywhere is a saddle)."""
        return {"t": [0.0, 1.0], "tf": 1.0,
                "states": {"x": [0.0, 2.0], "y": [0.0, 2.0], "v": [0.0, math.sqrt(2 * 9.8 * 2.0)]},
                "controls": {"theta": 1.0}}


class BrysonDenham(ocp.OptimalControlProblem):
    """Bryson-Denham, x <= l = 1/9, J = 1/2 int u^2; J* = 4/(9 l) = 4 (benchmark-problems.md 1)."""

    name = "bryson-denham"
    states = [ocp.Variable("x", -math.inf, 1.0 / 9.0), ocp.Variable("v")]
    controls = [ocp.Variable("u")]
    initial = {"x": 0.0, "v": 1.0}
    final = {"x": 0.0, "v": -1.0}
    tf = 1.0
    published_optimum = 4.0

    def dynamics(self, x, u, t, p):
        return ca.vertcat(x[1], u[0])

    def running_cost(self, x, u, t, p):
        return 0.5 * u[0] ** 2


class InfeasibleTransfer(ocp.OptimalControlProblem):
    """x' = u, |u| <= 1, x(0) = 0, x(1) = 5: no control reaches the target (infeasible)."""

    name = "infeasible-transfer"
    states = [ocp.Variable("x")]
    controls = [ocp.Variable("u", -1.0, 1.0)]
    initial = {"x": 0.0}
    final = {"x": 5.0}
    tf = 1.0

    def dynamics(self, x, u, t, p):
        return u[0]

    def running_cost(self, x, u, t, p):
        return 0.5 * u[0] ** 2


class SqrtDrain(ocp.OptimalControlProblem):
    """A problem whose iterates run into sqrt of a negative state (NaN from the dynamics).

    x' = u, y' = sqrt(x), x(0) = 1, |u| <= 4, minimise x(1) + 1e-3 y(1).  The guess
    (x = 1) is finite; minimising x(1) drives the iterates towards x < 0 where the
    dynamics of y are NaN.
    """

    name = "sqrt-drain"
    states = [ocp.Variable("x"), ocp.Variable("y")]
    controls = [ocp.Variable("u", -4.0, 4.0, guess=0.0)]
    initial = {"x": 1.0, "y": 0.0}
    tf = 1.0

    def dynamics(self, x, u, t, p):
        return ca.vertcat(u[0], ca.sqrt(x[0]))

    def terminal_cost(self, t0, x0, tf, xf, p):
        return xf[0] + 1e-3 * xf[1]


PROBLEMS = {"lq": LinearQuadratic, "brachistochrone": Brachistochrone, "bryson-denham": BrysonDenham}
