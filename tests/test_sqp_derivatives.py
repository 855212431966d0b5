"""sqp's evaluations from the transcription's structured derivatives (option ``derivatives``)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

import ocp
from ocp.model import compile_problem
from ocp.solve import resolve_problem, resolve_transcription
from problems.quadrotor import Quadrotor
from solvers.sqp import Sqp
from solvers.sqp.evaluator import Evaluator


def _nlp(problem, transcription="lg", nodes=20):
    tr = resolve_transcription(transcription, nodes, None, None, None)
    return tr.transcribe(compile_problem(problem), None).nlp


@pytest.mark.parametrize("transcription", ["lg", "lgr", "trapezoidal", "hermite-simpson"])
def test_structured_evaluations_equal_the_ad_ones(transcription):
    nlp = _nlp(Quadrotor(), transcription, 12)
    ad, st = Evaluator(nlp), Evaluator(nlp, structure=True)
    assert st.structured and not ad.structured
    rng = np.random.default_rng(3)
    x = np.asarray(nlp.x0, float) + 0.01 * rng.standard_normal(nlp.n)
    lam = rng.standard_normal(nlp.m)
    fa, ga, gra, ja, ha = ad.all(x, lam)
    fs, gs, grs, js, hs = st.all(x, lam)
    assert fs == pytest.approx(fa, rel=1e-14)
    np.testing.assert_allclose(gs, ga, atol=1e-12)
    np.testing.assert_allclose(grs, gra, atol=1e-12)

    def dense(v, r, c, shape):
        return sp.coo_matrix((v, (r, c)), shape).toarray()

    np.testing.assert_allclose(dense(js, st.j_rows, st.j_cols, (nlp.m, nlp.n)),
                               dense(ja, ad.j_rows, ad.j_cols, (nlp.m, nlp.n)), atol=1e-11)
    np.testing.assert_allclose(dense(hs, st.h_rows, st.h_cols, (nlp.n, nlp.n)),
                               dense(ha, ad.h_rows, ad.h_cols, (nlp.n, nlp.n)), atol=1e-10)
    assert np.all(st.h_rows <= st.h_cols)          # the upper triangle, as the KKT assembly takes


@pytest.mark.parametrize("mode, expect", [("auto", True), ("structure", True), ("ad", False)])
def test_the_option_chooses_the_evaluations(mode, expect):
    nlp = _nlp(Quadrotor())                         # 345 variables: "auto" takes the structure
    assert Sqp(derivatives=mode).uses_structure(nlp) is expect


def test_auto_uses_ad_below_the_size_rule():
    from solvers.ipopt import STRUCTURE_MIN_VARIABLES

    nlp = _nlp(resolve_problem("double-integrator"), "lg", 4)
    assert nlp.n < STRUCTURE_MIN_VARIABLES
    assert Sqp().uses_structure(nlp) is False
    assert Sqp(derivatives="structure").uses_structure(nlp) is True


def test_both_evaluations_reach_the_same_optimum():
    sols = {m: ocp.solve(Quadrotor(), transcription="lg", nodes=20, solver="sqp", verify=False,
                         derivatives=m) for m in ("structure", "ad")}
    assert all(s.status == "optimal" for s in sols.values())
    assert sols["structure"].objective == pytest.approx(sols["ad"].objective, rel=1e-9)


def test_a_bad_derivatives_value_is_refused():
    with pytest.raises(ocp.MethodOptionError, match="derivatives"):
        Sqp(derivatives="finite-differences")
