"""Small problems for the bench tests (registered at run time, imported by the workers by target).

* ``BenchDoubleIntegrator``: minimum-time rest-to-rest double integrator,
  |u| <= 1, 0 -> 1: tf* = 2 (bang-bang, analytic).
* ``BenchLQ``: x' = u, x(0) = 1, J = 1/2 int_0^1 (x^2 + u^2) dt, x(1) free:
  J* = tanh(1)/2 (Riccati, analytic); smooth, so the LG transcription converges spectrally.
* ``SleepingProblem``: its dynamics sleep (a hang at build time) -> the timeout ends it.
* ``CrashingProblem``: its dynamics end the process abruptly -> recorded as crashed.
* ``RaisingProblem``: its dynamics raise -> recorded as error.
"""

from __future__ import annotations

import math
import os
import time

import casadi as ca

import ocp


class BenchDoubleIntegrator(ocp.OptimalControlProblem):
    """Minimum-time double integrator, rest to rest over distance 1 (tf* = 2)."""

    name = "bench-double-integrator"
    states = [ocp.Variable("x", -10, 10), ocp.Variable("v", -10, 10)]
    controls = [ocp.Variable("u", -1, 1)]
    initial = {"x": 0.0, "v": 0.0}
    final = {"x": 1.0, "v": 0.0}
    tf = ocp.FreeTime(lower=0.5, upper=10.0, guess=3.0)
    published_optimum = 2.0
    published_final_time = 2.0
    tolerance = 1e-2

    def dynamics(self, x, u, t, p):
        return ca.vertcat(x[1], u[0])

    def terminal_cost(self, t0, x0, tf, xf, p):
        return tf


class BenchLQ(ocp.OptimalControlProblem):
    """Scalar LQ regulator, J* = tanh(1)/2."""

    name = "bench-lq"
    states = [ocp.Variable("x", -5, 5)]
    controls = [ocp.Variable("u", -5, 5)]
    initial = {"x": 1.0}
    tf = 1.0
    published_optimum = 0.5 * math.tanh(1.0)
    tolerance = 1e-8

    def __init__(self, weight: float = 1.0):
        self._settings = {"weight": weight}
        self.weight = float(weight)
        # J* = sqrt(w) tanh(sqrt(w)) / 2 for L = (w x^2 + u^2) / 2
        r = math.sqrt(self.weight)
        self.published_optimum = 0.5 * r * math.tanh(r)

    def dynamics(self, x, u, t, p):
        return u[0]

    def running_cost(self, x, u, t, p):
        return 0.5 * (self.weight * x[0] ** 2 + u[0] ** 2)


class SleepingProblem(BenchLQ):
    """Hangs: building its dynamics sleeps for ``seconds``."""

    name = "bench-sleep"

    def __init__(self, seconds: float = 600.0):
        super().__init__()
        self.seconds = float(seconds)

    def dynamics(self, x, u, t, p):
        time.sleep(self.seconds)
        return u[0]


class CrashingProblem(BenchLQ):
    """Crashes: building its dynamics ends the process without cleanup."""

    name = "bench-crash"

    def dynamics(self, x, u, t, p):
        os._exit(3)


class RaisingProblem(BenchLQ):
    """Raises an ordinary exception while building its dynamics."""

    name = "bench-raise"

    def dynamics(self, x, u, t, p):
        raise RuntimeError("deliberate failure in dynamics")


ALL = {c.name: c for c in (BenchDoubleIntegrator, BenchLQ, SleepingProblem, CrashingProblem,
                           RaisingProblem)}


def register_all() -> None:
    from ocp import registry

    for name, cls in ALL.items():
        registry.register("problems", name, cls)


class BenchLQDefault(BenchLQ):
    """BenchLQ with a recommended method set per instance (8 nodes x 2 intervals, tol 1e-12)."""

    name = "bench-lq-default"

    def __init__(self, weight: float = 1.0):
        super().__init__(weight)
        self.default_method = ocp.Method(transcription="lg", nodes=8, intervals=2,
                                         options={"tol": 1e-12})


ALL[BenchLQDefault.name] = BenchLQDefault
