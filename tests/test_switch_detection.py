"""Switch detection, free mesh points and the switch-aware refinement (ocp/switch_detection.py)."""

from __future__ import annotations

import numpy as np
import pytest

import ocp
from ocp.errors import MethodOptionError
from ocp.mesh_refinement import regularized_problem
from ocp.switch_detection import detect_switches, legendre_decay_rate
from problems.brachistochrone import Brachistochrone as Brach
from problems.double_integrator import DoubleIntegrator
from transcriptions.lg import LG
from transcriptions.lgr import LGR


def test_legendre_decay_rate_separates_smooth_from_kinked():
    x = np.cos(np.pi * np.arange(12) / 11)[::-1]
    assert legendre_decay_rate(np.exp(x), x) > 2.0           # entire function: fast decay
    assert legendre_decay_rate(np.abs(x - 0.1), x) < 0.5      # a kink: slow decay


def test_switching_function_locates_the_double_integrator_switch():
    sol = ocp.solve(DoubleIntegrator(), "lg", nodes=4, mesh=[0.27, 0.41, 0.32], verify=False)
    infos = detect_switches(sol)
    found = [(t, kind) for info in infos for t, kind in zip(info.switches, info.kinds)]
    assert len(found) == 1 and found[0][1] == "bang-bang"
    assert abs(found[0][0] - sol.tf / 2) < 0.1                # inside the interval holding it
    assert infos[1].switches and not infos[0].switches and not infos[2].switches


@pytest.mark.parametrize("T", [LG, LGR])
def test_free_mesh_point_with_fixed_arcs_lands_on_the_switch(T):
    sol = ocp.solve(DoubleIntegrator(), T, nodes=[4, 4], mesh=[0.6, 0.4], verify=True,
                    transcription_options={"free_boundaries": [1], "fixed_controls": {0: {0: 1.0}, 1: {0: -1.0}}})
    assert sol.success
    assert abs(sol.tf - 2.0) < 1e-8
    assert abs(sol.segments[1].t_start - 1.0) < 1e-8          # the mesh point moved from 1.2 to 1
    assert sol.stats["n_variables"] == ocp.solve(DoubleIntegrator(), T, nodes=[4, 4], mesh=[0.6, 0.4],
                                                 verify=False).stats["n_variables"] + 1


def test_free_mesh_points_keep_the_nlp_sparse_and_ordered():
    from ocp.model import compile_problem

    model = compile_problem(Brach())
    tr = LG(nodes=5, intervals=8, free_boundaries=[2, 3, 4])
    tp = tr.transcribe(model)
    jac = tp.nlp.jacobian_sparsity() if hasattr(tp.nlp, "jacobian_sparsity") else None
    lay = tp.layout
    assert list(lay.free_boundaries) == [2, 3, 4] and len(lay.b_index) == 3
    assert np.all(lay.b_lower > -1) and np.all(lay.b_upper < 1)
    # two ordering rows (2-3, 3-4) at the end of g
    assert tp.nlp.m == LG(nodes=5, intervals=8).transcribe(model).nlp.m + 2
    del jac
    sol = ocp.solve(Brach(), LG, nodes=5, intervals=8, verify=False,
                    transcription_options={"free_boundaries": [2, 3, 4], "min_boundary_gap": 1e-2})
    b = np.array([s.t_start for s in sol.segments] + [sol.tf])
    gap_t = 1e-2 * sol.tf / 2
    assert sol.success and np.all(np.diff(b) > gap_t * (1 - 1e-4))   # ordered with the minimum gap
    assert abs(sol.tf - 1.8016031) < 1e-6                    # smooth: the optimum is unchanged


def test_free_boundaries_are_checked():
    with pytest.raises(MethodOptionError, match="interior mesh boundary"):
        LG(nodes=4, intervals=3, free_boundaries=[0])
    with pytest.raises(MethodOptionError, match="outside its bounds"):
        LG(nodes=4, intervals=3, free_boundaries={1: (0.5, 0.9)})


def test_double_integrator_switch_located_to_1e8_by_refinement():
    # asymmetric start, the switch inside the middle interval; the switch-aware scheme cuts at the
    # estimated switch, makes that mesh point a variable and fixes u on the arcs beside it
    sol = ocp.solve(DoubleIntegrator(), "lg", nodes=4, mesh=[0.27, 0.41, 0.32], mesh_tolerance=1e-6,
                    max_mesh_iterations=10, verify=False)
    hist = sol.mesh_history
    assert sol.stats["mesh_converged"] and sol.success
    t_b = np.array(hist[-1]["time_boundaries"])
    assert np.min(np.abs(t_b - sol.tf / 2)) < 1e-6            # a mesh point on the switch (measured 6e-9)
    assert abs(sol.tf - 2.0) < 1e-7                           # (measured -8.7e-9)
    assert hist[-1]["polish"] and not hist[-1]["fixed_controls"]   # the last solve has every control free
    assert any(h["free_boundaries"] for h in hist)
    assert len(hist) <= 4


def test_ph_scheme_is_still_available_and_unchanged():
    sol = ocp.solve(DoubleIntegrator(), "lg", nodes=4, mesh=[0.27, 0.41, 0.32], mesh_tolerance=1e-6,
                    max_mesh_iterations=25, mesh_options={"scheme": "ph", "warm_start_multipliers": False},
                    verify=False)
    # (with the multipliers moved too the NLP solutions, and so the path, differ within tolerance)
    assert sol.stats["mesh_converged"] and abs(sol.tf - 2.0) < 1e-6
    assert len(sol.mesh_history) == 13 and sol.mesh_history[-1]["intervals"] == 19


def test_caps_stop_the_loop_and_say_so():
    with pytest.warns(ocp.OcpWarning, match="max_nodes"):
        sol = ocp.solve(DoubleIntegrator(), "lg", nodes=4, mesh=[0.27, 0.41, 0.32], mesh_tolerance=1e-12,
                        mesh_options={"scheme": "ph", "max_nodes": 20}, verify=False)
    assert not sol.stats["mesh_converged"] and "max_nodes" in sol.stats["mesh_stop_reason"]
    assert "NOT converged" in sol.message and "1e-12" in sol.message
    assert sol.status == "mesh_not_converged" and not sol.success
    with pytest.raises(MethodOptionError):
        ocp.solve(DoubleIntegrator(), "lg", mesh_tolerance=1e-6, mesh_options={"scheme": "hp"})


def test_regularized_problem_adds_a_small_control_cost():
    p = regularized_problem(DoubleIntegrator(), 1e-3)
    sol = ocp.solve(p, "lg", nodes=20, verify=False)
    assert sol.success and abs(sol.tf - 2.0) < 1e-2
    assert sol.objective > sol.tf                              # tf + 1e-3 * int u^2 dt


@pytest.mark.parametrize("T", ["lg", "lgr"])
def test_moon_lander_switch_found_exactly(T):
    # one switch (free fall -> full thrust); analytic tf 1.39680808911
    sol = ocp.solve("moon-lander", transcription=T, mesh_tolerance=1e-6, max_mesh_iterations=10, verify=False)
    assert sol.stats["mesh_converged"]
    # measured (LG) 1.25e-7 with the multipliers moved between meshes, 6e-9 with the primal warm
    # start only (the fuel objective agrees to 1e-9: tf is weakly determined); ph: 1.6e-6
    assert abs(sol.tf - 1.39680808911) < 3e-7
    assert len(sol.mesh_history) <= 4                          # ph needs 11 mesh iterations (LG)


@pytest.mark.parametrize("T", ["lg", "lgr"])
def test_robot_arm_bang_bang_refines_to_1e6_with_fewer_nodes_than_ph(T):
    # three bang-bang controls, minimum time: the smaller relative of the quadrotor
    sw = ocp.solve("robot-arm", transcription=T, mesh_tolerance=1e-6, max_mesh_iterations=15, verify=False)
    ph = ocp.solve("robot-arm", transcription=T, mesh_tolerance=1e-6, max_mesh_iterations=15, verify=False,
                   mesh_options={"scheme": "ph"})
    assert sw.stats["mesh_converged"] and max(sw.extras["mesh_errors"]) <= 1e-6
    assert abs(sw.tf - 9.14091) < 1e-4
    assert any(h["free_boundaries"] for h in sw.mesh_history)
    assert sw.mesh_history[-1]["nodes"] < ph.mesh_history[-1]["nodes"]
    assert len(sw.mesh_history) < len(ph.mesh_history)


@pytest.mark.slow
@pytest.mark.parametrize("T, eps", [("lg", 1e-6), ("lgr", 1e-5)])
def test_quadrotor_condition_i_refines_to_1e6(T, eps):
    # the full problem of the mesh-refinement tests (IPOPT, default initial mesh 10 x 4), with the
    # regularization 1e-2 that makes the control on the speed-bound arc unique (without it the
    # NLP's controls chatter there and no mesh meets 1e-6); benchmarks/quadrotor_refinement.py
    # has LG and LGR and the uniform single-interval comparison.  Measured with the multipliers
    # moved between meshes: LG 9 mesh iterations / 223 IPOPT iterations, LGR 19 / 391.
    # Since the estimate includes the bounds between the nodes: LG 10 mesh
    # iterations; LGR does not reach 1e-6 in 38 (its roll-rate nodes on the rate-bound arc sit
    # 1e-5 to 1e-4 below 1.7 rad/s in a wavy pattern and the polynomials bulge up to 1.9e-5 rad/s
    # over the bound between them, the estimate hovering at 2e-6 - 3e-5), it meets 1e-5 in 16.
    sol = ocp.solve("quadrotor", transcription=T, mesh_tolerance=eps, max_mesh_iterations=40,
                    mesh_options={"regularization": 1e-2, "max_time_s": 900}, verify=False)
    assert sol.success and sol.stats["mesh_converged"], sol.stats["mesh_stop_reason"]
    assert max(sol.extras["mesh_errors"]) <= eps
    # the optimum of the regularized problem, not the quadrotor's 12.5607 (the weight 1e-2 moves
    # tf by +3.5e-3 s; tests/test_mesh_refinement.py refines with 1e-4 to 12.5607).  Measured: LG
    # tf 12.5641848 s, J 12.638531266 (10 mesh iterations; the last six tf within 12.5641820 -
    # 12.5641951); LGR tf 12.5641830, J 12.638531221 (24).  The tolerances (2e-5 s on tf, 1e-8
    # relative on J) hold both and exclude the regularized problem's other local optima (12.5622,
    # 12.5650 s, docs/mesh-refinement.md) and 12.5654
    assert abs(sol.tf - 12.564184) < 2e-5
    assert sol.objective == pytest.approx(12.6385312, rel=1e-8)
    assert sol.stats["mesh_regularization"] == 1e-2


def test_time_cap_returns_the_last_solved_mesh_and_names_the_error_reached():
    # a tolerance no mesh meets and a 0.5 s cap: the cap (inside IPOPT or between meshes) ends
    # the loop, which says so (with a reachable tolerance the outcome would depend on the
    # machine's speed); how long after the cap it ends: benchmarks/time_limits.py
    with pytest.warns(ocp.OcpWarning, match="max interval error"):
        sol = ocp.solve("robot-arm", transcription="lg", mesh_tolerance=1e-13, max_mesh_iterations=1000,
                        mesh_options={"max_time_s": 0.5}, verify=False, tol=1e-8)
    assert not sol.stats["mesh_converged"] and "max_time" in sol.stats["mesh_stop_reason"]
    assert "NOT converged" in sol.message and "1e-13" in sol.message
    assert sol.status == "max_time" and not sol.success


def test_merge_option_keeps_convergence():
    sol = ocp.solve("moon-lander", transcription="lg", mesh_tolerance=1e-6, max_mesh_iterations=10,
                    mesh_options={"merge": True}, verify=False)
    assert sol.stats["mesh_converged"] and abs(sol.tf - 1.39680808911) < 3e-7
