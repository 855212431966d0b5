"""Compiled derivatives: IPOPT's option ``compiled`` (solvers/compiled.py)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import ocp
from ocp.errors import CompiledDerivativesWarning, MethodOptionError
from solvers.compiled import Compiler, cache_key, find_compiler, nlp_functions
from solvers.ipopt import Ipopt, exact_derivatives

# the brachistochrone at LG 30 (127 variables) with the structured derivatives: compiles in about a second
CASE = {"problem": "brachistochrone", "transcription": "lg", "nodes": 30, "solver": "ipopt", "verify": False}


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("OCPKIT_CACHE", str(tmp_path))
    return tmp_path / "compiled"


def needs_compiler() -> Compiler:
    compiler = find_compiler()
    if compiler is None:  # pragma: no cover - the test machines have gcc
        pytest.skip("no C compiler on this machine")
    return compiler


def solve(**options) -> ocp.Solution:
    return ocp.solve(**CASE, options={"derivatives": "structure", **options})


def test_compiled_solve_is_the_uncompiled_one_and_the_second_is_a_cache_hit(cache):
    needs_compiler()
    plain = solve()
    first = solve(compiled=True)
    assert first.stats["compiled_derivatives"] == "compiled"
    assert first.stats["compiled_cache_hit"] is False and first.stats["compile_time_s"] > 0
    assert first.status == plain.status == "optimal"
    assert first.stats["iterations"] == plain.stats["iterations"]
    assert first.objective == pytest.approx(plain.objective, rel=1e-12, abs=0)
    np.testing.assert_allclose(first.state_values, plain.state_values, rtol=0, atol=1e-12)
    libraries = sorted(p.name for p in cache.iterdir())
    assert len(libraries) == 1 and libraries[0].endswith(".so"), libraries     # no temporary file left

    second = solve(compiled=True)
    assert second.stats["compiled_derivatives"] == "cache"
    assert second.stats["compiled_cache_hit"] is True and second.stats["compile_time_s"] == 0.0
    assert second.stats["compiled_library"] == first.stats["compiled_library"]
    assert second.stats["iterations"] == plain.stats["iterations"]
    assert second.objective == first.objective
    assert sorted(p.name for p in cache.iterdir()) == libraries


def test_uncompiled_by_default(cache):
    sol = solve()
    assert "compiled_derivatives" not in sol.stats
    assert not cache.exists()


def test_auto_without_a_compiler_solves_uncompiled_with_a_note(cache):
    plain = solve()
    with warnings.catch_warnings():
        warnings.simplefilter("error", CompiledDerivativesWarning)
        sol = solve(compiled="auto", compiler="/nonexistent/ocpkit-cc")
    assert sol.status == "optimal" and sol.stats["iterations"] == plain.stats["iterations"]
    note = sol.stats["compiled_derivatives"]
    assert note.startswith("off:") and "/nonexistent/ocpkit-cc" in note and "not found" in note
    assert not cache.exists()


def test_auto_with_a_compiler_compiles(cache):
    needs_compiler()
    sol = solve(compiled="auto")
    assert sol.stats["compiled_derivatives"] == "compiled" and sol.status == "optimal"
    assert len(list(cache.glob("*.so"))) == 1


def test_ad_derivatives_are_not_compiled_and_say_so(cache):
    sol = ocp.solve(**CASE, options={"derivatives": "ad", "compiled": "auto"})
    assert sol.stats["compiled_derivatives"].startswith("off: the NLP's derivatives are CasADi's AD")
    assert not cache.exists()


def test_compiled_true_without_a_compiler_fails_before_solving(monkeypatch):
    with pytest.raises(MethodOptionError, match="compiled=True.*nonexistent/ocpkit-cc.*not found"):
        Ipopt(compiled=True, compiler="/nonexistent/ocpkit-cc")
    monkeypatch.setenv("OCPKIT_CC", "/nonexistent/ocpkit-cc2")
    with pytest.raises(MethodOptionError, match="ocpkit-cc2"):
        ocp.solve(**CASE, options={"compiled": True})


@pytest.mark.parametrize("options", [{"compiled": "yes"}, {"compiled": 1}, {"compiled": "Auto"},
                                     {"compiled": None}, {"compile_flags": 2}, {"compiler": ["gcc"]}])
def test_bad_values_are_rejected(options):
    with pytest.raises(MethodOptionError, match="compile"):
        Ipopt(**options)


def test_a_failing_compile_warns_and_solves_uncompiled(cache):
    needs_compiler()
    plain = solve()
    with pytest.warns(CompiledDerivativesWarning, match="could not be compiled"):
        sol = solve(compiled=True, compile_flags="-fno-such-flag-ocpkit")
    assert sol.status == "optimal" and sol.stats["iterations"] == plain.stats["iterations"]
    assert sol.objective == plain.objective
    assert sol.stats["compiled_derivatives"].startswith("off: compiling failed")
    assert not any(cache.glob("*.so"))                                   # nothing half-written kept


def test_the_cache_key_covers_the_mesh_and_the_flags():
    compiler = needs_compiler()

    def key(nodes: int, flags: str) -> str:
        nlp = transcribed_nlp(nodes)
        return cache_key(nlp_functions(nlp, exact_derivatives(nlp)), Compiler(compiler.command, flags))

    assert key(30, "-O1") == key(30, "-O1")
    assert key(30, "-O1") != key(31, "-O1")
    assert key(30, "-O1") != key(30, "-O2")


def transcribed_nlp(nodes: int) -> ocp.NLP:
    from ocp.solve import resolve_transcription

    model = ocp.compile_problem(ocp.registry.get("problems", "brachistochrone")())
    return resolve_transcription("lg", nodes, 1, None, {}).transcribe(model).nlp


def test_a_prepared_plan_compiles_once(cache):
    needs_compiler()
    plan = ocp.prepare(ocp.registry.get("problems", "brachistochrone")(), transcription="lg", nodes=30,
                       solver="ipopt", options={"derivatives": "structure", "compiled": True})
    first, second = plan.solve(verify=False), plan.solve(verify=False)
    assert first.stats["compiled_derivatives"] in ("compiled", "cache")
    assert second.stats["compiled_derivatives"] == first.stats["compiled_derivatives"]
    assert second.objective == first.objective and second.status == "optimal"


def test_parameters_are_inputs_of_the_library(cache):
    """The NLP's parameters stay inputs of the compiled functions: a prepared re-solve with new
    values takes the library as it is and agrees with the uncompiled plan."""
    needs_compiler()
    problem = ocp.registry.get("problems", "cstr")()
    plans = {mode: ocp.prepare(problem, solver="ipopt", options={"derivatives": "structure", "compiled": mode})
             for mode in (False, True)}
    for values in ({}, {"alpha": 1.2, "beta": 0.8}):
        plain, compiled = (plans[mode].solve(parameters=values or None, verify=False) for mode in (False, True))
        assert compiled.stats["compiled_derivatives"] in ("compiled", "cache")
        assert compiled.status == plain.status == "optimal"
        assert compiled.stats["iterations"] == plain.stats["iterations"]
        assert compiled.objective == pytest.approx(plain.objective, rel=1e-12, abs=0)
    assert len(list(cache.glob("*.so"))) == 1


def test_sqp_compiled_solve_is_the_uncompiled_one(cache):
    needs_compiler()
    plain = ocp.solve(**{**CASE, "solver": "sqp"}, options={"derivatives": "structure"})
    first, second = (ocp.solve(**{**CASE, "solver": "sqp"}, options={"derivatives": "structure", "compiled": True})
                     for _ in range(2))
    assert (first.stats["compiled_derivatives"], second.stats["compiled_derivatives"]) == ("compiled", "cache")
    assert first.status == plain.status == "optimal"
    assert first.stats["iterations"] == second.stats["iterations"] == plain.stats["iterations"]
    assert first.objective == pytest.approx(plain.objective, rel=1e-12, abs=0)
    assert second.objective == first.objective


def test_sqp_without_a_compiler(cache):
    from solvers.sqp.method import Sqp

    with pytest.raises(MethodOptionError, match="solver 'sqp': option compiled=True.*not found"):
        Sqp(compiled=True, compiler="/nonexistent/ocpkit-cc")
    sol = ocp.solve(**{**CASE, "solver": "sqp"}, options={"derivatives": "structure", "compiled": "auto",
                                                          "compiler": "/nonexistent/ocpkit-cc"})
    assert sol.status == "optimal" and sol.stats["compiled_derivatives"].startswith("off: the C compiler")
    assert not cache.exists()
