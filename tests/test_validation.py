"""Every validation error of the foundation is raised before any solver runs, with a clear message."""

import math

import casadi as ca
import numpy as np
import pytest

import ocp
from ocp.errors import (BoundsError, EvaluationError, MethodOptionError, ProblemDefinitionError,
                        UnknownNameError, UnreachableTargetError)
from ocp.nlp import NLPResult
from solvers.base import Backend


class Tripwire(Backend):
    """A backend that fails the test if it is ever called."""

    name = "tripwire"

    def solve(self, nlp, progress=None) -> NLPResult:  # pragma: no cover - must not run
        raise AssertionError("a solver ran although the input was invalid")


def make(**overrides):
    """A valid double-integrator problem with some attributes replaced."""
    attrs = dict(
        name="di",
        states=[ocp.Variable("x", lower=-10, upper=10), ocp.Variable("v")],
        controls=[ocp.Variable("u", lower=-1, upper=1)],
        initial={"x": 0.0, "v": 0.0},
        final={"x": 1.0, "v": 0.0},
        tf=ocp.FreeTime(lower=0.5, upper=10.0, guess=3.0),
        dynamics=lambda self, x, u, t, p: ca.vertcat(x[1], u[0]),
        terminal_cost=lambda self, t0, x0, tf, xf, p: tf,
    )
    attrs.update(overrides)
    return type("P", (ocp.OptimalControlProblem,), attrs)()


def fails(exc, *words, **solve_kw):
    problem = solve_kw.pop("problem")
    with pytest.raises(exc) as info:
        ocp.solve(problem, solver=Tripwire(), **solve_kw)
    msg = str(info.value)
    for w in words:
        assert w in msg, f"{w!r} not in message: {msg}"
    return msg


def test_valid_problem_reaches_the_solver():
    with pytest.raises(AssertionError, match="a solver ran"):
        ocp.solve(make(), solver=Tripwire(), nodes=5)


def test_dynamics_wrong_dimension():
    p = make(dynamics=lambda self, x, u, t, p: x[1])
    fails(EvaluationError, "dynamics()", "1 components", "2 states", "x, v", problem=p)


def test_lower_greater_than_upper():
    p = make(states=[ocp.Variable("x", lower=5, upper=-5), ocp.Variable("v")])
    fails(BoundsError, "'x'", "lower bound 5", "upper bound -5", problem=p)


def test_nan_bound():
    p = make(controls=[ocp.Variable("u", lower=math.nan, upper=1)])
    fails(BoundsError, "'u'", "NaN", problem=p)


def test_fixed_initial_value_outside_bounds():
    p = make(initial={"x": 20.0, "v": 0.0})
    fails(UnreachableTargetError, "initial", "x = 20", "[-10, 10]", problem=p)


def test_fixed_final_value_outside_bounds():
    p = make(final={"x": -11.0})
    fails(UnreachableTargetError, "final", "x = -11", problem=p)


def test_unknown_name_in_initial():
    p = make(initial={"position": 0.0})
    fails(ProblemDefinitionError, "'position'", "not a state", "x, v", problem=p)


def test_unknown_name_in_final():
    p = make(final={"speed": 0.0})
    fails(ProblemDefinitionError, "'speed'", "not a state", problem=p)


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_fixed_value(bad):
    p = make(final={"x": bad})
    fails(ProblemDefinitionError, "final['x']", "not finite", problem=p)


@pytest.mark.parametrize("nodes", [0, -3])
def test_nodes_below_one(nodes):
    fails(MethodOptionError, "nodes", ">= 1", problem=make(), nodes=nodes)


def test_nodes_not_an_integer():
    fails(MethodOptionError, "nodes", "whole number", problem=make(), nodes=2.5)


def test_intervals_below_one():
    fails(MethodOptionError, "intervals", problem=make(), intervals=0)


def test_unknown_transcription_lists_available():
    fails(UnknownNameError, "unknown transcription 'gauss'", "lg", problem=make(), transcription="gauss")


def test_unknown_solver_lists_available():
    with pytest.raises(UnknownNameError) as info:
        ocp.solve(make(), solver="snopt")
    assert "unknown solver 'snopt'" in str(info.value) and "ipopt" in str(info.value)


def test_duplicate_names():
    p = make(controls=[ocp.Variable("x", -1, 1)])
    fails(ProblemDefinitionError, "'x'", "declared twice", problem=p)


def test_free_time_inverted_bounds():
    p = make(tf=ocp.FreeTime(lower=5.0, upper=1.0))
    fails(BoundsError, "tf", "lower bound 5.0 > upper bound 1.0", problem=p)


def test_free_time_guess_outside_bounds():
    p = make(tf=ocp.FreeTime(lower=1.0, upper=2.0, guess=7.0))
    fails(BoundsError, "guess 7.0", "tf", problem=p)


def test_final_time_not_after_initial_time():
    p = make(t0=2.0, tf=1.0)
    fails(BoundsError, "final time", "initial", problem=p)


def test_dynamics_raises():
    def dyn(self, x, u, t, p):
        raise ZeroDivisionError("boom")
    fails(EvaluationError, "dynamics() raised ZeroDivisionError", "boom", problem=make(dynamics=dyn))


def test_dynamics_uses_numpy_functions():
    p = make(dynamics=lambda self, x, u, t, p: ca.vertcat(np.sin(x[1]), u[0]) * math.cos(x[0]))
    fails(EvaluationError, "dynamics()", "CasADi operations", problem=p)


def test_running_cost_not_scalar():
    p = make(running_cost=lambda self, x, u, t, p: ca.vertcat(u[0], u[0]))
    fails(EvaluationError, "running_cost()", "scalar", problem=p)


def test_path_constraint_malformed_item():
    p = make(path_constraints=lambda self, x, u, t, p: [(x[0], 0.0)])
    fails(ProblemDefinitionError, "path_constraints()", "(expression, lower, upper)", problem=p)


def test_path_constraint_inverted_bounds():
    p = make(path_constraints=lambda self, x, u, t, p: [(x[0] + x[1], 1.0, -1.0)])
    fails(BoundsError, "path_constraints()", "lower bound", problem=p)


def test_boundary_constraint_bound_shape():
    p = make(boundary_constraints=lambda self, t0, x0, tf, xf, p: [(xf, [0, 0, 0], 1.0)])
    fails(ProblemDefinitionError, "boundary_constraints()", "2 expressions", problem=p)


def test_nan_at_initial_guess():
    p = make(dynamics=lambda self, x, u, t, p: ca.vertcat(x[1], ca.sqrt(x[1] - 1) + u[0]))
    fails(EvaluationError, "dynamics()", "nan", "initial guess", "'v'" if False else "v", problem=p)


def test_no_states():
    p = make(states=[], initial={}, final={})
    fails(ProblemDefinitionError, "no states", problem=p)


def test_variable_not_a_variable():
    p = make(controls=[("u", -1, 1)])
    fails(ProblemDefinitionError, "controls[0]", "ocp.Variable", problem=p)


def test_invalid_variable_name():
    p = make(controls=[ocp.Variable("1u", -1, 1)])
    fails(ProblemDefinitionError, "invalid name '1u'", problem=p)


def test_class_instead_of_instance_is_instantiated_and_validated():
    cls = type(make(final={"nope": 1.0}))
    fails(ProblemDefinitionError, "'nope'", problem=cls)


def test_not_a_problem():
    with pytest.raises(ProblemDefinitionError, match="expected an ocp.OptimalControlProblem"):
        ocp.solve(object(), solver=Tripwire())


def test_unknown_solver_option_warns_with_known_options():
    from ocp.errors import UnknownOptionWarning

    with pytest.warns(UnknownOptionWarning, match="tripwire.*no option 'tolerance'"):
        with pytest.raises(AssertionError):
            ocp.solve(make(), solver=Tripwire, nodes=4, tolerance=1e-3)


def test_quadrotor_condition_ii_refused_naming_the_bound():
    from problems.quadrotor import CONDITION_II, Quadrotor

    msg = fails(UnreachableTargetError, "position_bound = 120", "position_bound=400",
                problem=Quadrotor(target=CONDITION_II))
    assert "(2.0, 300.0, 300.0)" in msg


def test_quadrotor_rotor_bound_too_small():
    from problems.quadrotor import Quadrotor

    fails(BoundsError, "omega_max = 600", "hover", problem=Quadrotor(omega_max=600))
