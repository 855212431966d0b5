"""LG, LGR, trapezoidal and Hermite-Simpson against analytic solutions.

Objective, states, costates (the covector mappings of
:mod:`transcriptions.costates`), path multipliers and the Hamiltonian, and
the measured convergence orders.  Problems: tests/_transcription_problems.py.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import ocp
from ocp import registry
from ocp.errors import MethodOptionError

from _transcription_problems import (
    Brachistochrone,
    BrachistochroneLooseBounds,
    BrysonDenham,
    LinearQuadratic,
    LinearQuadraticBounded,
)

ALL = ("lg", "lgr", "trapezoidal", "hermite-simpson")
TIGHT = {"tol": 1e-13, "print_level": 0}


def _solve(problem, tr, nodes, **kw):
    s = ocp.solve(problem, transcription=tr, nodes=nodes, **{**TIGHT, **kw})
    assert s.success, (tr, nodes, s.status)
    return s


def _slope(K, err):
    h = 1.0 / np.asarray(K, float)
    return np.polyfit(np.log(h), np.log(np.asarray(err)), 1)[0]


# --------------------------------------------------------------------------------------
# registry / mesh options
# --------------------------------------------------------------------------------------
def test_registered():
    names = registry.available("transcriptions")
    for n in ALL:
        assert n in names


@pytest.mark.parametrize("tr,K,npts", [("trapezoidal", 12, 13), ("hermite-simpson", 12, 25)])
def test_low_order_nodes_are_segments(tr, K, npts):
    s = _solve(LinearQuadratic(), tr, K)
    assert len(s.t) == npts
    assert s.stats["intervals"] == K and s.stats["nodes"] == K
    np.testing.assert_allclose(s.t[:: (npts - 1) // K], np.linspace(0, 1, K + 1), atol=1e-15)


def test_low_order_given_mesh_and_intervals():
    fr = np.r_[np.full(10, 1.0), np.full(10, 3.0)]
    s = ocp.solve(LinearQuadratic(), transcription="trapezoidal", mesh=fr, **TIGHT)
    edges = np.concatenate([[0], np.cumsum(fr) / fr.sum()])
    np.testing.assert_allclose(s.t, edges, atol=1e-15)
    ex = LinearQuadratic.exact(s.t)
    assert abs(s.objective - LinearQuadratic.J) < 1e-3
    assert np.abs(s.costates["x"] - ex["lam"]).max() < 2e-3
    # nodes per interval on a 2-interval mesh: 3 + 6 segments
    s2 = ocp.solve(LinearQuadratic(), transcription="hermite-simpson", nodes=[3, 6], intervals=2, **TIGHT)
    assert len(s2.t) == 2 * 9 + 1 and s2.stats["intervals"] == 9
    with pytest.raises(MethodOptionError):
        ocp.solve(LinearQuadratic(), transcription="trapezoidal", nodes=[3, 6], intervals=3)


def test_cli_transcription_flag(capsys):
    from ocp.cli import main

    registry.register("problems", "lq-test-transcriptions", LinearQuadratic)
    rc = main(["solve", "lq-test-transcriptions", "--transcription", "hermite-simpson",
               "--nodes", "20", "--json", "-", "--quiet"])
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    assert data["transcription"] == "hermite-simpson" and data["nodes"] == 20
    assert abs(data["objective"] - LinearQuadratic.J) < 1e-7


# --------------------------------------------------------------------------------------
# linear-quadratic problem: x, u, lambda, J analytic
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("tr,nodes,tol_j,tol_x,tol_u,tol_lam", [
    ("lg", 10, 1e-13, 1e-12, 1e-11, 1e-11),
    ("lgr", 10, 1e-13, 1e-12, 1e-10, 1e-10),
    ("trapezoidal", 40, 1e-4, 2e-4, 2e-4, 5e-4),
    # the separated form's controls are second order (1.5e-4 here) while x, lambda are fourth order
    ("hermite-simpson", 20, 1e-8, 5e-8, 2e-4, 1e-5),
])
def test_lq_state_control_costate(tr, nodes, tol_j, tol_x, tol_u, tol_lam):
    s = _solve(LinearQuadratic(), tr, nodes)
    ex = LinearQuadratic.exact(s.t)
    assert abs(s.objective - LinearQuadratic.J) < tol_j
    assert np.abs(s.states["x"] - ex["x"]).max() < tol_x
    exc = LinearQuadratic.exact(s.t_controls)
    # (the trapezoidal controls at t0 and tf are the method's own O(h) values: interior only)
    assert np.abs(s.control_values_colloc[1:-1, 0] - exc["u"][1:-1]).max() < tol_u
    lam = s.costates["x"]
    assert lam.shape == s.t.shape
    # sign convention: lambda = +sinh(1-t)/cosh(1) for H = L + lambda f
    assert np.abs(lam - ex["lam"]).max() < tol_lam
    # LQ is autonomous with fixed tf: H is constant, = 1/2 x(1)^2 = 1/(2 cosh(1)^2)
    H = s.hamiltonian()
    assert np.abs(H - 0.5 / math.cosh(1.0) ** 2).max() < 10 * tol_lam


def test_costates_do_not_depend_on_scaling():
    """The multipliers of the scaled defects are unscaled by x_scale (g_scale of the defect rows)."""

    class BigLQ(LinearQuadratic):
        initial = {"x": 1000.0}

    out = []
    for scale in (True, False):
        s = ocp.solve(BigLQ(), transcription="lgr", nodes=12, transcription_options={"scale": scale}, **TIGHT)
        out.append(s.costates["x"])
        np.testing.assert_allclose(s.costates["x"], 1000.0 * LinearQuadratic.exact(s.t)["lam"],
                                   rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(out[0], out[1], rtol=1e-8, atol=1e-9)


# --------------------------------------------------------------------------------------
# convergence orders
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("tr", ["lg", "lgr"])
def test_spectral_convergence_brachistochrone(tr):
    errs = {}
    for N in (3, 4, 5, 20):
        s = _solve(Brachistochrone(), tr, N)
        ex = Brachistochrone.exact(s.t)
        errs[N] = (abs(s.tf - Brachistochrone.J), np.abs(s.states["y"] - ex["y"]).max(),
                   np.abs(s.costates["v"] - ex["lam_v"]).max())
    # exponential: each added node gains more than an order of magnitude (measured: LG 5.3e-4,
    # 7.0e-8, 2.6e-10 at N = 3, 4, 5; LGR 2.2e-4, 5.5e-7, 7.3e-9), saturating at ~3e-13 by N = 6-7
    e = [errs[N][0] for N in (3, 4, 5)]
    assert e[1] < 1e-2 * e[0] and e[2] < 1e-1 * e[1]
    assert errs[20][0] < 1e-10
    assert errs[20][1] < 1e-8
    assert errs[20][2] < 1e-8


@pytest.mark.parametrize("tr,order,Ks", [
    ("trapezoidal", 2, (10, 20, 40, 80)),
    ("hermite-simpson", 4, (8, 16, 32, 64)),
])
def test_low_order_convergence_rates(tr, order, Ks):
    ej, ex_, el = [], [], []
    for K in Ks:
        s = _solve(LinearQuadratic(), tr, K)
        ex = LinearQuadratic.exact(s.t)
        ej.append(abs(s.objective - LinearQuadratic.J))
        ex_.append(np.abs(s.states["x"] - ex["x"]).max())
        el.append(np.abs(s.costates["x"] - ex["lam"]).max())
    for name, err in (("objective", ej), ("state", ex_), ("costate", el)):
        p = _slope(Ks, err)
        assert abs(p - order) < 0.3, (tr, name, p, err)


# --------------------------------------------------------------------------------------
# brachistochrone (free tf, Lagrange form: H = 0), Bryson-Denham, path multipliers
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("tr,nodes,tol_t,tol_lam,tol_h", [
    ("lg", 20, 1e-11, 1e-5, 1e-6),
    ("lgr", 20, 1e-11, 1e-5, 1e-7),
    ("trapezoidal", 100, 1e-5, 5e-5, 5e-4),
    ("hermite-simpson", 50, 1e-9, 1e-6, 1e-5),
])
def test_brachistochrone_costates_hamiltonian(tr, nodes, tol_t, tol_lam, tol_h):
    s = _solve(Brachistochrone(), tr, nodes)
    ex = Brachistochrone.exact(s.t)
    assert abs(s.tf - Brachistochrone.J) < tol_t
    for k in ("x", "y", "v"):
        assert np.abs(s.costates[k] - ex["lam_" + k]).max() < tol_lam, k
    # autonomous, free final time, J = int 1 dt: H = 0 along the solution
    assert np.abs(s.hamiltonian()).max() < tol_h


@pytest.mark.parametrize("tr", ["lg", "lgr"])
def test_pseudospectral_costates_spectral(tr):
    """Benson / Garg mappings incl. lambda(t0), lambda(tf) at rounding level once the NLP is."""
    s = _solve(BrachistochroneLooseBounds(), tr, 20)
    ex = Brachistochrone.exact(s.t)
    for k in ("x", "y", "v"):
        assert np.abs(s.costates[k] - ex["lam_" + k]).max() < 1e-10, k
    assert abs(s.costates["v"][0] + 1.0 / 9.8) < 1e-10 and abs(s.costates["v"][-1]) < 1e-10


@pytest.mark.parametrize("tr,nodes,tol", [
    ("lg", 40, 1e-4), ("lgr", 40, 1e-3), ("trapezoidal", 100, 5e-3), ("hermite-simpson", 60, 1e-4),
])
def test_bryson_denham(tr, nodes, tol):
    s = _solve(BrysonDenham(), tr, nodes, tol=1e-10)
    assert abs(s.objective - 4.0) < tol * 4.0


@pytest.mark.parametrize("tr,nodes,tol_mu,tol_lam", [
    ("lg", 40, 1e-4, 1e-4), ("lgr", 40, 1e-4, 1e-4),
    ("trapezoidal", 100, 1e-2, 1e-4), ("hermite-simpson", 50, 1e-4, 1e-5),
])
def test_path_multipliers(tr, nodes, tol_mu, tol_lam):
    P = LinearQuadraticBounded
    s = _solve(P(), tr, nodes, tol=1e-12)
    assert abs(s.objective - P.J) < 1e-5
    mu = s.extras["path_multipliers"][:, 0]
    assert mu.shape == s.t_controls.shape
    ex = P.exact(s.t_controls)
    assert np.abs(mu - ex["mu"]).max() < tol_mu
    assert mu[s.t_controls < 0.25].max() < 0  # active lower bound: mu <= 0 in L = f + lam^T g
    assert np.abs(s.costates["x"] - P.exact(s.t)["lam"]).max() < tol_lam
