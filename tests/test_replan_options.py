"""A prepared re-plan warm-started from a solution runs with the backend's re-plan options.

``Backend.replan_options()`` (default none; IPOPT: the primal point pushed 1e-2 inside its bounds,
``warm_start_bound_push`` and ``warm_start_bound_frac``) is applied by ``plan.solve(guess=sol)`` when the solution's multipliers are
moved, except the options the caller set; cold solves, primal-only starts, mesh refinement and grid
sequencing never see it.  Iteration counts only: no timing here.
"""

from __future__ import annotations

import warnings

import pytest

import ocp
from ocp.prepare import replan_backend, replan_options_applied
from problems.quadrotor import Quadrotor
from solvers.base import Backend
from solvers.ipopt import REPLAN_BOUND_PUSH, Ipopt

#: the first moved target of benchmarks/prepared_resolve.py (seed 0)
MOVED = {"x": 2.055, "y": 95.396, "z": 90.819}


def test_the_base_backend_declares_none():
    assert Backend().replan_options() == {}


def test_ipopt_declares_the_primal_bound_push():
    assert Ipopt().replan_options() == {"warm_start_bound_push": REPLAN_BOUND_PUSH,
                                        "warm_start_bound_frac": REPLAN_BOUND_PUSH}
    replan = replan_backend(Ipopt(warm_start=True))
    warm = replan.session_options(True)
    assert warm["warm_start_bound_push"] == warm["warm_start_bound_frac"] == REPLAN_BOUND_PUSH
    assert warm["warm_start_mult_bound_push"] == 1e-9            # the warm-start mode's, kept
    assert warm["mu_strategy"] == "adaptive" and replan.stall_rule() is not None
    assert "warm_start_bound_push" not in replan.session_options(False)   # a cold solve: none


def test_a_backend_without_the_method_is_kept():
    class Plain:                      # a duck-typed plugin backend: options, no replan_options
        name, options, explicit_options = "plain", {"tol": 1e-8}, frozenset()

    plain = Plain()
    assert replan_options_applied(plain) == {}
    assert replan_backend(plain) is plain


def test_the_callers_options_are_kept():
    backend = Ipopt(warm_start_bound_push=1e-9, mu_strategy="monotone")
    assert replan_options_applied(backend) == {"warm_start_bound_frac": REPLAN_BOUND_PUSH}
    replan = replan_backend(backend)
    assert replan.options["mu_strategy"] == "monotone"
    assert replan.session_options(True)["warm_start_bound_push"] == 1e-9
    assert replan.session_options(True)["warm_start_bound_frac"] == REPLAN_BOUND_PUSH
    everything = Ipopt(warm_start_bound_push=1e-9, warm_start_bound_frac=1e-9)
    assert replan_backend(everything) is everything


@pytest.fixture(scope="module")
def brachistochrone_plan():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plan = ocp.prepare("brachistochrone", transcription="lg", nodes=20, solver="ipopt")
        first = plan.solve(verify=False)
        replan = plan.solve(final={"x": 10.3, "y": 4.8}, guess=first, verify=False)
        return plan, first, replan


def test_a_warm_replan_takes_the_replan_options(brachistochrone_plan):
    plan, first, replan = brachistochrone_plan
    assert first.stats["warm_start"] is False and first.stats["replan_options"] == {}
    assert replan.stats["warm_start"] is True
    assert replan.stats["replan_options"] == Ipopt().replan_options()
    assert f"'warm_start_bound_push': {REPLAN_BOUND_PUSH!r}" in replan.stats["solver_options"]
    assert "warm_start_bound_push" not in first.stats["solver_options"]
    assert "warm_start_bound_push" not in plan.backend.native_options     # the plan's own backend unchanged
    assert replan.success


def test_the_callers_push_is_kept_on_a_replan():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plan = ocp.prepare("brachistochrone", transcription="lg", nodes=20, solver="ipopt",
                           options={"warm_start_bound_push": 1e-9})
        first = plan.solve(verify=False)
        replan = plan.solve(final={"x": 10.3, "y": 4.8}, guess=first, verify=False)
    assert replan.stats["replan_options"] == {"warm_start_bound_frac": REPLAN_BOUND_PUSH}
    assert "'warm_start_bound_push': 1e-09" in replan.stats["solver_options"]


def test_a_primal_start_takes_the_plans_backend():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plan = ocp.prepare("brachistochrone", transcription="lg", nodes=20, solver="ipopt", warm_start=False)
        first = plan.solve(verify=False)
        replan = plan.solve(final={"x": 10.3, "y": 4.8}, guess=first, verify=False)
    assert replan.stats["warm_start"] is False and replan.stats["replan_options"] == {}
    assert "warm_start_bound_push" not in replan.stats["solver_options"]


def test_refinement_and_sequencing_never_ask(monkeypatch):
    def refuse(self):
        raise AssertionError("replan_options asked outside a prepared re-plan")

    monkeypatch.setattr(Ipopt, "replan_options", refuse)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        refined = ocp.solve("brachistochrone", transcription="lg", solver="ipopt", mesh_tolerance=1e-7,
                            max_mesh_iterations=4, verify=False)
        sequenced = ocp.solve("brachistochrone", transcription="lg", nodes=10, intervals=8, solver="ipopt",
                              grid_sequencing=True, verify=False)
    assert refined.stats["mesh_iterations"] >= 2       # warm-started mesh iterations ran
    assert len(sequenced.stats["grid_sequencing"]) >= 1
    for sol in (refined, sequenced):
        assert sol.success and "warm_start_bound_push" not in sol.stats["solver_options"]


@pytest.mark.parametrize("intervals", [1, 2], ids=["lg-30x1", "lg-20x2"])
def test_a_moved_quadrotor_target_takes_fewer_iterations_warm(intervals):
    method = {"transcription": "lg", "nodes": 30 if intervals == 1 else 20, "intervals": intervals, "solver": "ipopt"}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plan = ocp.prepare(Quadrotor(), **method)
        first = plan.solve(verify=False)
        warm = plan.solve(final=MOVED, guess=first, verify=False)
        cold = ocp.solve(Quadrotor(target=(MOVED["x"], MOVED["y"], MOVED["z"])), verify=False, **method)
    assert warm.status == cold.status == "optimal"
    assert warm.stats["iterations"] < cold.stats["iterations"]
    assert abs(warm.objective - cold.objective) <= 1e-4 * abs(cold.objective)
