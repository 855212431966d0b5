"""The one pipeline: a backend given as a name, a class or an instance behaves the same in mesh
refinement; a refined solve compiles its problem once and builds each mesh's transcription once;
the request resolves the defaults once; a single-phase problem and a mission run through the same
stages."""

from __future__ import annotations

import warnings

import ocp
from ocp import pipeline
from ocp.request import resolve_request
from solvers.ipopt import Ipopt
from transcriptions.base import Transcription


def refined(solver, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ocp.OcpWarning)     # three mesh iterations do not reach 1e-6
        return ocp.solve("quadrotor", mesh_tolerance=1e-6, max_mesh_iterations=3, solver=solver, verify=False, **kw)


def fingerprint(sol):
    return (sol.status, sol.final_time, [(h["nlp_iterations"], h["nodes"], h["max_error"]) for h in sol.mesh_history])


def test_a_backend_instance_class_or_name_refines_the_same():
    """The loop asks the backend for its settings (mesh_loop_options, time_limit_option, the
    warm_start option), so ``solver=Ipopt()`` gets the same mesh iterations and final time as
    ``solver="ipopt"`` (measured: tf 12.563016704956386 after 3 mesh iterations for all three;
    the full refinement to 1e-6 gives 12.562496170740083 after 10 for the name and the instance)."""
    by_name = refined("ipopt")
    assert by_name.stats["mesh_iterations"] == 3 and by_name.status == "mesh_not_converged"
    assert by_name.stats["mesh_nlp_status"] == "optimal"
    assert fingerprint(refined(Ipopt())) == fingerprint(by_name)
    assert fingerprint(refined(Ipopt)) == fingerprint(by_name)


def test_an_option_the_caller_sets_is_not_overridden_by_the_loop():
    """``tol`` set on an instance (or as an option) stays: the loop's own tol = min(1e-8, eps/100)
    applies only where the caller set none; so does the time limit."""
    seen = []

    class Recording(Ipopt):
        def solve(self, nlp, progress=None):
            seen.append((self.options["tol"], self.native_options.get("mumps_pivtol"),
                         self.options["max_wall_time"] is not None))
            return super().solve(nlp, progress)

    ocp.solve("double-integrator", mesh_tolerance=1e-7, solver=Recording(), verify=False)
    assert seen and all(s == (1e-9, 1e-8, True) for s in seen)
    seen.clear()
    ocp.solve("double-integrator", mesh_tolerance=1e-7, solver=Recording(tol=1e-10), verify=False)
    assert seen and all(s == (1e-10, 1e-8, True) for s in seen)
    seen.clear()
    ocp.solve("double-integrator", mesh_tolerance=1e-7, solver=Recording, tol=1e-10, verify=False)
    assert seen and all(s == (1e-10, 1e-8, True) for s in seen)


def test_a_refined_solve_compiles_once_and_builds_each_mesh_once(monkeypatch):
    """Counted while refining: ``compile_problem`` once per solve, one transcription built per mesh
    iteration (and one to read the caller's initial mesh), one transcribe() per mesh iteration."""
    from ocp import model as model_module

    counts = {"compile": 0, "init": 0, "transcribe": 0}
    compile_problem = model_module.compile_problem
    init, transcribe = Transcription.__init__, Transcription.transcribe

    def counted_compile(problem):
        counts["compile"] += 1
        return compile_problem(problem)

    def counted_init(self, *args, **kwargs):
        counts["init"] += 1
        init(self, *args, **kwargs)

    def counted_transcribe(self, *args, **kwargs):
        counts["transcribe"] += 1
        return transcribe(self, *args, **kwargs)

    monkeypatch.setattr(pipeline, "compile_problem", counted_compile)
    monkeypatch.setattr(Transcription, "__init__", counted_init)
    monkeypatch.setattr(Transcription, "transcribe", counted_transcribe)
    sol = refined("ipopt")
    n = sol.stats["mesh_iterations"]
    assert n == 3
    assert counts == {"compile": 1, "init": n + 1, "transcribe": n}


def test_the_request_resolves_the_defaults_once():
    """A problem's default method fills what the caller left out; the backend is an instance; a
    single-phase problem is one phase under its name."""
    request = resolve_request("example-brachistochrone")
    (name, method), = request.methods.items()
    assert name == request.problem.name and request.phases[name] is request.problem
    assert method.transcription.name == "lg" and list(method.transcription.degrees) == [20]
    assert request.backend.name == "ipopt" and request.refinement is None
    refined_request = resolve_request("example-brachistochrone", mesh_tolerance=1e-5)
    method = refined_request.methods[name]
    assert method.transcription == "lg" and method.nodes is None and not method.explicit_mesh
    assert refined_request.refinement.first.tolerance == 1e-5


def test_one_phase_and_a_mission_run_through_the_same_stages():
    """build_request composes a mission's phases; one phase is its own NLP."""
    one = pipeline.build_request(resolve_request("double-integrator"))
    assert one.composed is None and one.nlp is one.transcribed["double-integrator"].nlp
    mission = pipeline.build_request(resolve_request("miser3"))
    assert mission.composed is not None and set(mission.transcribed) == {"before", "after"}
    assert mission.nlp.n == sum(tp.nlp.n for tp in mission.transcribed.values()) + len(mission.compiled.mission.shared)


def test_the_refinement_records_of_a_mission_and_of_one_phase():
    """Both through ocp.refinement.refine: one history entry per mesh iteration; a mission's
    entries hold its phases' own."""
    single = ocp.solve("double-integrator", mesh_tolerance=1e-6)
    assert single.stats["mesh_converged"] and len(single.mesh_history) == single.stats["mesh_iterations"]
    mission = ocp.solve("miser3", mesh_tolerance=1e-6)
    assert mission.success and set(mission.mesh_history[0]["phases"]) == {"before", "after"}
    assert all(p.mesh_history is not None for p in mission.phases.values())
    assert mission.stats["verify_time_s"] > 0          # a mission's verification is counted like a phase's
