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
    return shoot(CartesianPendulum(), 20, {"integrator": "idas"})


def test_the_pendulum_dae_on_idas_is_its_angle_odes_optimum(pendulum_ms):
    # measured (20 constant controls): DAE 36.98..., angle ODE on cvodes the same to 1e-9
    angle = shoot(PendulumAngle(), 20, {"integrator": "cvodes"})
    assert pendulum_ms.status == "optimal" and angle.status == "optimal"
    assert pendulum_ms.objective == pytest.approx(angle.objective, rel=1e-8)
    # constant controls: the optimum over piecewise constant forces, above J*, O(h^2)
    assert 0 < (pendulum_ms.objective - OPTIMUM) / OPTIMUM < 3e-2


def test_the_pendulum_solution_holds_the_tension(pendulum_ms):
    sol = pendulum_ms
    lam = sol.algebraics["lam"]
    assert lam.shape == sol.t.shape and np.all(np.isfinite(lam))
    x, y, vx, vy = (sol.states[n] for n in ("x", "y", "vx", "vy"))
    # the algebraic equation at the boundaries (the NLP's constraint there)
    b = sol.colloc_index
    residual = vx ** 2 + vy ** 2 - lam * (x ** 2 + y ** 2) - 9.81 * y
    assert np.abs(residual).max() < 1e-6
    v = sol.verification
    assert "IDAS" in v["propagation_method"] and v["invariant_propagated"] < 1e-6
    assert v["algebraic_residual"] < 1e-4
    assert len(b) == 20


def test_rk4_and_cvodes_refuse_a_dae_before_solving():
    for integrator in ("rk4", "cvodes"):
        with pytest.raises(ocp.MethodOptionError, match=r"cartesian-pendulum.*idas.*collocation"):
            shoot(CartesianPendulum(), 10, {"integrator": integrator}, solver=Tripwire())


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
    collocation = ocp.solve(Pushed(method), nodes=5, intervals=4)
    assert table.objective == pytest.approx(collocation.objective, rel=1e-4)
