"""Small problems with analytic optima, shared by the tests."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

import ocp


class LinearQuadratic(ocp.OptimalControlProblem):
    """x' = u, J = 1/2 int_0^1 x^2 + u^2, x(0) = 1: x = cosh(1-t)/cosh(1), J = tanh(1)/2."""

    name = "lq"
    states = [ocp.Variable("x")]
    controls = [ocp.Variable("u")]
    initial = {"x": 1.0}
    tf = 1.0
    optimum = math.tanh(1.0) / 2

    def dynamics(self, x, u, t, p):
        return u[0]

    def running_cost(self, x, u, t, p):
        return 0.5 * (x[0] ** 2 + u[0] ** 2)

    @staticmethod
    def exact(t):
        t = np.asarray(t)
        return {"x": np.cosh(1 - t) / np.cosh(1), "u": -np.sinh(1 - t) / np.cosh(1),
                "lambda": np.sinh(1 - t) / np.cosh(1)}


class Brachistochrone(ocp.OptimalControlProblem):
    """Variant 2a of benchmark-problems.md: (0,0) -> (2,2), g = 9.8, tf* = 0.824759143157."""

    name = "brachistochrone-2a"
    states = [ocp.Variable("x", 0, 20), ocp.Variable("y", 0, 20), ocp.Variable("v", 0, 20)]
    controls = [ocp.Variable("theta", 0, math.pi)]
    initial = {"x": 0.0, "y": 0.0, "v": 0.0}
    final = {"x": 2.0, "y": 2.0}
    tf = ocp.FreeTime(lower=0.0, upper=10.0, guess=1.0)
    optimum = 0.824759143157

    def dynamics(self, x, u, t, p):
        return ca.vertcat(x[2] * ca.sin(u[0]), x[2] * ca.cos(u[0]), 9.8 * ca.cos(u[0]))

    def terminal_cost(self, t0, x0, tf, xf, p):
        return tf


class BrysonDenham(ocp.OptimalControlProblem):
    """State-constrained double integrator, x <= l: J* = 4/(9l) for l <= 1/6."""

    name = "bryson-denham-test"
    controls = [ocp.Variable("u")]
    initial = {"x": 0.0, "v": 1.0}
    final = {"x": 0.0, "v": -1.0}
    tf = 1.0

    def __init__(self, l: float = 1.0 / 9.0):
        self.l = l
        self.states = [ocp.Variable("x", upper=l), ocp.Variable("v")]
        self.optimum = 4.0 / (9.0 * l)

    def dynamics(self, x, u, t, p):
        return ca.vertcat(x[1], u[0])

    def running_cost(self, x, u, t, p):
        return 0.5 * u[0] ** 2


class ShiftedTime(ocp.OptimalControlProblem):
    """t0 = 1, tf = 2, x' = t u, x(1) = 0, x(2) = 1, J = 1/2 int u^2: u = 3t/7, J = 3/14."""

    name = "shifted-time"
    states = [ocp.Variable("x")]
    controls = [ocp.Variable("u")]
    initial = {"x": 0.0}
    final = {"x": 1.0}
    t0 = 1.0
    tf = 2.0
    optimum = 3.0 / 14.0

    def dynamics(self, x, u, t, p):
        return t * u[0]

    def running_cost(self, x, u, t, p):
        return 0.5 * u[0] ** 2

    @staticmethod
    def exact(t):
        t = np.asarray(t)
        return {"x": (t ** 3 - 1) / 7, "u": 3 * t / 7}


class DoubleIntegratorMinTime(ocp.OptimalControlProblem):
    """Rest-to-rest 0 -> 1 with |u| <= 1 in minimum time: bang-bang, tf* = 2, switch at 1."""

    name = "double-integrator-test"
    states = [ocp.Variable("x", lower=-10, upper=10), ocp.Variable("v")]
    controls = [ocp.Variable("u", lower=-1, upper=1)]
    initial = {"x": 0.0, "v": 0.0}
    final = {"x": 1.0, "v": 0.0}
    tf = ocp.FreeTime(lower=0.5, upper=10.0, guess=3.0)
    optimum = 2.0

    def dynamics(self, x, u, t, p):
        return ca.vertcat(x[1], u[0])

    def terminal_cost(self, t0, x0, tf, xf, p):
        return tf


class FreeInitialTime(ocp.OptimalControlProblem):
    """Free t0 and tf with a static parameter: x' = a u, min (tf - t0) + 1/2 int u^2 ... kept simple:
    double integrator that must end at t = 5 (fixed tf) starting at a free t0 in [0, 4] with |u| <= 1:
    the latest start is t0 = 3 (duration 2)."""

    name = "free-initial-time"
    states = [ocp.Variable("x"), ocp.Variable("v")]
    controls = [ocp.Variable("u", lower=-1, upper=1)]
    initial = {"x": 0.0, "v": 0.0}
    final = {"x": 1.0, "v": 0.0}
    t0 = ocp.FreeTime(lower=0.0, upper=4.0, guess=1.0)
    tf = 5.0
    optimum = -3.0

    def dynamics(self, x, u, t, p):
        return ca.vertcat(x[1], u[0])

    def terminal_cost(self, t0, x0, tf, xf, p):
        return -t0
