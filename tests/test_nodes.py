"""Tests for transcriptions.nodes: Gauss-type rules and barycentric operators."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.polynomial import legendre as leg
from scipy.special import roots_jacobi

from transcriptions.nodes import (
    barycentric_weights,
    differentiation_matrix,
    differentiation_matrix_at,
    interpolation_matrix,
    lagrange_interpolate,
    legendre_gauss,
    legendre_gauss_lobatto,
    legendre_gauss_radau,
)

SIZES = [1, 2, 3, 4, 5, 10, 30, 57, 64, 100]


def gpm_support(n: int) -> np.ndarray:
    """Gauss pseudospectral support {-1} U LG(n-1): n points in total."""
    return np.concatenate(([-1.0], legendre_gauss(n - 1)[0]))


SUPPORTS = {
    "lg": lambda n: legendre_gauss(n)[0],
    "lgr": lambda n: legendre_gauss_radau(n)[0],
    "lgl": lambda n: legendre_gauss_lobatto(n)[0],
    "gpm": gpm_support,
}
# (rule, highest degree integrated exactly by n nodes, smallest n)
RULES = [
    (legendre_gauss, lambda n: 2 * n - 1, 1),
    (legendre_gauss_radau, lambda n: 2 * n - 2, 1),
    (legendre_gauss_lobatto, lambda n: 2 * n - 3, 2),
]


def exact_integral(c: np.ndarray) -> float:
    """Integral over [-1, 1] of the Legendre series with coefficients c."""
    ci = leg.legint(c)
    return float(leg.legval(1.0, ci) - leg.legval(-1.0, ci))


# --------------------------------------------------------------------------- #
# nodes and weights
# --------------------------------------------------------------------------- #
def test_lg_matches_numpy_leggauss_for_all_n_up_to_100():
    for n in range(1, 101):
        x, w = legendre_gauss(n)
        x_ref, w_ref = leg.leggauss(n)
        assert x.shape == w.shape == (n,)
        np.testing.assert_allclose(x, x_ref, rtol=0, atol=1e-12, err_msg=f"nodes n={n}")
        np.testing.assert_allclose(w, w_ref, rtol=0, atol=1e-12, err_msg=f"weights n={n}")


@pytest.mark.parametrize("n", SIZES)
def test_lg_structure(n):
    x, w = legendre_gauss(n)
    assert np.all(np.diff(x) > 0) and -1 < x[0] and x[-1] < 1
    np.testing.assert_array_equal(x, -x[::-1])
    np.testing.assert_array_equal(w, w[::-1])
    assert np.all(w > 0)
    assert abs(w.sum() - 2.0) < 1e-14
    pn = np.eye(n + 1)[n]  # x are the roots of P_n: Newton corrections are at rounding level
    assert np.max(np.abs(leg.legval(x, pn) / leg.legval(x, leg.legder(pn)))) < 1e-15


@pytest.mark.parametrize("n", SIZES)
def test_lgr_structure_and_scipy_gauss_jacobi(n):
    x, w = legendre_gauss_radau(n)
    assert x[0] == -1.0 and w[0] == 2.0 / n**2
    assert np.all(np.diff(x) > 0) and x[-1] < 1
    assert np.all(w > 0) and abs(w.sum() - 2.0) < 1e-14
    if n >= 2:  # interior nodes: Gauss-Jacobi for weight (1 + x); w_i = w_J / (1 + x_i)
        xj, wj = roots_jacobi(n - 1, 0.0, 1.0)
        np.testing.assert_allclose(x[1:], xj, rtol=0, atol=1e-12)
        np.testing.assert_allclose(w[1:], wj / (1.0 + xj), rtol=0, atol=1e-12)


@pytest.mark.parametrize("n", [2] + SIZES[2:])
def test_lgl_structure_and_scipy_gauss_jacobi(n):
    x, w = legendre_gauss_lobatto(n)
    assert x[0] == -1.0 and x[-1] == 1.0
    assert w[0] == w[-1] and abs(w[0] - 2.0 / (n * (n - 1))) < 1e-16
    assert np.all(np.diff(x) > 0)
    np.testing.assert_array_equal(x, -x[::-1])
    assert np.all(w > 0) and abs(w.sum() - 2.0) < 1e-14
    if n >= 3:  # interior nodes: Gauss-Jacobi for weight (1 - x^2); w_i = w_J / (1 - x_i^2)
        xj, wj = roots_jacobi(n - 2, 1.0, 1.0)
        np.testing.assert_allclose(x[1:-1], xj, rtol=0, atol=1e-12)
        np.testing.assert_allclose(w[1:-1], wj / (1.0 - xj**2), rtol=0, atol=1e-12)


@pytest.mark.parametrize("rule, degree, n_min", RULES, ids=["lg", "lgr", "lgl"])
@pytest.mark.parametrize("n", SIZES)
def test_quadrature_exact_up_to_degree(rule, degree, n_min, n):
    if n < n_min:
        n = n_min
    x, w = rule(n)
    d = degree(n)
    rng = np.random.default_rng(1000 + n)
    # random Legendre series of degree d, and every Legendre polynomial P_0..P_d
    for c in [rng.standard_normal(d + 1), *np.eye(d + 1)]:
        vals = leg.legval(x, c)
        scale = max(1.0, float(w @ np.abs(vals)))
        assert abs(w @ vals - exact_integral(c)) <= 1e-12 * scale, (n, c)
    # monomials x^k, k <= d
    for k in range(d + 1):
        exact = 2.0 / (k + 1) if k % 2 == 0 else 0.0
        assert abs(w @ x**k - exact) <= 1e-12 * max(1.0, exact), (n, k)
    # ... and the degree is sharp: P_{d+1} (integral 0) is not integrated exactly
    assert abs(w @ leg.legval(x, np.eye(d + 2)[d + 1])) > 1e-2


# --------------------------------------------------------------------------- #
# barycentric weights, interpolation, differentiation
# --------------------------------------------------------------------------- #
def test_barycentric_weights_match_definition():
    x = np.array([-1.0, -0.3, 0.2, 0.9, 2.5])
    direct = np.array([1.0 / np.prod([x[j] - x[k] for k in range(5) if k != j]) for j in range(5)])
    w = barycentric_weights(x)
    assert np.max(np.abs(w)) == 1.0
    np.testing.assert_allclose(w, direct / np.max(np.abs(direct)), rtol=1e-14, atol=0)
    np.testing.assert_array_equal(barycentric_weights(np.array([0.7])), [1.0])


def test_barycentric_weights_large_n_stay_finite():
    for x in [legendre_gauss(200)[0], np.linspace(-1.0, 1.0, 200), np.linspace(0.0, 1.0, 1500)]:
        w = barycentric_weights(x)
        assert np.all(np.isfinite(w)) and np.max(np.abs(w)) == 1.0
        s = np.sign(w[w != 0.0])  # (tiny equispaced end weights underflow to 0 after scaling)
        assert s.size >= 200 and np.all(s[:-1] == -s[1:])  # alternating for sorted points
    # equispaced points: w_j proportional to (-1)^j binom(N-1, j) (1500 points uses the log path)
    n = 1500
    w = barycentric_weights(np.linspace(0.0, 1.0, n))
    logb = np.array([math.lgamma(n) - math.lgamma(j + 1) - math.lgamma(n - j) for j in range(n)])
    ref = (-1.0) ** np.arange(n) * np.exp(logb - logb.max())
    ref *= np.sign(w[n // 2]) / np.sign(ref[n // 2])
    np.testing.assert_allclose(w, ref, rtol=1e-9, atol=1e-300)


@pytest.mark.parametrize("kind", sorted(SUPPORTS))
@pytest.mark.parametrize("n", [2, 3, 5, 10, 30, 57, 100])
def test_differentiation_matrix_exact_for_degree_n_minus_1(kind, n):
    x = SUPPORTS[kind](n)
    assert x.size == n
    D = differentiation_matrix(x)
    assert D.shape == (n, n)
    c = np.random.default_rng(n).standard_normal(n)  # Legendre series of degree n-1
    dp = leg.legval(x, leg.legder(c))
    err = np.max(np.abs(D @ leg.legval(x, c) - dp))
    assert err <= 1e-12 * np.max(np.abs(dp))
    assert np.max(np.abs(D.sum(axis=1))) <= 1e-14 * np.max(np.abs(D))
    # the rectangular version reproduces the square rows at the support points
    np.testing.assert_array_equal(differentiation_matrix_at(x, x), D)


@pytest.mark.parametrize("n", [2, 5, 20, 60, 100])
def test_gauss_pseudospectral_matrix(n):
    """Support {-1} U LG(n), evaluated at the n LG nodes: an (n, n+1) matrix."""
    tau = legendre_gauss(n)[0]
    x = np.concatenate(([-1.0], tau))
    Dg = differentiation_matrix_at(x, tau)
    assert Dg.shape == (n, n + 1)
    np.testing.assert_array_equal(Dg, differentiation_matrix(x)[1:])
    c = np.random.default_rng(7 * n).standard_normal(n + 1)  # degree n on n+1 points
    dp = leg.legval(tau, leg.legder(c))
    assert np.max(np.abs(Dg @ leg.legval(x, c) - dp)) <= 1e-12 * np.max(np.abs(dp))


@pytest.mark.parametrize("kind", sorted(SUPPORTS))
@pytest.mark.parametrize("n", [2, 3, 10, 30, 100])
def test_operators_at_arbitrary_points(kind, n):
    x = SUPPORTS[kind](n)
    rng = np.random.default_rng(n + 17)
    # random points, points a hair away from support points, and support points
    y = np.concatenate((rng.uniform(-1, 1, 40), x[:2] + 1e-13, x[-1:] - 1e-9, x[n // 2 : n // 2 + 1]))
    c = rng.standard_normal(n)
    f, p, dp = leg.legval(x, c), leg.legval(y, c), leg.legval(y, leg.legder(c))
    L = interpolation_matrix(x, y)
    Dy = differentiation_matrix_at(x, y)
    assert L.shape == Dy.shape == (y.size, n)
    assert np.max(np.abs(L @ f - p)) <= 1e-12 * np.max(np.abs(f))
    assert np.max(np.abs(Dy @ f - dp)) <= 1e-12 * np.max(np.abs(leg.legval(x, leg.legder(c))))
    assert np.max(np.abs(L.sum(axis=1) - 1.0)) < 1e-13
    np.testing.assert_array_equal(interpolation_matrix(x, x), np.eye(n))
    np.testing.assert_array_equal(L[-1], np.eye(n)[n // 2])


def test_lagrange_interpolate_shapes():
    x = legendre_gauss_radau(8)[0]
    vals = np.column_stack((x**3 - x, np.cos(x)))
    y = np.array([-0.9, 0.1, 0.95])
    out = lagrange_interpolate(x, vals, y)
    assert out.shape == (3, 2)
    np.testing.assert_allclose(out[:, 0], y**3 - y, rtol=0, atol=1e-14)
    np.testing.assert_allclose(out[:, 1], np.cos(y), rtol=0, atol=1e-6)  # degree-7 interpolant of cos
    assert lagrange_interpolate(x, vals[:, 0], 0.5).shape == ()
    assert abs(lagrange_interpolate(x, vals[:, 0], 0.5) - (0.125 - 0.5)) < 1e-14
    np.testing.assert_allclose(lagrange_interpolate(x, vals, 0.5), [-0.375, np.cos(0.5)], atol=1e-6)
    np.testing.assert_array_equal(lagrange_interpolate(x, vals[:, 0], x), vals[:, 0])


@st.composite
def legendre_series_and_points(draw):
    n = draw(st.integers(min_value=2, max_value=40))
    coef = st.floats(-1.0, 1.0, allow_nan=False, allow_subnormal=False)
    c = np.array(draw(st.lists(coef, min_size=n, max_size=n)))
    y = np.array(draw(st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=1, max_size=10)))
    return n, c, y


@settings(max_examples=50, deadline=None)
@given(legendre_series_and_points())
def test_property_lgr_differentiates_and_interpolates_exactly(data):
    n, c, y = data
    x = legendre_gauss_radau(n)[0]
    f = leg.legval(x, c)
    k = np.arange(n)
    # sup-norm bounds on [-1, 1]: |P_k| <= 1, |P_k'| <= k (k + 1) / 2 (plus |p| for rounding
    # of D @ f when p' ~ 0); the 1e-300 floor only matters for all-zero coefficients
    scale_p = float(np.abs(c).sum()) + 1e-300
    scale_dp = float(np.abs(c) @ (1 + k * (k + 1) / 2)) + 1e-300
    dc = leg.legder(c)
    assert np.max(np.abs(differentiation_matrix(x) @ f - leg.legval(x, dc))) <= 1e-12 * scale_dp
    assert np.max(np.abs(differentiation_matrix_at(x, y) @ f - leg.legval(y, dc))) <= 1e-12 * scale_dp
    assert np.max(np.abs(interpolation_matrix(x, y) @ f - leg.legval(y, c))) <= 1e-12 * scale_p


# --------------------------------------------------------------------------- #
# input validation
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("rule", [legendre_gauss, legendre_gauss_radau, legendre_gauss_lobatto])
@pytest.mark.parametrize("bad", [0, -3, 2.5, "3", None, True, np.float64(4.0)])
def test_bad_n_raises(rule, bad):
    with pytest.raises(ValueError, match=r"\bn\b must be an integer >= [12]"):
        rule(bad)


def test_lobatto_needs_two_nodes_and_numpy_ints_are_accepted():
    with pytest.raises(ValueError, match=r"\bn\b must be an integer >= 2, got 1"):
        legendre_gauss_lobatto(1)
    np.testing.assert_array_equal(legendre_gauss(np.int64(5))[0], legendre_gauss(5)[0])


@pytest.mark.parametrize(
    "call",
    [
        lambda x: barycentric_weights(x),
        lambda x: differentiation_matrix(x),
        lambda x: interpolation_matrix(x, np.array([0.3])),
        lambda x: differentiation_matrix_at(x, np.array([0.3])),
        lambda x: lagrange_interpolate(x, np.ones(4), 0.3),
    ],
)
def test_duplicate_support_points_raise(call):
    with pytest.raises(ValueError, match="distinct"):
        call(np.array([-1.0, 0.2, 0.5, 0.2]))


def test_bad_shapes_raise():
    x = legendre_gauss(4)[0]
    with pytest.raises(ValueError, match="w must have the same shape"):
        differentiation_matrix(x, np.ones(3))
    with pytest.raises(ValueError, match="values must have shape"):
        lagrange_interpolate(x, np.ones(5), 0.0)
    with pytest.raises(ValueError, match="1-D"):
        barycentric_weights(np.ones((2, 2)))
