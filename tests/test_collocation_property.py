"""Property: every built-in transcription satisfies its collocation equations exactly on random
polynomial trajectories of admissible degree (x' = u with x a polynomial, u = x')."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import ocp
from ocp.solve import resolve_transcription

# degree of polynomial states each scheme reproduces exactly, as a function of the nodes argument
EXACT_DEGREE = {"lg": lambda n: n, "lgr": lambda n: n, "trapezoidal": lambda n: 2,
                "hermite-simpson": lambda n: 3}


class Integrator(ocp.OptimalControlProblem):
    name = "integrator"
    states = [ocp.Variable("x")]
    controls = [ocp.Variable("u")]
    t0 = 0.5
    tf = 2.0

    def dynamics(self, x, u, t, p):
        return u[0]

    def running_cost(self, x, u, t, p):
        return u[0] ** 2


MODEL = ocp.compile_problem(Integrator())


def _defects_on(name, nodes, intervals, poly):
    """The (scaled) defect rows of the NLP at the point sampled from the polynomial ``poly``."""
    tp = resolve_transcription(name, nodes=nodes, intervals=intervals).transcribe(MODEL)
    lay, nlp = tp.layout, tp.nlp
    times = 0.5 + 1.5 * (lay.tau + 1) / 2
    xp = np.zeros(nlp.n)
    xp[lay.x_index[0]] = poly(times)
    xp[lay.u_index[0]] = poly.deriv()(times[lay.colloc])
    return nlp.functions.g(xp / nlp.x_scale)[lay.defect_rows.reshape(-1)], times


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(sorted(EXACT_DEGREE)), nodes=st.integers(1, 12), intervals=st.integers(1, 4),
       seed=st.integers(0, 2**31 - 1))
def test_collocation_equations_exact_on_polynomials(name, nodes, intervals, seed):
    deg = EXACT_DEGREE[name](nodes)
    coef = np.random.default_rng(seed).normal(size=deg + 1)   # Legendre series on [t0, tf]
    poly = np.polynomial.Legendre(coef, domain=[0.5, 2.0])
    defects, times = _defects_on(name, nodes, intervals, poly)
    scale = max(1.0, np.abs(poly.deriv()(times)).max())
    assert np.max(np.abs(defects)) < 1e-10 * scale, (name, nodes, intervals, np.max(np.abs(defects)))


@settings(max_examples=20, deadline=None)
@given(name=st.sampled_from(["lg", "lgr"]), nodes=st.integers(2, 8))
def test_collocation_equations_fail_one_degree_above(name, nodes):
    """The degree claims are tight for the pseudospectral schemes: one degree more leaves a defect."""
    coef = np.zeros(nodes + 2)
    coef[-1] = 1.0                                  # a pure Legendre polynomial of degree N + 1
    defects, _ = _defects_on(name, nodes, 1, np.polynomial.Legendre(coef, domain=[0.5, 2.0]))
    assert np.max(np.abs(defects)) > 1e-8
