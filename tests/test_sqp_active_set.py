"""The exact-Hessian active-set step of the "sqp" backend (solvers/sqp/qp.py) and its use on
library problems with singular arcs / bang-bang controls (issue #4)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from solvers.sqp.qp import (INF, InertiaControl, active_set_step, initial_active_set,
                            is_positive_definite, quasidefinite_solve)


def _qp_data(H, J, lbg, ubg, lbx, ubx, q):
    n, m = H.shape[0], J.shape[0]
    A = sp.vstack([sp.csc_matrix(J), sp.identity(n)]).tocsc()
    return sp.csc_matrix(H), np.asarray(q, float), A, np.concatenate([lbg, lbx]), np.concatenate([ubg, ubx]), m


@pytest.mark.parametrize("seed", range(6))
def test_sparse_positive_definite_test_agrees_with_eigenvalues(seed):
    rng = np.random.default_rng(seed)
    n = 40
    B = sp.random(n, n, density=0.1, random_state=seed).toarray()
    M = B + B.T + np.diag(rng.uniform(-0.5, 3.0, n))
    expected = bool(np.linalg.eigvalsh(M).min() > 0)
    assert is_positive_definite(sp.csc_matrix(M)) == expected
    M2 = M + (abs(np.linalg.eigvalsh(M).min()) + 0.1) * np.eye(n)
    assert is_positive_definite(sp.csc_matrix(M2))


def test_exact_newton_step_when_only_the_reduced_hessian_is_convex():
    """H indefinite, but positive definite on the null space of the constraint: delta = 0 and the
    step is the KKT solution (no regularisation)."""
    H = np.diag([1.0, -1.0, 2.0])
    J = np.array([[0.0, 1.0, 0.0]])          # fixes d2: reduced Hessian diag(1, 2)
    q = np.array([1.0, 0.5, -2.0])
    Hs, qv, A, l, u, m = _qp_data(H, J, [0.3], [0.3], -INF * np.ones(3), INF * np.ones(3), q)
    act = initial_active_set(l, u)
    r = active_set_step(Hs, qv, A, l, u, act, m, InertiaControl())
    assert r is not None
    d, y, act_out, delta = r
    assert delta == 0.0
    K = np.block([[H, J.T], [J, np.zeros((1, 1))]])
    ref = np.linalg.solve(K, np.concatenate([-q, [0.3]]))
    assert np.allclose(d, ref[:3], atol=1e-12) and np.isclose(y[0], ref[3], atol=1e-12)
    assert np.allclose(H @ d + q + J.T @ y[:1] + y[1:], 0.0, atol=1e-12)


def test_inertia_correction_when_the_reduced_hessian_is_indefinite():
    H = np.diag([1.0, -1.0])
    q = np.array([0.0, 0.0])
    Hs, qv, A, l, u, m = _qp_data(H, np.zeros((0, 2)), [], [], -INF * np.ones(2), INF * np.ones(2), q)
    ctl = InertiaControl()
    r = active_set_step(Hs, qv, A, l, u, initial_active_set(l, u), m, ctl)
    assert r is not None and r[3] > 1.0          # H + delta I positive definite needs delta > 1
    assert ctl.last == r[3]


def test_active_set_iteration_finds_the_bound():
    """min 1/2 |d|^2 - 2 d1 s.t. d1 <= 1: the bound becomes active, multiplier 1."""
    H = np.eye(2)
    q = np.array([-2.0, 0.0])
    Hs, qv, A, l, u, m = _qp_data(H, np.zeros((0, 2)), [], [], -INF * np.ones(2), np.array([1.0, INF]), q)
    r = active_set_step(Hs, qv, A, l, u, initial_active_set(l, u), m, InertiaControl())
    assert r is not None
    d, y, act, delta = r
    assert np.allclose(d, [1.0, 0.0]) and np.isclose(y[0], 1.0) and act[0] == 1 and delta == 0.0


def test_quasidefinite_solve_matches_dense():
    rng = np.random.default_rng(3)
    P = np.diag(rng.uniform(1, 2, 5))
    Aa = rng.normal(size=(2, 5))
    rhs = rng.normal(size=7)
    z = quasidefinite_solve(sp.csc_matrix(P), sp.csc_matrix(Aa), rhs)
    K = np.block([[P, Aa.T], [Aa, np.zeros((2, 2))]])
    assert np.allclose(z, np.linalg.solve(K, rhs), atol=1e-10)
    assert quasidefinite_solve(sp.csc_matrix(-P), sp.csc_matrix(Aa), rhs) is None


# -- library problems that timed out before (LG default meshes) --------------------------------
@pytest.mark.parametrize("name", ["goddard", "catalyst-mixing"])
def test_sqp_reaches_ipopt_optimum_with_exact_steps(name):
    import ocp

    ref = ocp.solve(name, solver="ipopt", verify=False)
    sol = ocp.solve(name, solver="sqp", max_wall_time=120, verify=False)
    assert sol.status == "optimal", sol.stats.get("message")
    assert abs(sol.objective - ref.objective) <= 1e-6 * max(1.0, abs(ref.objective))
    assert sol.stats["iterations"] <= 20           # superlinear: 7 and 10 measured
    assert " rN" in sol.log                          # exact Newton steps on the active set


def test_feasible_point_is_never_reported_infeasible(monkeypatch):
    """OSQP may call a QP 'primal infeasible' inaccurately; at a feasible iterate d = 0 is
    feasible, so the verdict must not be 'infeasible' (orbit-raising, issue #4)."""
    import dataclasses

    from benchmarks.backend_problems import Brachistochrone
    from ocp.model import compile_problem
    from solvers.ipopt import Ipopt
    from solvers.sqp import Sqp
    from solvers.sqp import qp as qpmod
    from transcriptions.lg import LG

    tp = LG(nodes=10).transcribe(compile_problem(Brachistochrone()))
    ref = Ipopt().solve(tp.nlp)
    nlp = dataclasses.replace(tp.nlp, x0=ref.x, lam_g0=None, lam_x0=None)   # feasible, no multipliers
    instances = []
    orig_init, orig_solve = qpmod.OsqpSubproblem.__init__, qpmod.OsqpSubproblem.solve

    def init(self, *a, **k):
        instances.append(self)
        orig_init(self, *a, **k)

    def solve(self, *a, **k):
        s = orig_solve(self, *a, **k)
        if self is instances[0]:
            s.status = "infeasible"                   # the main QP always "infeasible"
        return s

    monkeypatch.setattr(qpmod.OsqpSubproblem, "__init__", init)
    monkeypatch.setattr(qpmod.OsqpSubproblem, "solve", solve)
    r = Sqp(newton_step=False, max_iter=30).solve(nlp)
    assert r.status != "infeasible", r.message


def test_sqp_wall_time_limit_is_checked_inside_an_iteration():
    """free-flying-robot's first QP alone takes OSQP ~35 s (100000 ADMM iterations): with
    max_wall_time=3 the limit must be noticed inside the first iteration (OSQP's time_limit,
    checks in the active-set rounds and the line search), not after it."""
    import time

    import ocp

    t0 = time.perf_counter()
    sol = ocp.solve("free-flying-robot", solver="sqp", max_wall_time=3, verify=False)
    wall = time.perf_counter() - t0
    assert sol.status == "max_time"
    assert sol.stats["iterations"] <= 1
    assert np.isfinite(sol.objective)                  # the last iterate is returned
    assert wall < 3 + 30        # loose: transcription and set-up are outside the limit


def test_osqp_subproblem_deadline_raises():
    import time

    from solvers.sqp.qp import DeadlineReached, OsqpSubproblem, Pattern

    n = 3
    P = Pattern(np.arange(n), np.arange(n), (n, n))
    A = Pattern(np.arange(n), np.arange(n), (n, n))
    s = OsqpSubproblem(P, A, {"verbose": False})
    s.update(Px=np.ones(n), Ax=np.ones(n), q=np.ones(n), l=-np.ones(n), u=np.ones(n))
    assert s.solve().status == "solved"
    s.deadline = time.perf_counter() - 1.0
    with pytest.raises(DeadlineReached):
        s.solve()


def test_sqp_solves_orbit_raising_with_and_without_row_scaling():
    """orbit-raising's terminal row v_t(tf) = sqrt(1/r(tf)) is satisfied exactly by the guess; the
    transcription used to give it the 1e-6 floor of ``constraint_scale`` (x 1e6), and then the l1
    merit accepted only alpha = 1/64 (500 iterations, 4.1e-3 off) unless the SQP's own
    gradient-based row scaling undid it.  With the floor fixed both settings take 9 iterations."""
    import ocp

    sol = ocp.solve("orbit-raising", solver="sqp", max_wall_time=120, verify=False)
    assert sol.status == "optimal", sol.stats.get("message")
    assert abs(sol.objective - 1.5252777) <= 1e-6
    assert sol.stats["iterations"] <= 30
    off = ocp.solve("orbit-raising", solver="sqp", scale_max_gradient=0, max_iter=30, verify=False)
    assert off.status == "optimal" and abs(off.objective - 1.5252777) <= 1e-6


def test_constraint_scale_never_amplifies_a_row_with_zero_bounds():
    from ocp.scaling import constraint_scale

    s = constraint_scale(np.zeros(4), np.zeros(4), np.array([1e-17, 0.5, 3.0, np.nan]))
    np.testing.assert_array_equal(s, [1.0, 1.0, 3.0, 1.0])
    # bounds give the magnitude when they are nonzero
    np.testing.assert_array_equal(constraint_scale(np.array([-1e-3]), np.array([2.0]), np.array([0.0])), [2.0])


def test_primal_active_set_step_at_a_degenerate_vertex():
    """An LP-like QP (zero curvature in d1, d2) whose solution is a degenerate vertex: the row
    d1 <= 1 duplicates the bound d1 <= 1.  The primal-dual loop (active_set_step) finds no
    working set from the same start (it activates every violated bound at once: more active rows
    than free variables); the primal method adds only the first blocking row and ends at the
    vertex (1, 0, 0) with multipliers of the right sign."""
    from solvers.sqp.qp import primal_active_set_step

    H = np.diag([0.0, 0.0, 1.0])
    J = np.array([[1.0, 1.0, 1.0], [1.0, 0.0, 0.0]])
    q = np.array([-2.0, -1.0, 0.0])
    Hs, qv, A, l, u, m = _qp_data(H, J, [1.0, -INF], [1.0, 1.0], np.zeros(3), np.ones(3), q)
    d0 = np.array([0.2, 0.2, 0.6])                     # feasible, on the equality row only
    act = initial_active_set(l, u)
    assert active_set_step(Hs, qv, A, l, u, act, m, InertiaControl()) is None
    r = primal_active_set_step(Hs, qv, A, l, u, act, d0, m, InertiaControl())
    assert r is not None, primal_active_set_step.reason
    d, y, side, delta = r
    assert delta == 0.0
    np.testing.assert_allclose(d, [1.0, 0.0, 0.0], atol=1e-12)
    # stationarity H d + q + A' y = 0, and the signs: upper sides y >= 0, lower sides y <= 0
    np.testing.assert_allclose(Hs @ d + qv + A.T @ y, 0.0, atol=1e-10)
    assert np.all(y[side == 1] >= -1e-12) and np.all(y[side == -1] <= 1e-12)
    assert np.all(A @ d >= l - 1e-12) and np.all(A @ d <= u + 1e-12)


@pytest.mark.slow
def test_sqp_solves_the_moon_lander_bang_bang_problem():
    """Moon lander (minimum fuel, bang-bang thrust, default LG mesh 40 x 4): before the primal
    active-set step the sqp backend converged linearly (KKT 6.6e-5 after 121 iterations); now it
    ends optimal at tol 1e-8 at the published optimum (tier 1e-5) and agrees with IPOPT."""
    import ocp

    s = ocp.solve("moon-lander", solver="sqp", max_wall_time=120)
    ref = ocp.solve("moon-lander", solver="ipopt")
    assert s.status == "optimal", s.message
    assert s.stats["iterations"] <= 30
    assert abs(s.objective - 1.42031259905) / 1.42031259905 < 1e-5
    assert abs(s.objective - ref.objective) / ref.objective < 1e-6


def test_sqp_filter_globalization_on_cart_pole():
    """globalization="filter" (Waechter-Biegler filter with the switching condition, the l1
    merit as fallback): cart-pole (LG 10 x 8) reaches the published optimum; measured 24
    iterations against 105 with the default l1 merit line search (docs/backends.md)."""
    import ocp

    s = ocp.solve("cart-pole", solver="sqp", globalization="filter", max_wall_time=120)
    assert s.status == "optimal", s.message
    assert abs(s.objective - 58.8076674) / 58.8076674 < 1e-6
    assert s.stats["iterations"] <= 40


def test_sqp_rejects_an_unknown_globalization():
    import ocp
    from ocp.errors import MethodOptionError

    with pytest.raises(MethodOptionError, match="globalization='trust' is not one of 'merit', 'filter'"):
        ocp.solve("brachistochrone", solver="sqp", globalization="trust")
