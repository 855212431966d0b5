"""Names in problem functions (issue 18): ``x["v"]`` and ``x.v`` next to ``x[1]``."""

from __future__ import annotations

import math

import casadi as ca
import pytest

import ocp


class GainedIntegrator(ocp.OptimalControlProblem):
    """pos' = vel, vel' = gain * acc, rest to rest over [0, 1], min int acc^2 dt, gain in [1, 3].

    With ``u = gain * acc`` this is the minimum-energy double integrator, whose optimum is
    ``u = 6 - 12 t`` with ``int u^2 dt = 12``; so ``int acc^2 dt = 12 / gain^2``, smallest at the
    upper bound: ``gain = 3``, ``J = 12 / 9 = 4/3``.  Every method uses names only.
    """

    name = "gained-integrator"
    states = [ocp.Variable("pos", unit="m"), ocp.Variable("vel", unit="m/s")]
    controls = [ocp.Variable("acc", lower=-50, upper=50)]
    parameters = [ocp.Variable("gain", lower=1.0, upper=3.0, guess=2.0)]
    initial = {"pos": 0.0, "vel": 0.0}
    final = {"vel": 0.0}

    def dynamics(self, x, u, t, p):
        return ca.vertcat(x.vel, p["gain"] * u.acc)

    def running_cost(self, x, u, t, p):
        return u["acc"] ** 2

    def boundary_constraints(self, t0, x0, tf, xf, p):
        return [(xf.pos - x0["pos"], 1.0, 1.0)]

    def path_constraints(self, x, u, t, p):
        return [(x["vel"], -10.0, 10.0)]


def test_names_solve_to_the_analytic_optimum():
    sol = ocp.solve(GainedIntegrator(), transcription="lg", nodes=8, solver="ipopt")
    assert sol.success
    assert sol.parameters["gain"] == pytest.approx(3.0, abs=1e-7)
    # the gain sits at its upper bound: IPOPT's bound relaxation (1e-8 relative) moves J by ~2e-8
    assert sol.objective == pytest.approx(4.0 / 3.0, rel=1e-7)
    assert sol.states["pos"][-1] == pytest.approx(1.0, abs=1e-8)


def test_positional_indexing_keeps_working_next_to_names():
    class Mixed(GainedIntegrator):
        def dynamics(self, x, u, t, p):
            return ca.vertcat(x[1], p[0] * u["acc"])

        def running_cost(self, x, u, t, p):
            return u[0] ** 2

    sol = ocp.solve(Mixed(), transcription="lgr", nodes=8)
    assert sol.success and sol.objective == pytest.approx(4.0 / 3.0, rel=1e-7)


def test_names_survive_transforms():
    """DerivedProblem passes the base's parameter slice: its names go with it."""

    class FreeTimeNamed(ocp.OptimalControlProblem):
        name = "named-min-time"
        states = [ocp.Variable("x", lower=-10, upper=10), ocp.Variable("v")]
        controls = [ocp.Variable("u", lower=-1, upper=1)]
        parameters = [ocp.Variable("k", lower=1.0, upper=1.0, guess=1.0)]
        initial = {"x": 0.0, "v": 0.0}
        final = {"x": 1.0, "v": 0.0}
        tf = ocp.FreeTime(lower=0.5, upper=10.0, guess=3.0)

        def dynamics(self, x, u, t, p):
            return ca.vertcat(x.v, p.k * u.u)

        def terminal_cost(self, t0, x0, tf, xf, p):
            return tf * p["k"]

    from ocp.transforms.terminal import PenalisedTerminalProblem

    sol = ocp.solve(FreeTimeNamed(), transcription="lg", nodes=4, intervals=20,
                    transforms=["time-normalisation"])
    assert sol.success and sol.final_time == pytest.approx(2.0, abs=1e-6)
    # an exact l1 penalty on x(tf) (weight 10 > |dJ/dx_f| = 1): slack parameters after k
    sol = ocp.solve(PenalisedTerminalProblem(FreeTimeNamed(), {"x": 10.0}), transcription="lg",
                    nodes=4, intervals=20)
    assert sol.success and sol.final_time == pytest.approx(2.0, abs=1e-6)


@pytest.mark.parametrize("method, body, wrong, valid", [
    ("dynamics", lambda x, u, t, p: ca.vertcat(x["speed"], u.acc), "speed", "pos, vel"),
    ("dynamics", lambda x, u, t, p: ca.vertcat(x.vel, u.accel), "accel", "acc"),
    ("running_cost", lambda x, u, t, p: p["gian"] * u.acc ** 2, "gian", "gain"),
    ("path_constraints", lambda x, u, t, p: [(x.position, 0, 1)], "position", "pos, vel"),
])
def test_a_wrong_name_names_the_problem_the_method_and_the_valid_names(method, body, wrong, valid):
    prob = GainedIntegrator()
    setattr(prob, method, body)
    with pytest.raises(ocp.ProblemDefinitionError) as info:
        ocp.solve(prob, nodes=5)
    msg = str(info.value)
    assert "problem 'gained-integrator'" in msg and f"{method}()" in msg
    assert repr(wrong) in msg and f"the names are: {valid}" in msg


def test_a_wrong_name_in_a_boundary_function():
    prob = GainedIntegrator()
    prob.boundary_constraints = lambda t0, x0, tf, xf, p: [(xf["p0s"], 1.0, 1.0)]
    with pytest.raises(ocp.ProblemDefinitionError,
                       match=r"problem 'gained-integrator', boundary_constraints\(\): 'p0s' is not one "
                             r"of the states \(xf\); the names are: pos, vel"):
        ocp.compile_problem(prob)


def test_hasattr_on_a_named_vector_stays_false_for_unknown_names():
    """UnknownEntryError is also an AttributeError: duck-typing code keeps working."""
    seen = {}

    class Probe(GainedIntegrator):
        def dynamics(self, x, u, t, p):
            seen["has_vel"], seen["has_foo"] = hasattr(x, "vel"), hasattr(x, "foo")
            seen["names"] = x.names
            return ca.vertcat(x.vel, p.gain * u.acc)

    ocp.compile_problem(Probe())
    assert seen == {"has_vel": True, "has_foo": False, "names": ["pos", "vel"]}


def test_regularized_problem_keeps_names():
    from ocp.mesh_refinement import regularized_problem

    reg = regularized_problem(GainedIntegrator(), 1e-3)
    model = ocp.compile_problem(reg)
    assert model.running_cost is not None
    # acc in [-50, 50]: the regularization adds 1e-3 * (acc / 100)^2 to acc^2
    assert float(model.running_cost([0, 0], [10.0], 0.0, [2.0])) == pytest.approx(100 + 1e-3 * 0.01)
    assert math.isfinite(float(model.dynamics([0, 1], [1.0], 0.0, [2.0])[1]))
