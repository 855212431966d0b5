"""Models on multiple shooting (transcription 'multiple-shooting'): algebraic states through IDAS,
measurements at arbitrary times, data tables in the dynamics and the constraints.

Known answers: the Cartesian pendulum (a DAE, the rod tension algebraic) against its angle
formulation (an ODE, problems/cartesian_pendulum.py) on the same shooting mesh and control
parametrisation (the two are one problem for every control function, so the discrete optima
agree to the integrators' tolerance) and against J* = 36.6402890624; a line fitted by weighted
least squares (closed form, the samples between the boundaries); the COPS estimation problems
alpha-pinene and gas oil against their continuous optima; a 2-D table of a bilinear function
against the formula (both interpolations reproduce it exactly) and a 1-D B-spline atmosphere
(the shuttle reentry) against the formula.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import ocp
from bad_inputs import Tripwire
from problems.cartesian_pendulum import OPTIMUM, CartesianPendulum, PendulumAngle
from test_measurements import S_LINE, T_LINE, Y_LINE, Line, line_fit
from test_tables import Pushed

MS = "multiple-shooting"
#: the continuous optima of the COPS fits (problems/alpha_pinene.py, problems/gas_oil.py)
PINENE_J = 19.87216693
GAS_OIL_J = 5.2365958339e-3


def shoot(problem, intervals, options=None, **kw):
    return ocp.solve(problem, transcription=MS, intervals=intervals, transcription_options=options or {}, **kw)


# -- algebraic states -----------------------------------------------------------------------
@pytest.fixture(scope="module")
def pendulum_ms():
    return shoot(CartesianPendulum(), 20, {"integrator": "idas", "controls": "linear"})


def test_the_pendulum_dae_on_idas_is_its_angle_odes_optimum(pendulum_ms):
    # measured (20 intervals, linear controls): DAE on IDAS 36.64218320278809 (25 iterations), the
    # angle ODE on CVODES 36.642183226246274 (7): equal to 6.4e-10; both 5.17e-5 above J* (the
    # optimum over piecewise linear forces; 80 intervals: see docs/multiple-shooting.md)
    angle = shoot(PendulumAngle(), 20, {"integrator": "cvodes", "controls": "linear"})
    assert pendulum_ms.status == "optimal" and angle.status == "optimal"
    assert pendulum_ms.objective == pytest.approx(angle.objective, rel=1e-8)
    assert 0 < (pendulum_ms.objective - OPTIMUM) / OPTIMUM < 1e-4


def test_the_pendulum_solution_holds_the_tension(pendulum_ms):
    sol = pendulum_ms
    lam = sol.algebraics["lam"]
    assert lam.shape == sol.t.shape and np.all(np.isfinite(lam))
    x, y, vx, vy = (sol.states[n] for n in ("x", "y", "vx", "vy"))
    # the algebraic equation at the boundaries and at IDAS's samples between them
    residual = vx ** 2 + vy ** 2 - lam * (x ** 2 + y ** 2) - 9.81 * y
    assert np.abs(residual).max() < 1e-6
    v = sol.verification
    assert "IDAS" in v["propagation_method"] and v["invariant_propagated"] < 1e-6
    # between the samples the polynomials interpolate (measured 6.2e-4)
    assert 0 < v["algebraic_residual"] < 1e-3
    assert "algebraics" in sol.as_guess()


def test_rk4_and_cvodes_refuse_a_dae_before_solving():
    for integrator in ("rk4", "cvodes"):
        with pytest.raises(ocp.MethodOptionError, match=r"cartesian-pendulum.*idas.*collocation"):
            shoot(CartesianPendulum(), 10, {"integrator": integrator}, solver=Tripwire())


def test_a_mission_with_a_dae_phase_on_shooting_and_one_on_collocation():
    from ocp.multiphase.split import split

    sol = ocp.solve(split(CartesianPendulum(), at=[0.5]), transcription={"p0": MS, "p1": "lgr"},
                    intervals={"p0": 10, "p1": 4}, nodes={"p1": 10},
                    transcription_options={"p0": {"integrator": "idas", "controls": "linear"}})
    # measured 36.64188898570195 (27 iterations): 4.4e-5 above J*, the shooting phase's linear forces
    assert sol.status == "optimal"
    assert 0 < (sol.objective - OPTIMUM) / OPTIMUM < 1e-4
    assert sol.phases["p0"].transcription == MS and sol.phases["p1"].transcription == "lgr"
    for name in ("p0", "p1"):
        phase = sol.phases[name]
        assert phase.algebraics["lam"].shape == phase.t.shape and np.all(np.isfinite(phase.algebraics["lam"]))
        assert "IDAS" in sol.verification["phases"][name]["propagation_method"]


# -- measurements ------------------------------------------------------------------------------
@pytest.mark.parametrize("options", [{}, {"integrator": "cvodes"}])
def test_a_line_fit_on_shooting_gives_the_closed_form(options):
    theta, cov, chi2, r = line_fit(T_LINE, Y_LINE, S_LINE)
    sol = shoot(Line(), 4, options)              # boundaries at 0, 0.75, ..., 3: the samples between
    assert sol.success
    est = sol.estimate()
    assert [est["a"].value, est["b"].value] == pytest.approx(theta, rel=1e-8)
    assert [est["a"].standard_error, est["b"].standard_error] == pytest.approx(np.sqrt(np.diag(cov)), rel=1e-7)
    assert est.chi2 == pytest.approx(chi2, rel=1e-8) and sol.objective == pytest.approx(chi2, rel=1e-8)
    assert est.residuals[0] == pytest.approx(r, rel=1e-7, abs=1e-9)


def test_values_from_a_parameter_are_refitted_by_a_prepared_shooting_plan():
    class FromParameter(Line):
        parameters = [ocp.Variable("a"), ocp.Variable("b"), ocp.Parameter("data", Y_LINE, shape=(len(T_LINE),))]
        measurements = [ocp.Measurement(t=T_LINE, values="data", output="x", sigma=S_LINE)]

    plan = ocp.prepare(FromParameter(), transcription=MS, intervals=4)
    first = plan.solve()
    other = Y_LINE[::-1].copy()
    second = plan.solve(parameters={"data": other})
    for sol, data in ((first, Y_LINE), (second, other)):
        theta, cov, _, _ = line_fit(T_LINE, data, S_LINE)
        est = sol.estimate()
        assert [est["a"].value, est["b"].value] == pytest.approx(theta, rel=1e-8)
        assert est["b"].standard_error == pytest.approx(np.sqrt(cov[1, 1]), rel=1e-7)
    assert second.stats["prepared_solve"]


@pytest.mark.parametrize("name, optimum, intervals, options, tolerance", [
    ("alpha-pinene", PINENE_J, 10, {"integrator": "cvodes"}, 1e-8),
    ("alpha-pinene", PINENE_J, 20, {"steps": 4}, 1e-5),
    ("gas-oil", GAS_OIL_J, 10, {"integrator": "cvodes"}, 1e-7),
    ("gas-oil", GAS_OIL_J, 20, {"steps": 5}, 1e-5),
])
def test_the_cops_fits_reach_their_optima_on_shooting(name, optimum, intervals, options, tolerance):
    sol = shoot(name, intervals, options)
    assert sol.status == "optimal"
    assert abs(sol.objective - optimum) / optimum < tolerance
    lg = ocp.solve(name).estimate()
    est = sol.estimate()
    for p in est.names:
        assert est[p].value == pytest.approx(lg[p].value, rel=100 * tolerance)
        assert est[p].standard_error == pytest.approx(lg[p].standard_error, rel=1e-3)


# -- tables --------------------------------------------------------------------------------------
@pytest.mark.parametrize("options", [{"steps": 2, "controls": "linear"}, {"integrator": "cvodes", "controls": "linear"}])
@pytest.mark.parametrize("method", ["bspline", "linear"])
def test_2d_tables_on_shooting_give_the_formulas_optimum(method, options):
    formula = shoot(Pushed(), 40, options)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ocp.LinearTableWarning)
        table = shoot(Pushed(method), 40, options)
    assert formula.success and table.success
    assert table.objective == pytest.approx(formula.objective, rel=1e-9)
    assert table.extras["lam_path"].max() > 0           # the limit is active somewhere: the table is read
    # measured against LG 5 x 4: rk4 +6.8e-10, cvodes -1.2e-8 (the path limit held at the boundaries only)
    collocation = ocp.solve(Pushed(method), nodes=5, intervals=4)
    assert table.objective == pytest.approx(collocation.objective, rel=5e-8)
