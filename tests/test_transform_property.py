"""Property: inverting every built-in transform maps random solutions of the transformed problem
back consistently (same trajectory values, original parameters, affinely mapped times), and a
chain inverts in reverse order."""

import copy

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ocp
from ocp import registry
from problems.brachistochrone import Brachistochrone
from problems.quadrotor import Quadrotor


def _base_solution(problem):
    # any Solution of the transformed problem has the right structure; values are replaced below
    return ocp.solve(problem, nodes=4, max_iter=1, verify=False)


CASES = {
    "terminal-conversion": Quadrotor,
    "time-normalisation": Brachistochrone,
    "exact-penalty": lambda: Brachistochrone(),
}


@pytest.fixture(scope="module")
def applied():
    out = {}
    for name in sorted(registry.BUILTINS["transforms"]):
        t = registry.get("transforms", name)()
        problem = CASES[name]()
        new, data = t.apply(problem)
        out[name] = (t, problem, new, data, _base_solution(new))
    return out


def _randomise(sol, rng):
    s = copy.deepcopy(sol)
    s.state_values = rng.normal(size=s.state_values.shape)
    s.control_values_colloc = rng.normal(size=s.control_values_colloc.shape)
    s.parameter_values = np.abs(rng.normal(size=s.parameter_values.shape)) + 0.1
    s.objective_min = float(rng.normal())
    s.verification = None
    return s


def test_every_builtin_transform_is_covered():
    assert set(CASES) == set(registry.BUILTINS["transforms"])


@settings(max_examples=30, deadline=None)
@given(name=st.sampled_from(sorted(CASES)), seed=st.integers(0, 2**31 - 1))
def test_invert_maps_random_solutions_back(applied, name, seed):
    t, problem, new, data, base = applied[name]
    s = _randomise(base, np.random.default_rng(seed))
    back = t.invert(s, data)
    assert back.state_names == [v.name for v in problem.states]
    assert back.control_names == [v.name for v in problem.controls]
    assert back.parameter_names == [v.name for v in (problem.parameters or [])]
    # the trajectory values are the transformed solution's, untouched
    assert np.array_equal(back.state_values, s.state_values)
    assert np.array_equal(back.control_values_colloc, s.control_values_colloc)
    # times: identical, or the affine map of the normalised time
    if name == "time-normalisation":
        t0, tf = back.t0, back.tf
        assert np.allclose(back.t, t0 + (tf - t0) * (s.t - s.t[0]) / (s.t[-1] - s.t[0]), rtol=0, atol=1e-12)
    else:
        assert np.array_equal(back.t, s.t)
    assert back.transforms and back.transforms[0]["name"] == t.name


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_chain_inverts_in_reverse_order(seed):
    from ocp.transforms import Chain

    chain = Chain([registry.get("transforms", "terminal-conversion")(),
                   registry.get("transforms", "time-normalisation")()])
    problem = Quadrotor()
    new, data = chain.apply(problem)
    s = _randomise(_base_solution(new) if not hasattr(test_chain_inverts_in_reverse_order, "_b")
                   else test_chain_inverts_in_reverse_order._b, np.random.default_rng(seed))
    test_chain_inverts_in_reverse_order._b = s
    back = chain.invert(s, data)
    assert back.state_names == problem.state_names and back.parameter_names == []
    assert [r["name"] for r in back.transforms] == ["terminal-conversion", "time-normalisation"]
    assert np.array_equal(back.state_values, s.state_values)
