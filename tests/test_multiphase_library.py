"""The multi-phase library problems: each reaches its reference optimum with its default method
(Goddard three-phase: the analytic PMP value, which YAPSS publishes too; the finite-burn orbit
raise: a recomputation, docs/problems.md); the Goddard singular arc with LG and LGR; the quadrotor's waypoint mission
against the single-phase quadrotor.

One section per problem (kept apart so that other multi-phase problems can be added here
without touching these tests).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import ocp
from ocp import registry


def _rel(a: float, b: float) -> float:
    return abs(a - b) / abs(b)


# -- goddard-three-phase ------------------------------------------------------------------

def test_goddard_three_phase_default_method_reaches_the_analytic_optimum():
    mission = registry.get("problems", "goddard-three-phase")()
    assert mission.reference.kind == "analytic" and mission.reference.published[0].value == mission.published_optimum
    sol = ocp.solve(mission)
    assert sol.success, sol.message
    assert sol.sense == "max"
    assert _rel(sol.objective, mission.published_optimum) <= mission.tolerance == 1e-7
    # the switching times of the PMP construction (published to 7 digits)
    assert sol.phases["boost"].tf == pytest.approx(13.751270, abs=1e-6)
    assert sol.phases["singular"].tf == pytest.approx(21.987363, abs=1e-6)
    assert sol.final_time == pytest.approx(mission.published_final_time, abs=1e-6)
    v = sol.verify()
    assert max(v["link_errors"].values()) < 1e-9


@pytest.mark.parametrize("singular", ["surface", "thrust-law"])
@pytest.mark.parametrize("transcription", ["lgr", "lg"])
def test_goddard_three_phase_singular_arc_with_lg_and_lgr(transcription, singular):
    """Both formulations of the singular arc, with both pseudospectral transcriptions, within
    1e-7 of h_f* (measured: 1e-12 to 1e-11), and on the singular surface where the arc starts.

    LGR collocates the phase's first node (GPOPS-II form: its +1 end is the non-collocated
    one), LG neither end; the start of the arc lies on the surface S = 0 either way: by the
    boundary constraint in the thrust-law form, by optimality in the surface form (the
    optimal arc leaves the full-thrust arc on the surface)."""
    mission = registry.get("problems", "goddard-three-phase")(singular=singular)
    sol = ocp.solve(mission, transcription=transcription, nodes=10, intervals=1)
    assert sol.success, sol.message
    assert _rel(sol.objective, mission.published_optimum) <= 1e-7
    arc = mission.phases["singular"]
    h, v, m = sol.phases["singular"].state_values[0]
    # S = m g - ... is about m g = 42 lbf at the switch: relative 1e-7
    assert abs(float(arc.surface(h, v, m))) < 4e-6
    assert sol.phases["boost"].tf == pytest.approx(13.751270, abs=1e-6)


def test_goddard_three_phase_surface_row_where_lgr_collocates_is_redundant_but_harmless():
    """The surface condition as a boundary row at the arc's start duplicates LGR's path row at
    its first (collocated) node: the two rows are linearly dependent; IPOPT copes (measured
    -2.8e-12 in 9 iterations at 10 nodes; docs/problems.md)."""
    mission = registry.get("problems", "goddard-three-phase")(singular="surface", surface_ends="start")
    sol = ocp.solve(mission, transcription="lgr", nodes=10, intervals=1)
    assert sol.success
    assert _rel(sol.objective, mission.published_optimum) <= 1e-7


def test_goddard_three_phase_reuses_the_single_phase_dynamics():
    from problems.goddard import Goddard

    mission = registry.get("problems", "goddard-three-phase")()
    single = Goddard(variant="6a")
    x, u = np.array([5000.0, 700.0, 1.5]), np.array([150.0])
    for arc in mission.phases.values():
        assert isinstance(arc, Goddard)
        np.testing.assert_array_equal(np.asarray(arc.dynamics(x, u, 0.0, []), float),
                                      np.asarray(single.dynamics(x, u, 0.0, []), float))
    with pytest.raises(ocp.ProblemDefinitionError, match="singular"):
        registry.get("problems", "goddard-three-phase")(singular="bang")
    with pytest.raises(ocp.ProblemDefinitionError, match="surface_ends"):
        registry.get("problems", "goddard-three-phase")(surface_ends="middle")
    with pytest.raises(ocp.ProblemDefinitionError, match="applies to singular='surface' only"):
        registry.get("problems", "goddard-three-phase")(singular="thrust-law", surface_ends="end")


# -- finite-burn-orbit-raise --------------------------------------------------------------

def test_finite_burn_orbit_raise_default_method_reaches_the_recomputed_optimum():
    mission = registry.get("problems", "finite-burn-orbit-raise")()
    assert mission.reference.kind == "recomputed"
    sol = ocp.solve(mission)
    assert sol.success, sol.message
    assert mission.tolerance == 1e-6
    assert _rel(sol.objective, mission.published_optimum) <= mission.tolerance
    # Dymos' own assertion: 0.3995 with rtol 2e-3
    assert sol.objective == pytest.approx(0.3995, rel=2e-3)
    burn1, coast, burn2 = (sol.phases[n] for n in ("burn1", "coast", "burn2"))
    # the final circular orbit
    assert burn2.states["r"][-1] == pytest.approx(3.0, abs=1e-9)
    assert burn2.states["vt"][-1] == pytest.approx(math.sqrt(1 / 3), abs=1e-9)
    # the thrust acceleration continues from burn1 to burn2 across the coast
    assert burn2.states["accel"][0] == pytest.approx(burn1.states["accel"][-1], abs=1e-9)
    assert "accel" not in coast.states and not coast.control_names
    v = sol.verify()
    assert max(v["link_errors"].values()) < 1e-9
    assert set(v["link_errors"]) >= {"burn1->burn2:accel", "coast->burn2:time"}


def test_finite_burn_orbit_raise_agrees_across_transcriptions():
    mission = registry.get("problems", "finite-burn-orbit-raise")()
    sol = ocp.solve(mission, transcription={"burn1": "lg", "coast": "lgr", "burn2": "lg"}, nodes=20)
    assert sol.success
    assert _rel(sol.objective, mission.published_optimum) <= 1e-6
    assert registry.get("problems", "finite-burn-orbit-raise")(r_target=2.5).published_optimum is None


# -- quadrotor-waypoints ------------------------------------------------------------------

def test_quadrotor_waypoints_default_method_flies_through_the_waypoints(tmp_path):
    from problems.quadrotor import Quadrotor
    from problems.quadrotor_waypoints import MESH_CONVERGED_TF

    mission = registry.get("problems", "quadrotor-waypoints")()
    for leg in mission.phases.values():
        assert isinstance(leg, Quadrotor)            # the seed's dynamics and parameters
    sol = ocp.solve(mission)
    assert sol.success, sol.message
    # a uniform mesh per leg: within the tier of the mesh-converged minimum time
    assert _rel(sol.final_time, MESH_CONVERGED_TF) <= mission.tolerance
    assert sol.objective == pytest.approx(sol.final_time, rel=1e-12)   # the last leg's tf
    for leg, wp in (("leg1", mission.waypoints[0]), ("leg2", mission.waypoints[1]), ("leg3", mission.target)):
        s = sol.phases[leg]
        np.testing.assert_allclose([s.states[n][-1] for n in "xyz"], wp, atol=1e-9)
    # at a waypoint only the position is fixed: the velocity passes through it (not zero),
    # continuously
    v = sol.verify()
    assert max(v["link_errors"].values()) < 1e-8
    assert abs(sol.phases["leg1"].states["vz"][-1]) > 1.0
    figs = sol.plot(tmp_path)
    assert "trajectory_3d" in figs and any(p.endswith("trajectory_3d.png") for p in figs.paths)


def test_quadrotor_waypoints_refuse_a_waypoint_outside_the_box():
    with pytest.raises(ocp.UnreachableTargetError, match="waypoint2"):
        registry.get("problems", "quadrotor-waypoints")(waypoint2=(0.0, 150.0, 50.0))


@pytest.mark.slow
def test_quadrotor_waypoints_on_the_single_phase_optimum_reproduce_its_final_time():
    """Waypoints on the refined single-phase optimum's path (at tf/3 and 2 tf/3): that path is
    feasible for the three legs, so started on it the legs reproduce it (within the mesh
    error), and from their own guess they reach it or a better nearby local optimum (the
    quadrotor has several within 1e-3 of each other, docs/quadrotor.md), never a worse one.
    Both refined the way docs/mesh-refinement.md recommends for the quadrotor (LG, tolerance
    1e-6, control regularization 1e-2).  Measured: from the default guess, before the
    constraint-aware mesh estimate, tf 12.5641831 (single) vs 12.5641854 (legs); after
    it the legs land on a better optimum, tf 12.5642 vs 12.5624, J 12.63853 vs 12.63713.  The
    legs' refinement now stops at 10 mesh iterations with error estimates 5.2e-4 (started on the
    path) and 1.3e-4 (own guess) above the 1e-6 tolerance (the estimate sees between-node
    violations).  Started on the path, the legs end on the single-phase optimum
    (tf to 5e-8 with CasADi's OpenBLAS at 2 threads) or, since the solves run with one BLAS
    thread (rounding-level differences over the 10 unconverged mesh iterations), on that
    better optimum (tf 12.562391, J 12.637129, the single-phase path's 12.564185 / 12.638531):
    never on a worse one."""
    from problems.quadrotor import Quadrotor
    from problems.quadrotor_waypoints import QuadrotorWaypoints

    refine = {"transcription": "lg", "mesh_tolerance": 1e-6, "mesh_options": {"regularization": 1e-2}}
    single = ocp.solve(Quadrotor(), **refine)
    assert single.success and single.stats["mesh_converged"], single.message
    tf = single.tf
    at = single.interpolate(np.array([tf / 3.0, 2.0 * tf / 3.0]))["states"]
    w1, w2 = (tuple(float(at[n][i]) for n in "xyz") for i in (0, 1))
    mission = QuadrotorWaypoints(waypoint1=w1, waypoint2=w2)

    # started on the single-phase path, cut at the waypoints
    def leg(a, b):
        t = np.linspace(a, b, 61)
        v = single.interpolate(t)
        return {"t": t, "t0": a, "tf": b, "states": v["states"], "controls": v["controls"]}

    guess = {"leg1": leg(0.0, tf / 3.0), "leg2": leg(tf / 3.0, 2.0 * tf / 3.0), "leg3": leg(2.0 * tf / 3.0, tf)}
    on = ocp.solve(mission, guess=guess, **refine)
    # the cap ends the legs' refinement above the tolerance: not a success, the last mesh solved
    assert on.status == "mesh_not_converged" and on.stats["mesh_nlp_status"] == "optimal", on.message
    same = _rel(on.final_time, tf) <= 5e-6 and _rel(on.objective, single.objective) <= 1e-6
    better = on.objective < single.objective and on.final_time < tf and _rel(on.final_time, tf) <= 1e-3
    assert same or better, (on.final_time, tf, on.objective, single.objective)
    assert on.phases["leg1"].tf == pytest.approx(tf / 3.0, rel=1e-4)
    assert on.phases["leg2"].tf == pytest.approx(2.0 * tf / 3.0, rel=1e-4)

    # from the mission's own guess: not worse than the single-phase path it contains
    sol = ocp.solve(mission, **refine)
    assert sol.status == "mesh_not_converged" and sol.stats["mesh_nlp_status"] == "optimal", sol.message
    assert sol.objective <= single.objective * (1 + 1e-6)
    assert _rel(sol.final_time, tf) <= 1e-3
