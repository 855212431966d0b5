"""sqp's warm start on a library mesh-refinement sequence (benchmarks/sqp_warm_start.py --library).

The default barrier rule of a warm start is IPOPT's adaptive one (``warm_mu_strategy``): on
orbit raising's sequence (LG from 10 x 4 nodes, tolerance 1e-7) sqp's re-solves take 7
iterations, as IPOPT's warm starts do, where the monotone rule took 14 (docs/backends.md,
"Warm starts").  Iteration counts only: no timing here.
"""

from __future__ import annotations

import warnings

import pytest

from benchmarks.sqp_warm_start import mesh_cases, resolve_cases
from solvers.sqp.method import Sqp


def test_warm_default_is_the_adaptive_rule():
    assert Sqp().options["warm_mu_strategy"] == "adaptive"


@pytest.fixture(scope="module")
def runs():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cases = mesh_cases("orbit-raising", mesh_tolerance=1e-7, max_mesh_iterations=4)
        return {key: resolve_cases("orbit-raising", cases, solver, opts)
                for key, solver, opts in (("ipopt", "ipopt", {}), ("sqp", "sqp", {}),
                                          ("monotone", "sqp", {"warm_mu_strategy": "monotone"}))}


def test_warm_resolves_take_ipopts_iterations(runs):
    ipopt, sqp = runs["ipopt"], runs["sqp"]
    assert ipopt[0] == sqp[0] == "optimal"
    assert sqp[1] <= ipopt[1] + 2                      # measured: 7 and 7
    assert abs(sqp[3] - ipopt[3]) <= 1e-8 * abs(ipopt[3])


def test_monotone_rule_takes_more_on_this_sequence(runs):
    # the reason for the default: the monotone rule's warm start, the old default, took 14
    assert runs["monotone"][0] == "optimal"
    assert runs["monotone"][1] > runs["sqp"][1]
