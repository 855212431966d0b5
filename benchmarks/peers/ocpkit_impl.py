"""The three comparison problems in ocpkit's API, solved with ``ocp.solve``.

Brachistochrone and double integrator are written here as problem classes
(the library versions live in ``problems/`` once merged; these are stated to
match the peers' formulations exactly).  The quadrotor is the library's
``problems/quadrotor.py``.  Time: ``sol.stats["wall_time_s"]`` (build + solve).
"""

from __future__ import annotations

import math

import casadi as ca

import ocp
from common import BRACH, DI

try:
    from problems.quadrotor import Quadrotor
except ImportError:  # pragma: no cover
    Quadrotor = None


class Brachistochrone(ocp.OptimalControlProblem):
    """Brachistochrone 2b, Dymos convention."""

    name = "peer-brachistochrone"
    states = [ocp.Variable("x", 0, 10), ocp.Variable("y", 0, 10), ocp.Variable("v", 0, 100)]
    controls = [ocp.Variable("theta", 0.01, math.pi)]
    initial = {"x": BRACH["x0"], "y": BRACH["y0"], "v": 0.0}
    final = {"x": BRACH["xf"], "y": BRACH["yf"]}
    tf = ocp.FreeTime(lower=0.5, upper=10.0, guess=2.0)

    def dynamics(self, x, u, t, p):
        g = BRACH["g"]
        return ca.vertcat(x[2] * ca.sin(u[0]), -x[2] * ca.cos(u[0]), g * ca.cos(u[0]))

    def terminal_cost(self, t0, x0, tf, xf, p):
        return tf

    def guess(self):
        return {"t": [0.0, 2.0], "states": {"x": [0, 10], "y": [10, 5], "v": [0, 9.9]},
                "controls": {"theta": [0.1, 1.75]}}


class DoubleIntegrator(ocp.OptimalControlProblem):
    """Minimum-time double integrator 4a."""

    name = "peer-double-integrator"
    states = [ocp.Variable("x", -10, 10), ocp.Variable("v", -10, 10)]
    controls = [ocp.Variable("u", -1, 1)]
    initial = {"x": 0.0, "v": 0.0}
    final = {"x": DI["xf"], "v": 0.0}
    tf = ocp.FreeTime(lower=0.1, upper=10.0, guess=3.0)

    def dynamics(self, x, u, t, p):
        return ca.vertcat(x[1], u[0])

    def terminal_cost(self, t0, x0, tf, xf, p):
        return tf


#: Meshes tried in order until the tolerance on tf is met: (nodes per interval, intervals).
LADDERS = {
    "brachistochrone": [(n, 1) for n in (4, 6, 8, 10, 12, 16, 20, 30)],
    "quadrotor": [(20, 1), (30, 1), (10, 2), (15, 2), (10, 4), (40, 1), (15, 4)],
    "double-integrator": [(4, k) for k in (1, 2, 4, 8, 16, 32)],
}
NAME = "ocpkit"


def version() -> str:
    return ocp.__version__


def solve(problem: str, mesh: tuple[int, int], tol: float = 1e-8) -> dict:
    n, k = mesh
    prob = {"brachistochrone": Brachistochrone, "double-integrator": DoubleIntegrator,
            "quadrotor": Quadrotor}[problem]()
    sol = ocp.solve(prob, transcription="lg", nodes=n, intervals=k, solver="ipopt",
                    options={"tol": tol}, verify=False)
    return {"tf": sol.final_time, "wall_time_s": sol.stats["wall_time_s"],
            "iterations": int(sol.stats.get("iterations", 0)),
            "n_variables": int(sol.stats.get("n_variables", 0)),
            "n_constraints": int(sol.stats.get("n_constraints", 0)),
            "method": f"LG {n} nodes x {k} interval(s), IPOPT", "status": sol.status}
