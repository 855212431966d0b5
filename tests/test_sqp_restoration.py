"""The least-squares relaxation of an inconsistent QP subproblem (solvers/sqp/restoration.py)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from ocp.nlp import NLP
from solvers.sqp import Sqp
from solvers.sqp.restoration import relaxed_targets


def test_relaxed_targets_contain_the_step_and_equalities_stay_equalities():
    Jd = np.array([3.0, -2.0, 0.5, 1.0])
    lo = np.array([-np.inf, 0.0, 0.0, 2.0])
    up = np.array([1.0, np.inf, 1.0, 2.0])
    eq = lo == up
    lo2, up2, r1 = relaxed_targets(Jd, lo, up, eq)
    assert np.all(lo2 <= Jd) and np.all(Jd <= up2)
    assert lo2[3] == up2[3] == 1.0                      # the equality row moved as a whole
    assert lo2[0] == -np.inf and up2[0] > 3.0 and lo2[1] < -2.0 and up2[1] == np.inf
    assert lo2[2] == 0.0 and up2[2] == 1.0             # a satisfied row is not touched
    assert r1 == 2.0 + 2.0 + 1.0


def _bounded_square_root_nlp():
    """min (x - 1/2)^2 + y^2  s.t.  x^2 - 1 = 0,  x in [0, 2],  from x = 0.1: the linearisation
    asks for x = 5.05, outside the bound, so the first QP is inconsistent; the problem is
    feasible (x = 1)."""
    x = ca.SX.sym("x", 2)
    return NLP(x=x, f=(x[0] - 0.5) ** 2 + x[1] ** 2, g=ca.vertcat(x[0] ** 2 - 1.0),
               lbx=np.array([0.0, -5.0]), ubx=np.array([2.0, 5.0]), lbg=np.zeros(1), ubg=np.zeros(1),
               x0=np.array([0.1, 1.0]), x_scale=np.ones(2), g_scale=np.ones(1))


def test_inconsistent_first_qp_is_relaxed_and_the_solve_reaches_the_optimum():
    r = Sqp(bounds="active-set").solve(_bounded_square_root_nlp())
    assert r.status == "optimal", r.message
    np.testing.assert_allclose(r.x, [1.0, 0.0], atol=1e-8)
    rows = [ln for ln in r.log.splitlines() if ln.split()[:1] == ["1"]]
    assert rows and " r" in rows[0], r.log                  # iteration 1 took the relaxed QP


def test_default_mode_solves_it_too():
    r = Sqp().solve(_bounded_square_root_nlp())
    assert r.status == "optimal", r.message
    np.testing.assert_allclose(r.x, [1.0, 0.0], atol=1e-8)
