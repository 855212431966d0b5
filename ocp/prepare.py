"""Prepared re-solves: transcribe and build the backend once, solve many times.

::

    plan = ocp.prepare(problem, transcription="lg", nodes=30, solver="ipopt")
    sol = plan.solve()                                        # the problem as declared
    sol2 = plan.solve(final={"x": 2.1, "y": 104.0}, guess=sol) # a moved target, warm
    sol3 = plan.solve(parameters={"mass": 1.2})                # a new ocp.Parameter value

A replanning loop (a new start state, a target, a reference every few seconds) changes only
numbers: fixed initial and final values are bounds of the first and last state variables
(``lbx = ubx``), parameter values (:class:`ocp.Parameter`) are the NLP's input ``p``.  So a
re-solve needs no new transcription: the plan keeps each phase's
:class:`~transcriptions.base.TranscribedProblem` and makes each new NLP with
:meth:`~transcriptions.base.TranscribedProblem.retarget` (new ``lbx``, ``ubx``, ``x0``,
``p_value``; same ``x``, ``p``, ``f``, ``g``, scaling and derivative functions); a mission's
composed NLP takes its phases' new numbers (:meth:`ocp.multiphase.compose.ComposedProblem.with_blocks`).
The backend is prepared once too (``backend.prepare(nlp)``, :class:`solvers.base.Session`):
IPOPT keeps its built ``nlpsol``; a backend without the capability gets the generic session,
which calls ``backend.solve`` and reuses the NLP's cached derivative functions.

With ``guess=sol`` from this plan (or any other solution) the re-solve starts from that
solution and, with ``warm_start`` (default True), from its multipliers: on the plan's own
mesh they are moved exactly.  Such a re-plan runs with the backend's re-plan options
(``backend.replan_options()``, :attr:`PreparedProblem.replan_backend`) except those the caller
set: IPOPT moves the primal point 1e-2 inside its bounds (``warm_start_bound_push`` and
``_frac``), where its warm-start mode otherwise (mesh refinement, grid sequencing) keeps it at 1e-9.
A solve from the problem's guess, or from a solution's trajectory alone, uses the plan's backend
as configured.

A multi-phase plan takes ``initial``, ``final`` and ``guess`` as dicts by phase name
(``plan.solve(initial={"boost": {"h": 0.0}})``) and ``parameters`` by phase or by name, as
:func:`ocp.solve` does.
"""

from __future__ import annotations

import copy
import dataclasses
import time
from typing import Any, Callable, Mapping, Sequence

from . import pipeline, plugins
from .refinement import explicit_options
from .errors import MethodOptionError, ProblemDefinitionError
from .guess import node_guess, resolve_guess
from .model import fixed_values
from .multiphase.solution import MultiPhaseSolution
from .parameters import checked_values
from .request import parameters_per_phase, per_phase, resolve_request
from .solution import Solution
from .tables import warn_if_stalled
from .verify import verify_counted


class PreparedProblem:
    """A problem transcribed and its backend prepared once (see :func:`prepare`).

    Attributes
    ----------
    problem : OptimalControlProblem or MultiPhaseProblem
        The problem as declared.
    initial, final : dict
        The fixed initial and final values of the next :meth:`solve` (each :meth:`solve`
        updates them with the values it is given); a mission's by phase name.
    parameters : dict
        The values given for the :class:`ocp.Parameter` entries so far (the others take their
        declared values); a mission's by phase name.
    transcription, backend
        The configured transcription (a mission's: a dict by phase) and backend.
    replan_backend
        The backend of a re-plan warm-started from a solution's multipliers (:func:`replan_backend`):
        ``backend`` with the re-plan options it declares that the caller did not set.
    replan_options : dict
        Those options (empty: re-plans run on ``backend``).
    prepare_time_s : float
        Wall time of :func:`prepare` (validation, transcription, the backend's preparation).
    solves : int
        Number of :meth:`solve` calls so far.
    """

    def __init__(self, request, built, backend, session, warm_start: bool, prepare_time: float):
        self.request = request
        self.problem = request.problem
        self.built = built
        self.backend = backend
        self.session = session
        self.warm_start = bool(warm_start)
        self.replan_options = replan_options_applied(backend)
        self.replan_backend = with_replan_options(backend, self.replan_options)
        self.replan_session = session if self.replan_backend is backend else None   # built at the first re-plan
        self.mission = request.is_mission
        self.values = {n: {"initial": dict(p.initial or {}), "final": dict(p.final or {}),
                           "parameters": dict(request.parameters.get(n) or {})}
                       for n, p in request.phases.items()}
        self.prepare_time_s = float(prepare_time)
        self.solves = 0

    # -- what the plan holds ------------------------------------------------------------
    def _by_phase(self, key: str) -> dict:
        if self.mission:
            return {n: dict(v[key]) for n, v in self.values.items()}
        return dict(next(iter(self.values.values()))[key])

    @property
    def initial(self) -> dict:
        return self._by_phase("initial")

    @property
    def final(self) -> dict:
        return self._by_phase("final")

    @property
    def parameters(self) -> dict:
        return self._by_phase("parameters")

    @property
    def transcription(self):
        t = self.built.transcriptions
        return t if self.mission else next(iter(t.values()))

    @property
    def transcribed(self):
        """The transcribed problem of a single-phase plan (:class:`transcriptions.base.TranscribedProblem`)."""
        return next(iter(self.built.transcribed.values()))

    @property
    def nlp(self):
        """The NLP as transcribed (structure shared by every re-solve)."""
        return self.built.nlp

    # -- a re-solve ---------------------------------------------------------------------
    def solve(self, initial: Mapping[str, Any] | None = None, final: Mapping[str, Any] | None = None,
              guess: Any = None, verify: bool = True,
              progress: Callable[[int, float, float, dict], None] | None = None,
              parameters: Mapping[str, Any] | None = None):
        """Re-solve with new fixed initial and final values and parameter values, without
        re-transcribing.

        Parameters
        ----------
        initial, final : dict, optional
            State name -> fixed value.  A name given replaces that name's value (``None``
            frees it); the other names keep the values of the previous solve (at first,
            the problem's).  A mission's: a dict by phase name of those.
        guess : Solution, MultiPhaseSolution or dict, optional
            The start (default: the problem's guess).  A solution (typically the previous one of
            this plan) is sampled at the plan's nodes; with the plan's ``warm_start`` its
            multipliers are moved too (exactly, on the plan's mesh).
        verify : bool
            Run the a-posteriori check (default True).
        progress : callable, optional
            As for :func:`ocp.solve`.
        parameters : dict, optional
            Values of the problem's :class:`ocp.Parameter` entries (the NLP's inputs: only
            numbers change); a name given replaces its value, the others keep the previous
            solve's.  Checked as by :func:`ocp.solve`; a mission's by phase or by name.

        Returns
        -------
        Solution or MultiPhaseSolution
            With ``stats["prepared_solve"] = True`` and ``stats["prepare_time_s"]``.
        """
        t_start = time.perf_counter()
        updates = self._updates(initial, final, parameters)
        guesses = self._guesses(guess)
        transcribed, warm = {}, False
        for name, tp in self.built.transcribed.items():
            values = updates[name]
            model = self._model(name, tp.model, values)
            g, data = guesses[name]
            new = tp.retarget(model, g)
            if self.warm_start and data is not None:
                pipeline.warm_multipliers(new, data)
                warm = True
            transcribed[name] = new
        composed = self.built.composed.with_blocks(transcribed) if self.mission else None
        built = dataclasses.replace(self.built, transcribed=transcribed, composed=composed)
        backend, session = self._replan_pair() if warm else (self.backend, self.session)
        result = pipeline.run(backend, built.nlp, progress, session)
        sol = pipeline.solution(built, result, backend, time.perf_counter() - t_start)
        sol.stats.update({"prepared_solve": True, "prepare_time_s": self.prepare_time_s, "warm_start": warm,
                          "replan_options": dict(self.replan_options) if warm else {}})
        for name, values in updates.items():
            self.values[name] = values
        self.solves += 1
        if verify:
            verify_counted(sol)
        warn_if_stalled([tp.model for tp in transcribed.values()], sol)
        return sol

    def _replan_pair(self):
        """The backend and prepared session of a re-plan warm-started from multipliers (the session
        is prepared at the first such re-plan, on the plan's NLP)."""
        if self.replan_session is None:
            self.replan_session = plugins.prepare_backend(self.replan_backend, self.built.nlp)
        return self.replan_backend, self.replan_session

    def _updates(self, initial, final, parameters) -> dict[str, dict]:
        """Each phase's values for the next solve: the previous ones with the given changes."""
        names = list(self.values)
        if self.mission:
            initial = per_phase(initial or {}, names, "initial")
            final = per_phase(final or {}, names, "final")
        else:
            initial, final = {names[0]: initial}, {names[0]: final}
        given = parameters_per_phase(self.request, parameters)
        out = {}
        for n in names:
            v = self.values[n]
            out[n] = {"initial": self._boundary(initial[n], v["initial"], "initial"),
                      "final": self._boundary(final[n], v["final"], "final"),
                      "parameters": {**v["parameters"], **given[n]}}
        return out

    def _boundary(self, given: Mapping[str, float | None] | None, current: dict, attr: str) -> dict:
        if given is None:
            return dict(current)
        if not isinstance(given, Mapping):
            raise ProblemDefinitionError(
                f"problem {self.problem.name!r}: {attr} must be a dict of state name -> value "
                f"(None frees the state){' by phase name' if self.mission else ''}, got {type(given).__name__}")
        out = dict(current)
        for k, v in given.items():
            if v is None:
                out.pop(k, None)
            else:
                out[k] = v
        return out

    def _model(self, name: str, model, values: dict):
        """The phase's model with the new fixed values and parameter values (checked)."""
        prob = copy.copy(model.problem)
        prob.initial, prob.final = values["initial"], values["final"]
        i0, v0 = fixed_values(prob, "initial", model.state_names, model.x_lo, model.x_up)
        i1, v1 = fixed_values(prob, "final", model.state_names, model.x_lo, model.x_up)
        inputs = checked_values(model.inputs, values["parameters"], f"problem {model.name!r}")
        return dataclasses.replace(model, problem=prob, initial_index=i0, initial_value=v0,
                                   final_index=i1, final_value=v1, input_values=inputs)

    def _guesses(self, guess) -> dict[str, tuple]:
        """Each phase's guess dict and multiplier data (None: none); a mission's phase without one
        starts from the mission's guess (``guess()``), as :func:`ocp.solve` does."""
        names = list(self.values)
        if not self.mission:
            g = resolve_guess(guess)
            data = guess.multiplier_data if isinstance(guess, Solution) else (g or {}).get("multipliers")
            return {names[0]: (g, data)}
        if isinstance(guess, MultiPhaseSolution):
            return {n: (node_guess(guess.phases[n]), guess.phases[n].multiplier_data) for n in names}
        out = {}
        for n, g in per_phase(guess or {}, names, "guess").items():
            if g is None:                       # the mission's own guess of the phase, as ocp.solve
                out[n] = (self.request.guesses.get(n), None)
            elif isinstance(g, Solution):
                out[n] = (node_guess(g), g.multiplier_data)
            else:
                d = resolve_guess(g)
                out[n] = (d, (d or {}).get("multipliers"))
        return out

    def __repr__(self) -> str:
        return (f"PreparedProblem({self.problem.name!r}, solver={self.backend.name!r}, n={self.nlp.n}, "
                f"m={self.nlp.m}, solves={self.solves})")


def replan_options_applied(backend: Any) -> dict[str, Any]:
    """The options ``backend`` declares for a re-plan warm-started from a solution's multipliers
    (``backend.replan_options()``, :meth:`solvers.base.Backend.replan_options`) that the caller
    did not set (:attr:`solvers.base.Backend.explicit_options`); a backend without the method: none."""
    declared = getattr(backend, "replan_options", None)
    options = dict(declared()) if callable(declared) else {}
    given = explicit_options(backend)
    return {k: v for k, v in options.items() if k not in given}


def replan_backend(backend: Any) -> Any:
    """``backend`` with :func:`replan_options_applied` added (``backend`` itself when there are none)."""
    return with_replan_options(backend, replan_options_applied(backend))


def with_replan_options(backend: Any, options: dict[str, Any]) -> Any:
    """``backend`` with ``options`` added (``backend`` itself when there are none)."""
    return plugins.with_options(backend, options) if options else backend


def prepare(problem: Any, transcription: Any = None, nodes: int | Sequence[int] | None = None,
            solver: Any = None, intervals: int | None = None, mesh: Sequence[float] | None = None,
            options: dict | None = None, transcription_options: dict | None = None,
            guess: Any = None, warm_start: bool = True, parameters: Mapping[str, Any] | None = None,
            **solver_options: Any) -> PreparedProblem:
    """Transcribe ``problem`` (one phase or a mission) and prepare its backend once, for re-solves
    with new boundary and parameter values.

    The arguments are those of :func:`ocp.solve` (without transforms and mesh
    refinement: a prepared problem keeps one mesh).  ``guess`` is the start of the
    transcription (it sets the automatic scaling, which every re-solve keeps).
    ``warm_start`` (default True): re-solves from a solution start from its multipliers
    too (IPOPT runs in its warm-start mode then, with the backend's re-plan options that the
    caller did not set: :meth:`solvers.base.Backend.replan_options`).

    Returns
    -------
    PreparedProblem
        ``plan.solve(initial={...}, final={...}, parameters={...}, guess=sol, verify=...)`` re-solves.

    Raises
    ------
    MethodOptionError
        A transcription whose transcribed problem cannot be retargeted (no ``retarget``: a
        plugin not built on ``transcriptions.base``).
    """
    t_start = time.perf_counter()
    request = resolve_request(problem, transcription=transcription, nodes=nodes, solver=solver, intervals=intervals,
                              mesh=mesh, options=options, transcription_options=transcription_options, guess=guess,
                              verify=False, parameters=parameters, **solver_options)
    backend = request.backend
    if "warm_start" in (getattr(backend, "option_defaults", None) or {}):   # IPOPT: its warm-start mode
        backend = plugins.with_options(backend, {"warm_start": bool(warm_start)})
    built = pipeline.build(pipeline.compile_request(request),
                           {n: m.transcription for n, m in request.methods.items()}, request.guesses)
    for name, tp in built.transcribed.items():
        if not callable(getattr(tp, "retarget", None)):
            raise MethodOptionError(
                f"{plugins.origin(built.transcriptions[name], 'transcriptions')} gives a transcribed problem "
                "without retarget(model, guess), which prepared re-solves need (transcriptions built on "
                "transcriptions.base.Transcription have it); use ocp.solve")
    if callable(getattr(backend, "check", None)):
        backend.check(built.nlp)
    session = plugins.prepare_backend(backend, built.nlp)
    return PreparedProblem(request, built, backend, session, warm_start, time.perf_counter() - t_start)
