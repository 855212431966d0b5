"""The brachistochrone, as an ocpkit problem plugin.

A bead slides without friction under gravity from rest at the origin to the
point (x_f, y_f) (``y`` pointing down); the control is the angle ``theta`` of
the path from the vertical.  Minimise the final time::

    x' = v sin(theta),  y' = v cos(theta),  v' = g cos(theta)

The optimal path is the cycloid x = k (phi - sin phi), y = k (1 - cos phi),
t = phi sqrt(k / g); the end point fixes phi_f by
(phi_f - sin phi_f) / (1 - cos phi_f) = x_f / y_f, and tf* = phi_f sqrt(k / g)
with k = y_f / (1 - cos phi_f) (:func:`analytic_final_time`).  The default
data are PSOPT's (Bryson & Ho): end point (2, 2), g = 9.8, tf* = 0.824759143157 s.

The control is bounded to [0, pi] (PSOPT uses [0, 2 pi]): the bead always
moves to the right, and the narrower box removes the discrete local minima in
which a node's angle jumps to 2 pi (the same direction as 0), which a
trust-region method otherwise finds.  The optimum is the same.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

import ocp


def analytic_final_time(xf: float, yf: float, g: float) -> float:
    """Minimum time of the brachistochrone from rest at the origin to (xf, yf), y down.

    Parameters
    ----------
    xf, yf : float
        End point, ``xf > 0``, ``yf > 0``.
    g : float
        Gravitational acceleration.

    Returns
    -------
    float
        ``phi_f * sqrt(k / g)`` of the cycloid through the end point.
    """
    from scipy.optimize import brentq

    ratio = xf / yf
    phi = brentq(lambda p: (p - math.sin(p)) / (1.0 - math.cos(p)) - ratio, 1e-4, 2 * math.pi - 1e-4,
                 xtol=1e-15, rtol=1e-15)
    k = yf / (1.0 - math.cos(phi))
    return phi * math.sqrt(k / g)


class Brachistochrone(ocp.OptimalControlProblem):
    """Brachistochrone, minimum time to (xf, yf) from rest (plugin ``"example-brachistochrone"``)."""

    name = "example-brachistochrone"
    source = "Bryson & Ho (1975); PSOPT examples/brac1 (tf* = 0.824759143157)"
    description = "bead on a frictionless wire under gravity, minimum time"
    default_method = ocp.Method(transcription="lg", nodes=20, solver="ipopt")
    plot_groups = {"position": ["x", "y"], "speed": ["v"]}

    def __init__(self, xf: float = 2.0, yf: float = 2.0, g: float = 9.8):
        if not (xf > 0 and yf > 0 and g > 0):
            raise ocp.ProblemDefinitionError(
                f"example-brachistochrone: xf, yf and g must be positive, got xf={xf}, yf={yf}, g={g}"
            )
        self._settings = {"xf": xf, "yf": yf, "g": g}
        self.g = float(g)
        self.states = [ocp.Variable("x", 0.0, 20.0, unit="m"), ocp.Variable("y", 0.0, 20.0, unit="m"),
                       ocp.Variable("v", 0.0, 20.0, unit="m/s")]
        self.controls = [ocp.Variable("theta", 0.0, math.pi, guess=1.0, unit="rad")]
        self.initial = {"x": 0.0, "y": 0.0, "v": 0.0}
        self.final = {"x": float(xf), "y": float(yf)}
        self.tf = ocp.FreeTime(lower=0.01, upper=10.0, guess=1.0)
        self.published_optimum = analytic_final_time(float(xf), float(yf), self.g)
        self.published_final_time = self.published_optimum

    def dynamics(self, x, u, t, p):
        v, th = x[2], u[0]
        return ca.vertcat(v * ca.sin(th), v * ca.cos(th), self.g * ca.cos(th))

    def terminal_cost(self, t0, x0, tf, xf, p):
        return tf

    def guess(self):
        t = np.linspace(0.0, 1.0, 5)
        vf = math.sqrt(2 * self.g * self.final["y"])
        return {"t": t, "tf": 1.0,
                "states": {"x": self.final["x"] * t, "y": self.final["y"] * t, "v": vf * t}}
