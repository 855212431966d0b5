"""Problems of the fault-injection tests (tests/test_fault_injection.py).

* ``CartesianPendulum``: a unit pendulum in Cartesian coordinates swung up from hanging to
  upright in T = 2 s with minimum int u^2 dt; the dynamics keep x^2 + y^2 = 1 and x vx + y vy = 0
  (exactly, not in the discretisation), and all four final states are fixed, so two final
  conditions are (nearly) dependent.  On LG 10 x 10 from the guess along the circle, IPOPT stops
  ``Solved_To_Acceptable_Level`` with dual infeasibility 1.08e5 (measured; J = 68.108).
* ``KilledWorker``: building its dynamics kills its own process with SIGKILL (a bench worker
  killed from outside).
* ``NaNAtStart``: its dynamics' derivative is infinite at the guess (sqrt at 0), so IPOPT stops at
  iteration 0 with ``Invalid_Number_Detected``; the objective is tf, whose guess is 3.
"""

from __future__ import annotations

import math
import os
import signal

import casadi as ca
import numpy as np

import ocp


class CartesianPendulum(ocp.OptimalControlProblem):
    """Pendulum swing-up in x, y, vx, vy with a torque-like control u; all final states fixed."""

    name = "cartesian-pendulum"
    tf = 2.0
    states = [ocp.Variable("x"), ocp.Variable("y"), ocp.Variable("vx"), ocp.Variable("vy")]
    controls = [ocp.Variable("u")]
    initial = {"x": 0.0, "y": -1.0, "vx": 0.0, "vy": 0.0}
    final = {"x": 0.0, "y": 1.0, "vx": 0.0, "vy": 0.0}

    def dynamics(self, x, u, t, p):
        X, Y, VX, VY = x[0], x[1], x[2], x[3]
        omega = X * VY - Y * VX                    # angular velocity (unit length)
        alpha = -9.81 * X + u[0]                   # angular acceleration
        return ca.vertcat(VX, VY, -alpha * Y - omega ** 2 * X, alpha * X - omega ** 2 * Y)

    def running_cost(self, x, u, t, p):
        return u[0] ** 2

    def guess(self):
        t = np.linspace(0.0, self.tf, 21)
        th, w = math.pi * t / self.tf, math.pi / self.tf
        return {"t": t, "states": {"x": np.sin(th), "y": -np.cos(th), "vx": w * np.cos(th), "vy": w * np.sin(th)},
                "controls": {"u": 1.0}}


class KilledWorker(ocp.OptimalControlProblem):
    """A bench case whose worker is killed (SIGKILL) while it builds the dynamics."""

    name = "killed-worker"
    states = [ocp.Variable("x", -5, 5)]
    controls = [ocp.Variable("u", -5, 5)]
    initial = {"x": 1.0}
    tf = 1.0

    def dynamics(self, x, u, t, p):
        os.kill(os.getpid(), signal.SIGKILL)
        return u[0]

    def running_cost(self, x, u, t, p):
        return u[0] ** 2


class NaNAtStart(ocp.OptimalControlProblem):
    """Minimum-time double integrator with sqrt(v) in the dynamics: infinite derivative at v = 0."""

    name = "nan-at-start"
    states = [ocp.Variable("x", -10, 10), ocp.Variable("v")]
    controls = [ocp.Variable("u", -1, 1)]
    initial = {"x": 0.0, "v": 0.0}
    final = {"x": 1.0, "v": 0.0}
    tf = ocp.FreeTime(lower=0.5, upper=10.0, guess=3.0)

    def dynamics(self, x, u, t, p):
        return ca.vertcat(x[1], u[0] + ca.sqrt(x[1]))

    def terminal_cost(self, t0, x0, tf, xf, p):
        return tf
