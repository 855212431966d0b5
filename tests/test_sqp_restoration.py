"""The least-squares relaxation of an inconsistent QP subproblem (solvers.sqp.restoration)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import scipy.sparse as sp

from ocp.nlp import NLP
from solvers.sqp import Sqp
from solvers.sqp.osqp_qp import INF
from solvers.sqp.restoration import NormalStep, relax, relaxation

SETTINGS = {"verbose": False, "polishing": True, "warm_starting": True, "eps_abs": 1e-6, "eps_rel": 1e-6,
            "max_iter": 20000, "adaptive_rho": True}


def test_relaxation_is_the_residual_outside_the_rows():
    Jd = np.array([3.0, -2.0, 0.5, 1.0])
    lo = np.array([-INF, 0.0, 0.0, 2.0])
    up = np.array([1.0, INF, 1.0, 2.0])
    np.testing.assert_allclose(relaxation(Jd, lo, up), [2.0, -2.0, 0.0, -1.0])


def test_relaxed_rows_contain_the_normal_step_and_equalities_stay_equalities():
    m = 4
    Jd = np.array([3.0, -2.0, 0.5, 1.0])
    l_qp = np.concatenate([[-INF, 0.0, 0.0, 2.0], [-1.0]])
    u_qp = np.concatenate([[1.0, INF, 1.0, 2.0], [1.0]])
    r = relaxation(Jd, l_qp[:m], u_qp[:m])
    l2, u2 = relax(l_qp, u_qp, r, m)
    assert np.all(l2[:m] <= Jd) and np.all(Jd <= u2[:m])
    assert l2[3] == u2[3] == 1.0                     # the equality row moved as a whole
    assert l2[0] == -INF and u2[0] > 3.0 and l2[1] < -2.0 and u2[1] == INF
    assert l2[2] == 0.0 and u2[2] == 1.0            # a satisfied row is not touched
    np.testing.assert_array_equal(l2[m:], l_qp[m:])  # nor are the bounds


def test_normal_step_is_the_least_squares_step_within_the_bounds():
    # rows d1 + d2 = 2 and d1 + d2 = 0 cannot both hold: least squares d1 + d2 = 1 (residuals
    # -1 and +1), with |d1| <= 0.25 from the bounds
    J = sp.csc_matrix(np.array([[1.0, 1.0], [1.0, 1.0]]))
    Jc = J.tocoo()
    step = NormalStep(Jc.row, Jc.col, 2, 2, SETTINGS)
    l_qp = np.array([2.0, 0.0, -0.25, -10.0])
    u_qp = np.array([2.0, 0.0, 0.25, 10.0])
    vals = np.ones(4)
    d = step.solve(vals, l_qp, u_qp)
    assert d is not None and step.refined
    assert abs(d.sum() - 1.0) < 1e-8
    assert -0.25 <= d[0] <= 0.25
    r = relaxation(J @ d, l_qp[:2], u_qp[:2])
    np.testing.assert_allclose(r, [-1.0, 1.0], atol=1e-8)


def test_normal_step_is_scale_invariant_for_small_violations():
    # a violation of 1e-7 (below OSQP's absolute tolerance) is still removed: the QP is
    # solved in units of the largest violation
    J = sp.csc_matrix(np.array([[2.0, 0.0], [0.0, 1.0]]))
    Jc = J.tocoo()
    step = NormalStep(Jc.row, Jc.col, 2, 2, SETTINGS)
    l_qp = np.array([1e-7, -3e-8, -1.0, -1.0])
    u_qp = np.array([1e-7, -3e-8, 1.0, 1.0])
    d = step.solve(np.array([2.0, 1.0]), l_qp, u_qp)
    np.testing.assert_allclose(J @ d, [1e-7, -3e-8], rtol=1e-6, atol=1e-16)


def _bounded_square_root_nlp():
    """min x^2 (with y free)  s.t.  x^2 - 1 = 0,  x in [0, 2],  from x = 0.1: the linearisation
    asks for x = 5.05, outside the bound, so the first QP is inconsistent; the problem is
    feasible (x = 1)."""
    x = ca.SX.sym("x", 2)
    return NLP(x=x, f=(x[0] - 0.5) ** 2 + x[1] ** 2, g=ca.vertcat(x[0] ** 2 - 1.0),
               lbx=np.array([0.0, -5.0]), ubx=np.array([2.0, 5.0]), lbg=np.zeros(1), ubg=np.zeros(1),
               x0=np.array([0.1, 1.0]), x_scale=np.ones(2), g_scale=np.ones(1))


def test_inconsistent_first_qp_is_relaxed_and_the_solve_reaches_the_optimum():
    r = Sqp().solve(_bounded_square_root_nlp())
    assert r.status == "optimal", r.message
    np.testing.assert_allclose(r.x, [1.0, 0.0], atol=1e-8)
    assert "least-squares relaxation" in r.log


def test_restoration_off_uses_the_elastic_qp():
    r = Sqp(restoration=False).solve(_bounded_square_root_nlp())
    assert "least-squares relaxation" not in r.log
    assert r.status == "optimal", r.message
    np.testing.assert_allclose(r.x, [1.0, 0.0], atol=1e-8)


def test_a_failing_normal_step_falls_back_to_the_elastic_qp(monkeypatch):
    # the normal step's QP fails (OSQP): the iteration takes the elastic QP instead of asking
    # for the relaxation again (which would repeat the same iteration until max_iter)
    monkeypatch.setattr(NormalStep, "solve", lambda self, *a: None)
    r = Sqp().solve(_bounded_square_root_nlp())
    assert r.status == "optimal", r.message
    np.testing.assert_allclose(r.x, [1.0, 0.0], atol=1e-8)
    assert r.log.count("least-squares relaxation") == 1
    assert " el" in r.log


def test_relaxed_iterations_are_flagged_in_the_log():
    r = Sqp().solve(_bounded_square_root_nlp())
    rows = [ln for ln in r.log.splitlines() if ln.split()[:1] == ["2"]]
    assert rows and (" rl" in rows[0] or " ns" in rows[0]), r.log
