"""sqp's barrier mode (``bounds="barrier"``, :mod:`solvers.sqp.barrier`): against published
optima and IPOPT on the same NLP, the KKT tolerance 1e-8, the multipliers, and the free-flying
robot that the active-set mode does not finish (docs/backends.md)."""

from __future__ import annotations

import numpy as np
import pytest

import ocp
from ocp.errors import MethodOptionError
from ocp.model import compile_problem
from ocp.solve import resolve_problem, resolve_transcription
from solvers.ipopt import Ipopt
from solvers.sqp import Sqp


def library_nlp(name):
    """The problem's NLP with its default method (as ``ocp bench --nodes default``)."""
    prob = resolve_problem(name)
    dm = prob.default_method
    tr = resolve_transcription(dm.transcription, dm.nodes, dm.intervals, getattr(dm, "mesh", None), None)
    return prob, tr.transcribe(compile_problem(prob)).nlp


def stationarity(nlp, r):
    fun = nlp.functions
    res = fun.grad_f(r.x) + fun.jac_g(r.x).T @ r.lam_g + r.lam_x
    return float(np.abs(res).max())


@pytest.mark.parametrize("name", ["brachistochrone", "bryson-denham", "double-integrator"])
def test_barrier_mode_reaches_ipopts_optimum_at_kkt_1e8(name):
    prob, nlp = library_nlp(name)
    r = Sqp(bounds="barrier").solve(nlp)
    ref = Ipopt().solve(nlp)
    assert r.status == "optimal", r.message
    assert r.stats["kkt_error"] <= 1e-8
    assert r.stats["barrier_stages"] >= 5
    # the published optimum to 1e-7 (measured: <= 2e-10); IPOPT's own answer is further off on
    # bryson-denham (its bounds relaxed by 1e-8 on the active state bound: 9e-7), hence 1e-5 there
    f_phys = r.f * nlp.f_scale
    assert abs(f_phys - prob.published_optimum) <= 1e-7 * abs(prob.published_optimum)
    assert abs(r.f - ref.f) <= 1e-5 * max(1.0, abs(ref.f))


def test_barrier_mode_returns_the_bound_multipliers():
    # bryson-denham: the state bound x <= 1/9 is active on an arc; the barrier's z must come back
    # in lam_x (not the QP's zeros), so that the NLP's stationarity holds with them
    _, nlp = library_nlp("bryson-denham")
    r = Sqp(bounds="barrier").solve(nlp)
    ref = Ipopt().solve(nlp)
    assert r.status == "optimal", r.message
    assert np.abs(ref.lam_x).max() > 1e-3
    assert np.abs(r.lam_x).max() > 1e-3
    assert stationarity(nlp, r) <= 1e-6
    assert np.allclose(r.lam_x, ref.lam_x, atol=1e-3 * np.abs(ref.lam_x).max())


def test_unknown_bounds_value_is_refused_before_solving():
    with pytest.raises(MethodOptionError, match="bounds"):
        Sqp(bounds="interior")


@pytest.mark.slow
def test_barrier_mode_solves_the_free_flying_robot():
    # the one library problem the active-set mode does not finish: at KKT 1e-8, within the
    # problem's tier of the published optimum and 1e-5 of IPOPT's optimum of the same NLP
    prob, nlp = library_nlp("free-flying-robot")
    r = Sqp(bounds="barrier").solve(nlp)
    ref = Ipopt().solve(nlp)
    assert r.status == "optimal", r.message
    assert r.stats["kkt_error"] <= 1e-8
    f_phys = r.f * nlp.f_scale
    assert abs(f_phys - prob.published_optimum) <= prob.tolerance * prob.published_optimum
    assert abs(r.f - ref.f) <= 1e-5 * abs(ref.f)


def test_barrier_mode_iteration_limit_keeps_the_last_iterate_and_the_true_objective():
    _, nlp = library_nlp("brachistochrone")
    r = Sqp(bounds="barrier", max_iter=2).solve(nlp)
    assert r.status == "max_iterations", (r.status, r.message)
    assert r.iterations == 2
    assert np.all(np.isfinite(r.x)) and not np.allclose(r.x, nlp.x0)
    # the returned objective is the NLP's, without the barrier term
    assert r.f == pytest.approx(nlp.functions.f(r.x), rel=1e-12)


def test_barrier_mode_nan_from_the_dynamics():
    """sqrt(x) with x driven negative (tests/test_backend_slsqp_sqp.py): numerical_error, the last
    finite iterate kept."""
    import warnings

    from benchmarks.backend_problems import SqrtDrain
    from transcriptions.lg import LG

    nlp = LG(nodes=20).transcribe(compile_problem(SqrtDrain())).nlp
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = Sqp(bounds="barrier").solve(nlp)
    assert r.status == "numerical_error", (r.status, r.message)
    assert "NaN/inf" in r.message
    assert np.all(np.isfinite(r.x)) and np.isfinite(r.f)
    assert not np.allclose(r.x, nlp.x0)


def test_barrier_mode_through_the_front_end():
    s = ocp.solve("brachistochrone", solver="sqp", bounds="barrier")
    assert s.status == "optimal"
