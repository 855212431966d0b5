"""Cart-pole swing-up, minimum force squared (Kelly 2017, SIAM Review 59(4), sec. 6).

benchmark-problems.md, 15::

    minimise int_0^T F^2 dt
    q1'' = (l m2 sin(q2) q2'^2 + F + m2 g cos(q2) sin(q2)) / (m1 + m2 (1 - cos(q2)^2)),
    q2'' = -(l m2 cos(q2) sin(q2) q2'^2 + F cos(q2) + (m1 + m2) g sin(q2))
           / (l m1 + l m2 (1 - cos(q2)^2)),
    |F| <= 20,  |q1| <= d_max = 2,  T = 2,
    (q1, q2, q1', q2')(0) = 0,  (q1, q2, q1', q2')(T) = (d, pi, 0, 0),  d = 1,
    m1 = 1, m2 = 0.3, l = 0.5, g = 9.81.

J* = 58.807667 (converged: LGR K = 80, d = 5 -> 58.80766746).  Dymos'
58.8839 is a Gauss-Lobatto 40-segment value with an extra F(T) = 0; it is
0.13 % high and not a converged reference.  No bound is active and the
solution is smooth; tier 1e-6.
"""

from __future__ import annotations

import math

import casadi as ca

import ocp


class CartPole(ocp.OptimalControlProblem):
    """Cart-pole swing-up in fixed time with minimum integral of F^2 (Kelly 2017)."""

    name = "cart-pole"
    description = "cart-pole swing-up (Kelly 2017), minimum control effort in T = 2 s"
    source = ("Kelly 2017 SIAM Review sec. 6; converged value 58.807667 (benchmark-problems.md 15; "
              "Dymos 58.8839 is a discretisation value with F(T)=0)")
    published_optimum = 58.8076674
    tolerance = 1e-6
    plot_groups = {"positions": ["q1", "q2"]}

    def __init__(self, m1: float = 1.0, m2: float = 0.3, l: float = 0.5, g: float = 9.81,
                 F_max: float = 20.0, d_max: float = 2.0, d: float = 1.0, duration: float = 2.0):
        self._settings = {"m1": m1, "m2": m2, "l": l, "g": g, "F_max": F_max, "d_max": d_max,
                          "d": d, "duration": duration}
        self.m1, self.m2, self.l, self.g = float(m1), float(m2), float(l), float(g)
        self.d = float(d)
        self.tf = float(duration)
        if self.settings() != {"m1": 1.0, "m2": 0.3, "l": 0.5, "g": 9.81, "F_max": 20.0, "d_max": 2.0,
                               "d": 1.0, "duration": 2.0}:
            self.published_optimum = None
        self.states = [ocp.Variable("q1", -float(d_max), float(d_max), unit="m"),
                       ocp.Variable("q2", -2 * math.pi, 2 * math.pi, unit="rad"),
                       ocp.Variable("q1_dot", -20.0, 20.0, unit="m/s"),
                       ocp.Variable("q2_dot", -20.0, 20.0, unit="rad/s")]
        self.controls = [ocp.Variable("F", -float(F_max), float(F_max), unit="N")]
        self.initial = {"q1": 0.0, "q2": 0.0, "q1_dot": 0.0, "q2_dot": 0.0}
        self.final = {"q1": self.d, "q2": math.pi, "q1_dot": 0.0, "q2_dot": 0.0}
        self.default_method = ocp.Method(transcription="lg", nodes=8, intervals=10)

    def dynamics(self, x, u, t, p):
        m1, m2, l, g = self.m1, self.m2, self.l, self.g
        q2, dq2, F = x[1], x[3], u[0]
        c, s = ca.cos(q2), ca.sin(q2)
        den = m1 + m2 * (1 - c ** 2)
        ddq1 = (l * m2 * s * dq2 ** 2 + F + m2 * g * c * s) / den
        ddq2 = -(l * m2 * c * s * dq2 ** 2 + F * c + (m1 + m2) * g * s) / (l * den)
        return ca.vertcat(x[2], dq2, ddq1, ddq2)

    def running_cost(self, x, u, t, p):
        return u[0] ** 2
