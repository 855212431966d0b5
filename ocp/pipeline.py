"""The solve pipeline: the one module that knows every stage and runs them in order.

::

    request  = resolve_request(problem, ...)         ocp.request: arguments -> SolveRequest (defaults once)
    compiled = compile_request(request)               transforms applied, problems compiled (once per solve)
    built    = build(compiled, transcriptions, guesses)   per phase Transcription.transcribe -> NLP block;
                                                       several phases composed into one NLP
    result   = run(backend, built.nlp, progress)      Backend.solve -> NLPResult
    sol      = solution(built, result, backend, wall) per phase Solution, transforms inverted;
                                                       several phases: one MultiPhaseSolution
    verify(sol)                                       the a-posteriori check, its time in wall_time_s

A problem of one phase and a mission of many go through the same stages; only ``build`` composes
and ``solution`` splits when there are several.  The callers are thin: :func:`ocp.solve` is
:func:`solve` of the request; mesh refinement (:mod:`ocp.refinement`) re-runs ``build -> run ->
solution`` on new meshes through the ``solve_on`` function this module hands it (compiled once,
each mesh's transcription built once); :func:`ocp.prepare` runs ``compile`` and ``build`` once and
each re-solve ``run`` and ``solution`` on new values; the CLI calls :func:`ocp.solve`.

Layers, each importing only those below it (checked by the import-linter contract in
``pyproject.toml``): the front end (``ocp.cli``, ``ocp.solve``, ``ocp.prepare``) -> this pipeline
and ``ocp.request`` -> refinement, phases, transforms, verification -> transcriptions, solvers ->
the NLP contract, the problem, the solution, errors.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Any, Callable

from . import plugins
from .errors import EvaluationError, callback_failure
from .model import ProblemModel, compile_problem
from .multiphase.compose import ComposedProblem, compose
from .multiphase.model import MissionModel, compile_mission
from .multiphase.solution import mission_solution
from .multiphase.transforms import ends_map, phase_transforms
from .parameters import checked_values
from .progress import GuardedProgress, interrupted_result
from .refinement import PhaseMesh, refine, verifiable
from .resources import check_nlp_size
from .request import SolveRequest, resolve_request, transcription_class
from .sensitivity import KKTPoint
from .sequencing import sequence
from .tables import warn_if_stalled
from .transforms.base import set_default_solve
from .verify import verify_counted


@dataclass
class CompiledPhase:
    """One phase after the compile stage.

    ``user`` and ``user_model``: the caller's phase and its compiled model; ``problem`` and
    ``model``: after the transforms (the same objects without transforms); ``inverse``: the
    transforms and their inverse data, in application order; ``ends_map``: a mission phase's
    transformed ends -> the caller's (None: identity).
    """

    name: str
    user: Any
    user_model: ProblemModel
    problem: Any
    model: ProblemModel
    inverse: list = field(default_factory=list)
    ends_map: Any = None


@dataclass
class Compiled:
    """The request with its problem compiled: one :class:`CompiledPhase` per phase, and the
    mission model of a multi-phase problem (None for one phase)."""

    request: SolveRequest
    phases: dict[str, CompiledPhase]
    mission: MissionModel | None = None


@dataclass
class Built:
    """One mesh transcribed: per phase its transcription and transcribed problem, composed into
    ``nlp``."""

    compiled: Compiled
    transcriptions: dict[str, Any]
    transcribed: dict[str, Any]
    composed: ComposedProblem | None = None

    @property
    def nlp(self):
        if self.composed is not None:
            return self.composed.nlp
        return next(iter(self.transcribed.values())).nlp


# --------------------------------------------------------------------------------------
# the stages
# --------------------------------------------------------------------------------------
def compile_request(request: SolveRequest) -> Compiled:
    """Apply the transforms (each phase its own, by the transform's ``multiphase`` scope) and
    compile every problem once."""
    if not request.is_mission:
        (name, user), = request.phases.items()
        problem, inverse = apply_transforms(request.transforms, user)
        model = with_parameters(compile_problem(problem), request.parameters.get(name))
        user_model = with_parameters(compile_problem(user), request.parameters.get(name)) if inverse else model
        return Compiled(request, {name: CompiledPhase(name, user, user_model, problem, model, inverse)})
    mission = compile_mission(request.problem)
    chains = phase_transforms(request.transforms, mission.phase_names, mission.phases)
    phases = {}
    for name in mission.phase_names:
        user = mission.phases[name]
        given = request.parameters.get(name)
        problem, inverse = apply_transforms(chains[name], user)
        user_model = with_parameters(mission.models[name], given)
        model = user_model if problem is user else with_parameters(compile_problem(problem), given)
        phases[name] = CompiledPhase(name, user, user_model, problem, model, inverse,
                                     ends_map(user, problem, model))
    return Compiled(request, phases, mission)


def with_parameters(model: ProblemModel, given: dict | None) -> ProblemModel:
    """``model`` with the values of its :class:`ocp.Parameter` entries for this solve: ``given``
    over the declared ones, checked (:func:`ocp.parameters.checked_values`)."""
    if not model.inputs:
        if given:
            checked_values(model.inputs, given, f"problem {model.name!r}")     # names an unknown one
        return model
    return dataclasses.replace(model, input_values=checked_values(model.inputs, given, f"problem {model.name!r}"))


def apply_transforms(chain: list, problem: Any) -> tuple[Any, list]:
    """``problem`` through the transforms of ``chain`` in order: (new problem, inverse data).

    A transform that solves the problem first (``solves_first``) is given :func:`solve_problem`."""
    inverse = []
    for t in chain:
        problem, data = plugins.apply_transform(t, problem, solve=solve_problem)
        inverse.append((t, data))
    return problem, inverse


def build(compiled: Compiled, transcriptions: dict[str, Any], guesses: dict[str, Any]) -> Built:
    """Transcribe every phase on its transcription's mesh; compose several phases into one NLP."""
    check_sizes(compiled, transcriptions)
    transcribed = {}
    for name, phase in compiled.phases.items():
        transcribed[name] = transcribe_phase(transcriptions[name], phase, guesses.get(name))
    transcriptions = {name: transcriptions[name] for name in compiled.phases}
    if compiled.mission is None:
        return Built(compiled, transcriptions, transcribed)
    scale = all(bool(getattr(tr, "options", {}).get("scale", True)) for tr in transcriptions.values())
    maps = {name: phase.ends_map for name, phase in compiled.phases.items()}
    return Built(compiled, transcriptions, transcribed, compose(compiled.mission, transcribed, maps, scale=scale))


def check_sizes(compiled: Compiled, transcriptions: dict[str, Any]) -> None:
    """The NLP of these meshes against the memory limit (:func:`ocp.resources.check_nlp_size`),
    before anything is built; a transcription that cannot count its NLP is not checked."""
    variables = constraints = 0
    labels = []
    for name, phase in compiled.phases.items():
        estimate = getattr(transcriptions[name], "size_estimate", None)
        if not callable(estimate):
            return
        n, m = estimate(phase.model)
        variables, constraints = variables + n, constraints + m
        labels.append(f"{getattr(transcriptions[name], 'name', '?')} ({transcriptions[name].intervals:,} intervals)")
    check_nlp_size(f"problem {compiled.request.problem.name!r} on {' + '.join(labels)}", variables, constraints)


def transcribe_phase(transcription: Any, phase: CompiledPhase, guess: dict | None):
    """One phase transcribed from ``guess``; its multipliers (a guess's ``"multipliers"``, moved
    from another mesh) warm-start the NLP when the phase is not transformed.  A ``casadi.Callback``
    in the problem that raises while the guess is evaluated is an :class:`ocp.errors.EvaluationError`
    naming the problem, the callback and its message."""
    try:
        tp = plugins.transcribe(transcription, phase.model, guess)
    except RuntimeError as exc:
        failure = callback_failure(str(exc))
        if failure is None:
            raise
        raise EvaluationError(f"problem {phase.model.name!r}: {failure} (evaluating the initial guess); "
                              "fix the callback or its inputs") from None
    if guess and guess.get("multipliers") is not None and not phase.inverse:
        warm_multipliers(tp, guess["multipliers"])
    return tp


def warm_multipliers(tp, data) -> None:
    """Initial multipliers of ``tp.nlp`` from another mesh's solution: the transcribed problem's
    ``initial_multipliers(data)`` (:meth:`transcriptions.base.TranscribedProblem.initial_multipliers`,
    :mod:`transcriptions.multipliers`); skipped when it has none."""
    move = getattr(tp, "initial_multipliers", None)
    if not callable(move):
        return
    try:
        tp.nlp.lam_g0, tp.nlp.lam_x0 = move(data)
    except Exception as exc:  # noqa: BLE001 - a warm start is an optimisation, never fatal
        import logging

        logging.getLogger("ocp.solve").info("multiplier warm start skipped: %s", exc)


def run(backend: Any, nlp: Any, progress: Callable | None, session: Any = None):
    """Solve ``nlp`` with ``backend`` (its declared capabilities checked first), the progress
    callback guarded and an interruption turned into a status; with ``session`` (a prepared
    backend, :func:`ocp.prepare`) through ``session.solve``."""
    if callable(getattr(backend, "check", None)):
        backend.check(nlp)          # declared capabilities against this NLP, before solving
    guard = GuardedProgress(progress)
    try:
        result = plugins.run_backend(backend, nlp, guard if progress is not None else None, session)
    except KeyboardInterrupt:
        result = interrupted_result(nlp, getattr(backend, "name", "backend"), guard)
    return guard.finish(result)


def solution(built: Built, result, backend: Any, wall: float):
    """The user's solution of a result: per phase the transcription's Solution with the method
    records, transforms inverted and the user's model attached; several phases as one
    :class:`ocp.MultiPhaseSolution`."""
    compiled = built.compiled
    parts = built.composed.split(result) if built.composed is not None else \
        {name: result for name in built.transcribed}
    phases = {}
    for name, tp in built.transcribed.items():
        phases[name] = phase_solution(tp, built.transcriptions[name], parts[name], backend, compiled.phases[name],
                                      wall, kkt=built.composed is None)
    if built.composed is None:
        return next(iter(phases.values()))
    for sol in phases.values():
        unavailable_estimate(sol, "a phase of a multi-phase solution: the links are not in its block's constraints")
    return mission_solution(compiled.mission, built.composed, result, phases, built, backend, wall)


def phase_solution(tp, transcription: Any, result, backend: Any, phase: CompiledPhase, wall: float,
                   kkt: bool = True):
    """One phase's Solution: the transcription's, with the method records, the transforms
    inverted (in reverse order) and the caller's model attached; with ``kkt`` (the phase is the
    whole NLP) and no transforms, its KKT point for sensitivities (:attr:`ocp.Solution.kkt_point`);
    a solve ended by a raising ``casadi.Callback`` names the problem in its message."""
    sol = tp.solution(result, wall_time=wall)
    if sol.status == "error" and "CasADi Callback" in sol.message:
        sol.message = f"problem {phase.model.name!r}: {sol.message}"
    sol.stats["transcription_options"] = str(transcription.describe())
    sol.stats["solver_options"] = str(backend.describe())
    if not getattr(backend, "returns_multipliers", True):
        sol.stats["costates"] = f"unavailable: solver {getattr(backend, 'name', backend)!r} returns no multipliers"
    for t, data in reversed(phase.inverse):
        sol = plugins.invert_transform(t, sol, data)
    if phase.inverse:
        sol.attach(phase.user_model)
        unavailable_estimate(sol, "the problem was transformed: the least-squares data are the transformed NLP's")
    elif kkt and getattr(tp, "layout", None) is not None:
        sol.kkt_point = KKTPoint(tp, result)
    return sol


def unavailable_estimate(sol: Any, reason: str) -> None:
    """Drop a solution's least-squares data (:meth:`ocp.Solution.estimate` then says ``reason``)."""
    if getattr(sol, "estimation_data", None) is not None:
        sol.estimation_data = None
        sol.stats["estimate"] = f"unavailable: {reason}"


# --------------------------------------------------------------------------------------
# the stages in order
# --------------------------------------------------------------------------------------
def solve(request: SolveRequest):
    """Run the stages on ``request``: once (after the coarse levels of grid sequencing, when they
    apply), or on refined meshes until the tolerance is met."""
    t_start = time.perf_counter()
    compiled = compile_request(request)
    if request.refinement is not None:
        sol = refine_meshes(compiled)
    else:
        transcriptions = {name: m.transcription for name, m in request.methods.items()}
        check_sizes(compiled, transcriptions)      # the requested mesh, before any coarser level is solved
        guesses, backend, levels = sequence(mesh_solver(compiled), transcriptions, request.guesses,
                                            request.backend, not request.transforms, request.grid_sequencing)
        built = build(compiled, transcriptions, guesses)
        result = run(backend, built.nlp, request.progress)
        sol = solution(built, result, backend, time.perf_counter() - t_start)
        if levels:
            sol.stats["grid_sequencing"] = levels
    if request.verify and (request.refinement is None or verifiable(sol)):
        verify_counted(sol)            # its time is part of wall_time_s
    warn_if_stalled([phase.model for phase in compiled.phases.values()], sol)
    return sol


def mesh_solver(compiled: Compiled) -> Callable:
    """``solve_on(transcriptions, guesses, backend) -> (solution, {phase: phase solution})``: one
    solve of ``compiled`` on the given per-phase transcriptions (build, run, solution), what mesh
    refinement and grid sequencing run on each mesh."""
    request = compiled.request

    def solve_on(transcriptions: dict, guesses: dict, backend: Any):
        t_start = time.perf_counter()
        built = build(compiled, transcriptions, guesses)
        result = run(backend, built.nlp, request.progress)
        sol = solution(built, result, backend, time.perf_counter() - t_start)
        return sol, (sol.phases if built.composed is not None else {next(iter(transcriptions)): sol})

    return solve_on


def refine_meshes(compiled: Compiled):
    """The refinement driver (:func:`ocp.refinement.refine`) over one :class:`PhaseMesh` per
    phase, each mesh iteration through :func:`build`, :func:`run` and :func:`solution`."""
    request = compiled.request
    meshes = {}
    for name, method in request.methods.items():
        cls, options, nodes, mesh = transcription_class(method.transcription, method.options, method.nodes,
                                                        method.intervals, method.mesh)
        meshes[name] = PhaseMesh(cls, options, nodes, method.intervals, mesh,
                                 request.refinement.options[name], name=name if request.is_mission else "")
    return refine(mesh_solver(compiled), meshes, request.backend, request.guesses,
                  move_multipliers=not request.transforms, name=request.problem.name)


def build_request(request: SolveRequest) -> Built:
    """The NLP of a request without solving it: :func:`compile_request`, then :func:`build` on
    the request's transcriptions and guesses (a request without mesh refinement)."""
    if request.refinement is not None:
        raise ValueError("build_request: a refined solve has no single NLP; give no mesh_tolerance")
    return build(compile_request(request), {name: m.transcription for name, m in request.methods.items()},
                 request.guesses)


def solve_problem(problem: Any, **arguments: Any):
    """:func:`solve` of ``resolve_request(problem, **arguments)`` (the arguments of :func:`ocp.solve`)."""
    return solve(resolve_request(problem, **arguments))


set_default_solve(solve_problem)     # what a transform that solves first uses when applied directly
