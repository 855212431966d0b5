"""A prepared re-plan warm-started from a solution runs with the backend's re-plan options.

``Backend.replan_options()`` (default none; IPOPT: the monotone barrier rule from ``mu_init`` 1e-4,
warm-start pushes 1e-3) is applied by ``plan.solve(guess=sol)`` when the solution's multipliers are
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
from solvers.ipopt import REPLAN_MU_INIT, REPLAN_PUSH, WARM_START_PUSHES, Ipopt

#: the first moved target of benchmarks/prepared_resolve.py (seed 0)
MOVED = {"x": 2.055, "y": 95.396, "z": 90.819}


def test_the_base_backend_declares_none():
    assert Backend().replan_options() == {}


def test_ipopt_declares_the_monotone_rule_with_pushes():
    declared = Ipopt().replan_options()
    assert declared["mu_strategy"] == "monotone"
    assert declared["mu_init"] == REPLAN_MU_INIT
    assert all(declared[k] == REPLAN_PUSH for k in WARM_START_PUSHES)


def test_a_backend_without_the_method_is_kept():
    class Plain:                      # a duck-typed plugin backend: options, no replan_options
        name, options, explicit_options = "plain", {"tol": 1e-8}, frozenset()

    plain = Plain()
    assert replan_options_applied(plain) == {}
    assert replan_backend(plain) is plain


def test_the_callers_options_are_kept():
    backend = Ipopt(mu_strategy="adaptive", mu_init=1e-6)
    applied = replan_options_applied(backend)
    assert "mu_strategy" not in applied and "mu_init" not in applied
    assert applied == {k: REPLAN_PUSH for k in WARM_START_PUSHES}
    replan = replan_backend(backend)
    assert replan.options["mu_strategy"] == "adaptive"
    assert replan.session_options(True)["mu_init"] == 1e-6
    assert replan.session_options(True)["warm_start_bound_push"] == REPLAN_PUSH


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
    assert "'mu_strategy': 'monotone'" in replan.stats["solver_options"]
    assert "'mu_strategy': 'adaptive'" in first.stats["solver_options"]
    assert plan.backend.options["mu_strategy"] == "adaptive"       # the plan's own backend unchanged
    assert replan.success


def test_the_callers_mu_strategy_is_kept_on_a_replan():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plan = ocp.prepare("brachistochrone", transcription="lg", nodes=20, solver="ipopt", mu_strategy="adaptive")
        first = plan.solve(verify=False)
        replan = plan.solve(final={"x": 10.3, "y": 4.8}, guess=first, verify=False)
    assert "mu_strategy" not in replan.stats["replan_options"]
    assert "'mu_strategy': 'adaptive'" in replan.stats["solver_options"]
    assert replan.stats["replan_options"]["mu_init"] == REPLAN_MU_INIT


def test_a_primal_start_takes_the_plans_backend():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plan = ocp.prepare("brachistochrone", transcription="lg", nodes=20, solver="ipopt", warm_start=False)
        first = plan.solve(verify=False)
        replan = plan.solve(final={"x": 10.3, "y": 4.8}, guess=first, verify=False)
    assert replan.stats["warm_start"] is False and replan.stats["replan_options"] == {}
    assert "'mu_strategy': 'adaptive'" in replan.stats["solver_options"]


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
        assert sol.success and "'mu_strategy': 'adaptive'" in sol.stats["solver_options"]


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
