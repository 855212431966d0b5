"""Shared data of the peer comparison: the problems, their converged optima, the tolerance rule.

Every library states the same three problems in its own API (see the
``<library>_impl.py`` modules).  Each ``solve(problem, mesh)`` function
returns a dict ``{"tf", "wall_time_s", "iterations", "n_variables",
"n_constraints", "method", "status"}``; ``wall_time_s`` is setup + solve of
that one problem (the library's imports excluded: they happen when the module
is imported).
"""

from __future__ import annotations

import math

#: Quadrotor (seed paper, Sec. 4, condition I: target (2, 100, 100), omega_max = 750 rad/s).
QUADROTOR = {"target": (2.0, 100.0, 100.0), "omega_max": 750.0,
             "M": 0.99, "l": 0.23, "g": 9.8, "Ix": 0.01, "Iy": 0.011, "Iz": 0.0206,
             "k1": 5.5e-6, "k2": 3.65e-7, "pos": 120.0, "vel": 10.0, "ang": math.pi / 2, "rate": 1.7}

#: Brachistochrone 2b (Dymos convention): (0, 10) -> (10, 5), g = 9.80665, y' = -v cos(theta).
BRACH = {"g": 9.80665, "x0": 0.0, "y0": 10.0, "xf": 10.0, "yf": 5.0}

#: Minimum-time double integrator 4a: |u| <= 1, (0, 0) -> (1, 0).
DI = {"xf": 1.0}

#: Converged minimum final times.  Brachistochrone and double integrator are
#: analytic (cycloid, bang-bang: 2 sqrt(D)); the quadrotor value is measured
#: (see ``REFERENCE_NOTE``).
REFERENCE = {"brachistochrone": 1.80160312245, "double-integrator": 2.0, "quadrotor": 12.5607}
REFERENCE_NOTE = {
    "brachistochrone": "analytic (cycloid), benchmark-problems.md 2b",
    "double-integrator": "analytic, tf = 2 sqrt(D) with D = 1 (benchmark-problems.md 4a)",
    "quadrotor": ("the converged optimum established in docs/quadrotor.md (benchmarks/quadrotor_optimum.py): "
                  "constraint-aware mesh refinement, LG and LGR, several initial meshes and guesses, "
                  "12.56070 s to about 5e-6 s (the best of several nearby local optima; 12.5654, used "
                  "before, came from coarse meshes); the tolerance stays 1e-3"),
}

#: Matched accuracy: the relative error of tf against the converged optimum every library must reach.
TOLERANCE = {"brachistochrone": 1e-4, "double-integrator": 1e-4, "quadrotor": 1e-3}

PROBLEMS = ("brachistochrone", "quadrotor", "double-integrator")


def relative_error(tf: float, ref: float) -> float:
    return abs(tf - ref) / abs(ref)
