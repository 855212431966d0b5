"""ph mesh refinement (Patterson, Hager & Rao 2015), interval errors, warm starts, sparsity."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import ocp
from ocp.mesh_refinement import (MeshOptions, guess_from_solution, integration_matrix, interval_errors,
                                 ph_update)
from ocp.model import compile_problem
from problems.brachistochrone import Brachistochrone as Brach
from problems.double_integrator import DoubleIntegrator
from problems.quadrotor import Quadrotor
from transcriptions.lg import LG
from transcriptions.nodes import legendre_gauss_radau


def test_integration_matrix_is_exact_for_polynomials():
    s, _ = legendre_gauss_radau(5)
    targets = np.r_[s[1:], 1.0]
    I = integration_matrix(s, targets)
    # f(x) = 3x^4 - x + 2 (degree 4 = M - 1): its integral from -1 is exact
    f = 3 * s**4 - s + 2
    F = lambda x: 0.6 * x**5 - 0.5 * x**2 + 2 * x
    np.testing.assert_allclose(I @ f, F(targets) - F(-1.0), atol=1e-13)


def test_interval_errors_find_the_interval_with_the_switch():
    # a mesh boundary at the switch (2 x 5): all intervals are exact up to the NLP tolerance
    exact = ocp.solve(DoubleIntegrator(), "lg", nodes=5, intervals=2, verify=False)
    e = interval_errors(exact)
    assert e.shape == (2,) and e.max() < 1e-7
    # 3 x 4: the middle interval contains the switch; only it has a large error
    off = ocp.solve(DoubleIntegrator(), "lg", nodes=4, intervals=3, verify=False)
    e = interval_errors(off)
    assert e[1] > 1e-2 and e[0] < 1e-7 and e[2] < 1e-7


def test_ph_update_follows_the_published_formulas():
    opts = MeshOptions(tolerance=1e-6, min_degree=3, max_degree=10)
    b = np.array([-1.0, 0.0, 0.5, 1.0])
    # N=4, e=1e-2: P = ceil(log_4(1e4)) = 7 -> 11 > N_max: B = max(ceil(11/3), 2) = 4 pieces of N_min
    # N=4, e=1e-5: P = ceil(log_4(10)) = 2 -> degree 6
    # N=5, e=1e-7: meets the tolerance, unchanged
    nb, nd = ph_update(b, [4, 4, 5], np.array([1e-2, 1e-5, 1e-7]), opts)
    np.testing.assert_allclose(nb, [-1.0, -0.75, -0.5, -0.25, 0.0, 0.5, 1.0])
    assert nd == [3, 3, 3, 3, 6, 5]


def test_warm_start_guess_reproduces_the_previous_solution():
    prob = DoubleIntegrator()
    sol = ocp.solve(prob, "lg", nodes=5, intervals=2, verify=False)
    lg = LG(nodes=[5, 5], intervals=2)
    g = guess_from_solution(sol, lg.points())
    tp = lg.transcribe(compile_problem(prob), g)
    # the guess is the solution itself: its NLP violation is at the solver tolerance
    assert tp.nlp.violation(tp.nlp.x0) < 1e-7
    warm = ocp.solve(prob, "lg", nodes=5, intervals=2, guess=g, verify=False)
    assert abs(warm.tf - 2.0) < 1e-7
    assert warm.stats["iterations"] < sol.stats["iterations"]


def test_double_integrator_refined_to_1e6_from_a_mesh_without_the_switch():
    prob = DoubleIntegrator()
    uniform = ocp.solve(prob, "lg", nodes=4, intervals=15, verify=False)
    assert abs(uniform.tf - 2.0) > 1e-4          # a uniform odd mesh: algebraic convergence only
    # asymmetric start, so no split can land on the switch by symmetry
    sol = ocp.solve(prob, "lg", nodes=4, mesh=[0.27, 0.41, 0.32], mesh_tolerance=1e-6,
                    max_mesh_iterations=25)
    assert sol.success and sol.stats["mesh_converged"]
    assert abs(sol.tf - 2.0) < 1e-6
    hist = sol.mesh_history
    assert hist[0]["max_error"] > 1e-2 and hist[-1]["max_error"] <= 1e-6
    assert max(sol.extras["mesh_errors"]) <= 1e-6
    assert len(sol.extras["mesh_errors"]) == hist[-1]["intervals"] == len(sol.segments)
    assert all(h["warm_start"] for h in hist[1:])
    assert sol.stats["mesh_total_iterations"] == sum(h["nlp_iterations"] for h in hist)


def test_double_integrator_uniform_3x4_refines_to_the_exact_time():
    sol = ocp.solve(DoubleIntegrator(), "lg", nodes=4, intervals=3, mesh_tolerance=1e-6)
    assert sol.stats["mesh_converged"] and abs(sol.tf - 2.0) < 1e-6


def test_mesh_history_saved_printed_and_plotted(tmp_path):
    from ocp.cli import main

    out = tmp_path / "r.json"
    rc = main(["solve", "double-integrator", "-t", "lg", "-n", "4", "-k", "3", "--mesh-tol", "1e-6",
               "--json", str(out), "--save", str(tmp_path / "sol.json"), "--plot", str(tmp_path / "fig"),
               "--quiet"])
    assert rc == 0
    data = json.loads(out.read_text())
    assert abs(data["final_time"] - 2.0) < 1e-6
    assert data["mesh_history"][-1]["max_error"] <= 1e-6 and len(data["mesh_history"]) >= 2
    loaded = ocp.load_solution(tmp_path / "sol.json")
    assert loaded.mesh_history is not None and loaded.mesh_history[-1]["max_error"] <= 1e-6
    assert (tmp_path / "fig" / "mesh_history.png").stat().st_size > 1000


def test_mesh_options_are_checked():
    with pytest.raises(ocp.MethodOptionError, match="mesh_tolerance"):
        ocp.solve(DoubleIntegrator(), mesh_tolerance=-1.0)
    with pytest.raises(ocp.MethodOptionError, match="max_degree"):
        ocp.solve(DoubleIntegrator(), mesh_tolerance=1e-6, mesh_options={"min_degree": 6, "max_degree": 4})
    with pytest.raises(ocp.MethodOptionError, match="unknown mesh option"):
        ocp.solve(DoubleIntegrator(), mesh_tolerance=1e-6, mesh_options={"nmax": 4})


def test_jacobian_and_hessian_nonzeros_grow_linearly_with_intervals():
    model = compile_problem(Quadrotor())
    nnz = {}
    for K in (10, 20, 40):
        tp = LG(nodes=5, intervals=K).transcribe(model)
        fn = tp.nlp.functions
        nnz[K] = (tp.nlp.n, fn.jac_sparsity.nnz(), fn.hess_sparsity.nnz())
    for K in (20, 40):
        for i in range(3):
            # O(total nodes): doubling the intervals at most doubles the count (+1 % for shared ends)
            assert nnz[K][i] / nnz[K // 2][i] == pytest.approx(2.0, rel=0.01)
    # and per variable: about 9.3 Jacobian and 3.5 Hessian nonzeros, independent of K
    assert nnz[40][1] / nnz[40][0] < 10 and nnz[40][2] / nnz[40][0] < 4


#: the converged minimum time of the quadrotor, condition I (docs/quadrotor.md); the coarse-mesh
#: value 12.5654 that independent methods once agreed on is 4.7e-3 s above it
QUADROTOR_TF = 12.5607


@pytest.mark.slow
@pytest.mark.parametrize("K, excess", [(20, 7.1e-3), (40, 2.6e-3), (80, 1.0e-3)])
def test_quadrotor_multi_interval_reaches_the_best_optimum(K, excess):
    # uniform LG 4 x K approaches the converged 12.5607 from above, algebraically (the rotor speeds
    # are bang-bang).  Measured: 12.566357, 12.562801, 12.561524 (170, 148, 118 IPOPT iterations),
    # 5.66e-3, 2.10e-3, 8.2e-4 s above 12.5607; the bounds are those excesses + 25 %.  Worse local
    # optima seen on single intervals: 15.45, 16.32 s.  At K = 80 the bound excludes 12.5654.
    sol = ocp.solve(Quadrotor(), "lg", nodes=4, intervals=K, verify=False)
    assert sol.success
    assert QUADROTOR_TF < sol.tf < QUADROTOR_TF + excess


@pytest.mark.slow
def test_quadrotor_refinement_reaches_the_converged_optimum():
    # LG refined from 10 x 4 with the control regularization 1e-4 (the weight that hardly moves
    # the answer, docs/mesh-refinement.md).  Measured, mesh iterations 0-7 (24.6 s): tf 12.575307,
    # 12.563324, 12.561171, 12.560642, 12.560708, 12.560696, 12.560700, 12.5607001 s; continued to
    # iteration 19 (max error 9.1e-6) every tf stayed within 12.5606964 - 12.5607021.  The
    # tolerance, 1e-5 s (8e-7 relative), holds that spread and excludes 12.5654 by 470 times.
    with pytest.warns(ocp.OcpWarning, match="max_mesh_iterations"):
        sol = ocp.solve(Quadrotor(), "lg", mesh_tolerance=1e-5, max_mesh_iterations=8, verify=False,
                        mesh_options={"regularization": 1e-4, "max_time_s": 900})
    # stopped at the cap above the tolerance: not a success, the last mesh's (solved) NLP returned
    assert sol.status == "mesh_not_converged" and not sol.success and len(sol.mesh_history) == 8
    assert sol.stats["mesh_nlp_status"] == "optimal"
    assert abs(sol.tf - QUADROTOR_TF) < 1e-5
    assert abs(sol.tf - Quadrotor().reference.value) <= 2 * Quadrotor().reference.tolerance * QUADROTOR_TF


def _private_lgr():
    """A minimal LGR scheme (test only): the loop must work for any pseudospectral Transcription."""
    from transcriptions.base import Scheme, Transcription
    from transcriptions.nodes import differentiation_matrix_at

    class _LGR(Transcription):
        name = "lgr-test"
        default_nodes = 10
        min_nodes = 1

        def scheme(self, n):
            x, w = legendre_gauss_radau(n)                 # n points, x[0] = -1
            support = np.r_[x, 1.0]
            D = differentiation_matrix_at(support, x)      # n x (n+1)
            return Scheme(support, np.r_[np.ones(n, bool), False], D, np.eye(n), w,
                          np.ones(n + 1, bool))
    return _LGR


def test_refinement_works_for_another_pseudospectral_scheme():
    lgr = _private_lgr()
    uniform = ocp.solve(Brach(), lgr, nodes=12, intervals=1, verify=False)
    assert abs(uniform.tf - 1.8016031) < 1e-6        # the private scheme is a working LGR
    sol = ocp.solve(DoubleIntegrator(), lgr, nodes=4, mesh=[0.27, 0.41, 0.32], mesh_tolerance=1e-6,
                    max_mesh_iterations=25)
    assert sol.stats["mesh_converged"] and sol.transcription == "lgr-test"
    assert abs(sol.tf - 2.0) < 1e-6


@pytest.mark.slow
def test_quadrotor_refinement_keeps_the_best_optimum():
    # default initial mesh 10 x 4, tolerance 1e-6, two mesh iterations, no regularization (the
    # full run is in docs/mesh-refinement.md: on this bang-bang problem the error decays only
    # algebraically).  Measured: tf 12.578809 then 12.565056 s (1.81e-2 and 4.36e-3 above the
    # converged 12.5607; the bounds: those + 25 %): the refinement stays on the best optimum's
    # branch (worse local optima: 15.45, 16.32 s) and gets closer; two meshes do not converge
    with pytest.warns(ocp.OcpWarning, match="max_mesh_iterations"):
        sol = ocp.solve(Quadrotor(), "lg", mesh_tolerance=1e-6, max_mesh_iterations=2, verify=False)
    hist = sol.mesh_history
    assert not sol.stats["mesh_converged"] and sol.stats["mesh_stop_reason"] == "max_mesh_iterations"
    assert [h["intervals"] for h in hist][0] == 10 and hist[1]["intervals"] > 30   # split (h)
    assert hist[1]["max_error"] < hist[0]["max_error"]
    assert all(QUADROTOR_TF < h["final_time"] < QUADROTOR_TF + 2.3e-2 for h in hist)
    assert hist[1]["final_time"] < hist[0]["final_time"]
    assert QUADROTOR_TF < sol.tf < QUADROTOR_TF + 5.5e-3
    assert sol.status == "mesh_not_converged" and not sol.success and sol.stats["mesh_nlp_status"] == "optimal"


@pytest.mark.parametrize("problem,transcription,optimum", [
    ("brachistochrone", "hermite-simpson", 1.80160312245), ("orbit-raising", "trapezoidal", 1.5252777)])
def test_segment_transcriptions_refine_each_segment_on_its_own_error(problem, transcription, optimum):
    # trapezoidal / Hermite-Simpson lay an interval of degree d out as d segments and estimate the
    # error per segment: the mesh is kept in segments, so every error meets its own interval (before,
    # the update read the first K of the errors: the refinement stalled, e.g. Hermite-Simpson on the
    # brachistochrone at 5.9e-6 and on orbit raising at 4.1e-3 with the mesh unchanged)
    sol = ocp.solve(problem, transcription=transcription, mesh_tolerance=1e-6, max_mesh_iterations=6)
    assert sol.stats["mesh_converged"], sol.stats["mesh_stop_reason"]
    for h in sol.mesh_history:
        assert len(h["errors"]) == h["intervals"] == h["nodes"]
    errs = [h["max_error"] for h in sol.mesh_history]
    assert all(b < a for a, b in zip(errs, errs[1:]))
    assert abs(sol.objective - optimum) / optimum < 1e-5
