"""A solve request: what :func:`ocp.solve`, :func:`ocp.prepare` and the CLI were asked, with every
default resolved once, here.

::

    request = resolve_request(problem, transcription=..., nodes=..., solver=..., mesh_tolerance=..., ...)

:class:`SolveRequest` holds the user's problem (an instance: a name or a class is created), one
:class:`PhaseMethod` per phase (a single-phase problem has one phase), the backend (an instance,
its options checked), the resolved transforms, one guess per phase, the refinement settings and
the verification flag.  Nothing downstream looks at ``problem.default_method``, picks a default
solver or parses a per-phase argument again: :mod:`ocp.pipeline` runs the stages on the request.

The defaults, in one place:

* **transcription and mesh**: a problem's ``default_method`` fills the transcription the caller
  left out; its ``nodes``, ``intervals`` and ``mesh`` only when the caller gave none of the three,
  and never for a refined solve (mesh refinement starts from its own initial mesh, 10 intervals of
  4 points, unless the caller gives one).  Its ``options`` join the backend options when the
  transcription was left out and the backend is its solver (:meth:`ocp.Method.options_for`); for
  a single-phase solve without refinement only when the mesh came from it too.
* **solver**: the problem's ``default_method.solver``, else ``"ipopt"``.
* **per phase** (multi-phase problems): ``transcription``, ``nodes``, ``intervals``, ``mesh``,
  ``transcription_options``, ``guess`` and ``mesh_tolerance`` take one value for every phase or a
  dict by phase name; the backend and its options are the mission's (one NLP).
* **warm start**: ``warm_start=True`` means "start from the guess's multipliers"; a backend with
  an option of that name (IPOPT: its warm-start mode) keeps it, for one without it the flag is the
  front end's alone (single-phase solves).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from . import plugins, registry
from .errors import MethodOptionError, OcpError, ProblemDefinitionError, UnknownNameError
from .guess import node_guess, resolve_guess, take_warm_start
from .mesh_refinement import MeshOptions, make_options, regularized_problem
from .multiphase.model import phase_items
from .multiphase.problem import MultiPhaseProblem
from .problem import OptimalControlProblem
from .solution import Solution

#: arguments of ocp.solve that may be given per phase of a multi-phase problem (a dict by phase name)
PER_PHASE = ("transcription", "nodes", "intervals", "mesh", "transcription_options", "guess",
             "mesh_tolerance")


@dataclass
class PhaseMethod:
    """How one phase is transcribed: a transcription instance built from these, or refined.

    ``transcription`` is a registry name, a class or a configured instance; ``nodes``,
    ``intervals`` and ``mesh`` are the (initial) mesh, ``options`` the transcription options.
    ``explicit_mesh``: whether the caller gave the mesh (a refined solve otherwise starts from
    its own initial mesh).
    """

    transcription: Any
    nodes: Any = None
    intervals: Any = None
    mesh: Any = None
    options: dict = field(default_factory=dict)
    explicit_mesh: bool = False


@dataclass
class Refinement:
    """Mesh refinement settings: :class:`ocp.mesh_refinement.MeshOptions` per phase."""

    options: dict[str, MeshOptions]

    @property
    def first(self) -> MeshOptions:
        """The options of the first phase (the loop's caps are the same for every phase)."""
        return next(iter(self.options.values()))


@dataclass
class SolveRequest:
    """Everything a solve needs, defaults resolved (see the module docstring).

    Attributes
    ----------
    problem : OptimalControlProblem or MultiPhaseProblem
        The user's problem (regularized when the refinement asks for it).
    phases : dict
        Phase name -> the phase's problem; a single-phase problem is one phase under its name.
    methods : dict
        Phase name -> :class:`PhaseMethod`.
    backend
        The configured backend instance (:func:`resolve_solver`).
    transforms : list
        The transform instances, in order.
    guesses : dict
        Phase name -> a guess dict or None (:mod:`ocp.guess`).
    refinement : Refinement or None
        Set when the mesh is refined.
    verify : bool
    progress : callable or None
    warm_start : bool
        The front end's flag: start from the guess's multipliers.
    parameters : dict
        Phase name -> the values given for its :class:`ocp.Parameter` entries (checked against
        the declarations when the problem is compiled, :func:`ocp.parameters.checked_values`).
    """

    problem: Any
    phases: dict[str, OptimalControlProblem]
    methods: dict[str, PhaseMethod]
    backend: Any
    transforms: list = field(default_factory=list)
    guesses: dict[str, Any] = field(default_factory=dict)
    refinement: Refinement | None = None
    verify: bool = True
    progress: Callable | None = None
    warm_start: bool = False
    parameters: dict[str, dict] = field(default_factory=dict)
    #: grid sequencing (:mod:`ocp.sequencing`): None the size rule, False off, True on
    grid_sequencing: bool | None = None

    @property
    def is_mission(self) -> bool:
        """Whether the problem is a :class:`ocp.MultiPhaseProblem` (one NLP of several phases)."""
        return isinstance(self.problem, MultiPhaseProblem)

    @property
    def phase_names(self) -> list[str]:
        return list(self.phases)


# --------------------------------------------------------------------------------------
# the pieces: problem, transcription, solver, transforms
# --------------------------------------------------------------------------------------
def resolve_problem(problem: Any, **settings: Any):
    """A problem instance from an instance, a class or a registry name (+ settings).

    Returns an :class:`OptimalControlProblem` or an :class:`ocp.MultiPhaseProblem`.
    """
    kinds = (OptimalControlProblem, MultiPhaseProblem)
    if isinstance(problem, str):
        problem = registry.get("problems", problem)
    if isinstance(problem, type):
        if not issubclass(problem, kinds):
            raise ProblemDefinitionError(
                f"{plugins.origin(problem, 'problems')} is not an ocp.OptimalControlProblem "
                "(or ocp.MultiPhaseProblem) subclass")
        try:
            problem = problem(**settings)
        except OcpError:
            raise
        except TypeError as exc:
            raise ProblemDefinitionError(f"cannot create problem {problem.__name__}: {exc}") from exc
        except Exception as exc:  # noqa: BLE001 - a setting the problem's constructor cannot take
            given = ", ".join(f"{k}={v!r}" for k, v in settings.items()) or "its default settings"
            name = getattr(problem, "name", None) or problem.__name__
            raise ProblemDefinitionError(
                f"cannot create problem {name!r} with {given}: its constructor raised "
                f"{type(exc).__name__}: {exc} (check the settings' values)") from exc
    elif settings:
        raise ProblemDefinitionError("settings can only be given with a problem name or class")
    if not isinstance(problem, kinds):
        raise ProblemDefinitionError(
            f"expected an ocp.OptimalControlProblem or ocp.MultiPhaseProblem (instance, class or name), "
            f"got {type(problem).__name__}"
        )
    return problem


def check_whole_number(name: str, value: Any, minimum: int):
    """``value`` checked as a whole number >= ``minimum`` (numpy integers accepted and made
    ``int``; for ``nodes`` also a list or array of them); ``None`` stays ``None``."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        if isinstance(value, (list, tuple, np.ndarray)) and name == "nodes":
            return [check_whole_number(name, v, minimum) for v in np.asarray(value, dtype=object).reshape(-1)]
        raise MethodOptionError(f"{name} must be a whole number >= {minimum}, got {value!r}")
    if value < minimum:
        raise MethodOptionError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def resolve_transcription(transcription: Any, nodes=None, intervals=None, mesh=None, options=None):
    """A transcription instance from a name, class or instance (checked by :func:`ocp.plugins.check_transcription`)."""
    options = dict(options or {})
    if isinstance(transcription, str):
        transcription = registry.get("transcriptions", transcription)
    if isinstance(transcription, type):
        kw = {k: v for k, v in (("nodes", nodes), ("intervals", intervals), ("mesh", mesh)) if v is not None}
        return plugins.construct(transcription, "transcriptions", kw, options)
    if nodes is not None or intervals is not None or mesh is not None or options:
        raise MethodOptionError(
            "nodes/intervals/mesh/transcription options go with a transcription name or class, "
            "not with an already configured instance"
        )
    if not hasattr(transcription, "transcribe"):
        raise UnknownNameError(
            f"transcription must be a name, a Transcription class or instance, got {transcription!r}"
        )
    return transcription


def transcription_class(transcription: Any, options: dict, nodes, intervals, mesh):
    """``(class, options, nodes, mesh)`` of a transcription given by name, class or configured
    instance (an instance gives its class, its options and, when ``nodes``, ``intervals`` and
    ``mesh`` are None, its mesh): what a refined solve builds each mesh's transcription from."""
    if isinstance(transcription, str):
        return registry.get("transcriptions", transcription), options, nodes, mesh
    if isinstance(transcription, type):
        return transcription, options, nodes, mesh
    cls = type(transcription)
    options = {**transcription.options, **options}
    if nodes is None and intervals is None and mesh is None:
        nodes, mesh = list(transcription.degrees), list(np.diff(transcription.boundaries))
    return cls, options, nodes, mesh


def resolve_solver(solver: Any, options: dict | None = None):
    """A backend instance from a name, class or instance (``options`` added to a copy of an
    instance; the caller's configured instance is left as it was)."""
    options = dict(options or {})
    if isinstance(solver, str):
        solver = registry.get("solvers", solver)
    if isinstance(solver, type):
        backend = plugins.construct(solver, "solvers", {}, options)
    elif not hasattr(solver, "solve"):
        raise UnknownNameError(f"solver must be a name, a Backend class or instance, got {solver!r}")
    else:
        backend = solver
        if options:
            plugins.check_backend(solver)
            backend = plugins.with_options(solver, options)
    plugins.check_backend(backend)
    return backend


def resolve_transforms(transforms: Sequence[Any] | None) -> list:
    """Transform instances from names, classes or instances, each checked."""
    out = []
    for t in transforms or []:
        if isinstance(t, str):
            t = registry.get("transforms", t)
        if isinstance(t, type):
            t = plugins.construct(t, "transforms", {}, {})
        plugins.check_transform(t)
        out.append(t)
    return out


def default_method(problem: Any, transcription: Any, nodes: Any, intervals: Any, mesh: Any,
                   options: dict | None, solver: Any = None):
    """The transcription, mesh and options of a solve, with the problem's recommended method
    (``problem.default_method``) filling what the caller left out; nodes/intervals checked.
    The method's options join only when ``solver`` is its solver (:meth:`ocp.Method.options_for`)."""
    dm = getattr(problem, "default_method", None)
    if transcription is None:
        transcription = dm.transcription if dm is not None else "lg"
        if dm is not None and nodes is None and intervals is None and mesh is None:
            nodes, intervals = dm.nodes, dm.intervals
            mesh = getattr(dm, "mesh", None)
            merged = dm.options_for(solver)
            merged.update(options or {})
            options = merged
    nodes = check_whole_number("nodes", nodes, 1)
    intervals = check_whole_number("intervals", intervals, 1)
    return transcription, nodes, intervals, mesh, options


def default_solver(problem: Any, solver: Any) -> Any:
    """``solver``, or the problem's recommended one, or ``"ipopt"``."""
    if solver is not None:
        return solver
    dm = getattr(problem, "default_method", None)
    return dm.solver if dm is not None else "ipopt"


# --------------------------------------------------------------------------------------
# per phase
# --------------------------------------------------------------------------------------
def per_phase(value: Any, names: Sequence[str], what: str) -> dict[str, Any]:
    """``value`` for every phase: a dict by phase name (missing phases: ``None``) or one value for all.

    Raises
    ------
    MethodOptionError
        A dict naming a phase the mission does not have.
    """
    if isinstance(value, Mapping):
        unknown = [k for k in value if k not in names]
        if unknown:
            raise MethodOptionError(
                f"{what} names {', '.join(repr(k) for k in unknown)}, which "
                f"{'is not a phase' if len(unknown) == 1 else 'are not phases'}; the phases are: "
                f"{', '.join(names)}")
        return {n: value.get(n) for n in names}
    return {n: value for n in names}


def options_per_phase(value: Any, names: Sequence[str]) -> dict[str, Any]:
    """transcription_options: one dict of options for all phases, or a dict of dicts by phase name."""
    if isinstance(value, Mapping) and value and all(k in names for k in value) \
            and all(isinstance(v, Mapping) or v is None for v in value.values()):
        return per_phase(value, names, "transcription_options")
    if isinstance(value, Mapping) and any(k in names for k in value):
        raise MethodOptionError(
            "transcription_options mixes phase names and option names; give either one dict of "
            "options for every phase or {phase: {options}}")
    return {n: value for n in names}


def phase_guesses(mission: MultiPhaseProblem, guess: Any, names: Sequence[str]) -> dict[str, Any]:
    """One single-phase guess per phase: the mission's ``guess()`` updated by ``guess`` (a dict by
    phase name of dicts or Solutions, or an earlier :class:`ocp.MultiPhaseSolution`)."""
    from .multiphase.solution import MultiPhaseSolution

    if isinstance(guess, MultiPhaseSolution):
        missing = [n for n in names if n not in guess.phases]
        if missing:
            raise MethodOptionError(
                f"guess: the solution has no phase {', '.join(map(repr, missing))}; its phases are: "
                f"{', '.join(guess.phases)}")
        return {n: node_guess(guess.phases[n]) for n in names}
    base = per_phase(mission.guess() or {}, names, f"{mission.name}.guess()")
    if guess is None:
        return base
    if not isinstance(guess, Mapping):
        raise MethodOptionError(
            f"guess of a multi-phase problem must be a dict by phase name (each a single-phase guess) "
            f"or an earlier MultiPhaseSolution, got {type(guess).__name__}")
    given = per_phase(guess, names, "guess")
    out = {}
    for n in names:
        g = given[n]
        if isinstance(g, Solution):
            g = node_guess(g)
        elif g is not None and not isinstance(g, Mapping):
            raise MethodOptionError(f"guess[{n!r}] must be a dict (single-phase format), got {type(g).__name__}")
        merged = dict(base[n] or {})
        merged.update(g or {})
        out[n] = merged or None
    return out


def mission_methods(mission: MultiPhaseProblem, phases: dict, transcription, nodes, intervals, mesh,
                    topts: dict, refine: bool) -> dict[str, PhaseMethod]:
    """Per phase method of a mission: the argument given for the phase, else the mission's
    ``default_method`` for the phase, else the phase problem's own (:func:`default_method`)."""
    names = list(phases)
    dm = getattr(mission, "default_method", None)
    given = {k: per_phase(v, names, k) for k, v in
             (("transcription", transcription), ("nodes", nodes), ("intervals", intervals), ("mesh", mesh))}
    out = {}
    for n in names:
        t, k, i, m = (given[key][n] for key in ("transcription", "nodes", "intervals", "mesh"))
        explicit = k is not None or i is not None or m is not None
        if t is None and dm is not None:
            t = per_phase(dm.transcription, names, "default_method.transcription")[n]
            if not explicit:
                k = per_phase(dm.nodes, names, "default_method.nodes")[n]
                i = per_phase(dm.intervals, names, "default_method.intervals")[n]
                m = per_phase(getattr(dm, "mesh", None), names, "default_method.mesh")[n]
        try:
            t, k, i, m, _ = default_method(phases[n], t, k, i, m, None)
        except MethodOptionError as exc:
            raise MethodOptionError(f"phase {n!r}: {exc}") from exc
        if refine and not explicit:
            k = i = m = None
        out[n] = PhaseMethod(t, k, i, m, dict(topts[n] or {}), explicit)
    return out


# --------------------------------------------------------------------------------------
# the request
# --------------------------------------------------------------------------------------
def resolve_request(problem: Any, transcription: Any = None, nodes: Any = None, solver: Any = None,
                    intervals: Any = None, mesh: Any = None, options: dict | None = None,
                    transcription_options: Any = None, transforms: Sequence[Any] | None = None,
                    guess: Any = None, progress: Callable | None = None, verify: bool = True,
                    mesh_tolerance: Any = None, max_mesh_iterations: int | None = None,
                    mesh_options: dict | None = None, parameters: Mapping[str, Any] | None = None,
                    grid_sequencing: bool | None = None, **solver_options: Any) -> SolveRequest:
    """The :class:`SolveRequest` of :func:`ocp.solve`'s arguments (see the module docstring).

    Raises
    ------
    OcpError
        (a subclass) for every bad argument, before anything is transcribed or solved.
    """
    problem = resolve_problem(problem)
    refine = mesh_tolerance is not None or max_mesh_iterations is not None or bool(mesh_options)
    if isinstance(problem, MultiPhaseProblem):
        request = _mission_request(problem, transcription, nodes, solver, intervals, mesh, options,
                                   transcription_options, transforms, guess, progress, verify, refine,
                                   mesh_tolerance, max_mesh_iterations, mesh_options, solver_options)
    else:
        request = _phase_request(problem, transcription, nodes, solver, intervals, mesh, options,
                                 transcription_options, transforms, guess, progress, verify, refine,
                                 mesh_tolerance, max_mesh_iterations, mesh_options, solver_options)
    request.parameters = parameters_per_phase(request, parameters)
    if grid_sequencing not in (None, True, False):
        raise MethodOptionError(f"grid_sequencing must be True, False or None (the size rule), got {grid_sequencing!r}")
    # the size rule applies from the problem's own guess only: a caller's guess is a start already
    request.grid_sequencing = grid_sequencing if grid_sequencing is not None or guess is None else False
    return request


def parameters_per_phase(request: SolveRequest, parameters: Mapping[str, Any] | None) -> dict[str, dict]:
    """``parameters`` by phase: for a mission a dict by phase name, or names given to every phase
    that declares them (a name no phase declares is an error); one phase takes them as they are."""
    if parameters is None:
        return {n: {} for n in request.phases}
    if not isinstance(parameters, Mapping):
        raise MethodOptionError(f"parameters must be a dict name -> value, got {type(parameters).__name__}")
    if not request.is_mission:
        return {n: dict(parameters) for n in request.phases}
    out: dict[str, dict] = {n: {} for n in request.phases}
    for key, value in parameters.items():
        if key in request.phases:
            if not isinstance(value, Mapping):
                raise MethodOptionError(f"parameters[{key!r}] (a phase) must be a dict name -> value")
            out[key].update(value)
            continue
        owners = [n for n, ph in request.phases.items()
                  if any(getattr(v, "name", None) == key for v in (ph.parameters or []))]
        if not owners:
            raise MethodOptionError(
                f"parameters: {key!r} is neither a phase nor a parameter of any phase of "
                f"{request.problem.name!r}; the phases are: {', '.join(request.phases)}")
        for n in owners:
            out[n][key] = value
    return out


def _phase_request(problem, transcription, nodes, solver, intervals, mesh, options, transcription_options,
                   transforms, guess, progress, verify, refine, mesh_tolerance, max_mesh_iterations,
                   mesh_options, solver_options) -> SolveRequest:
    refinement = None
    if refine:
        mesh_opts = make_options(1e-6 if mesh_tolerance is None else mesh_tolerance, max_mesh_iterations,
                                 mesh_options)
        if mesh_opts.regularization > 0:
            problem = regularized_problem(problem, mesh_opts.regularization)
        refinement = Refinement({problem.name: mesh_opts})
        dm = getattr(problem, "default_method", None)
        if transcription is None:
            transcription = dm.transcription if dm is not None else "lg"
            if dm is not None:
                options = {**dm.options_for(solver), **(options or {})}
        explicit = nodes is not None or intervals is not None or mesh is not None
    else:
        transcription, nodes, intervals, mesh, options = default_method(
            problem, transcription, nodes, intervals, mesh, options, solver)
        explicit = True
    solver = default_solver(problem, solver)
    warm, backend_options = take_warm_start(solver, {**(options or {}), **solver_options})
    method = PhaseMethod(transcription, nodes, intervals, mesh, dict(transcription_options or {}), explicit)
    if not refine:
        method.transcription = resolve_transcription(transcription, nodes, intervals, mesh, transcription_options)
        plugins.check_transcription(method.transcription)
    backend = resolve_solver(solver, backend_options)
    return SolveRequest(problem=problem, phases={problem.name: problem}, methods={problem.name: method},
                        backend=backend, transforms=resolve_transforms(transforms),
                        guesses={problem.name: resolve_guess(guess, warm)}, refinement=refinement,
                        verify=verify, progress=progress, warm_start=warm)


def _mission_request(mission, transcription, nodes, solver, intervals, mesh, options, transcription_options,
                     transforms, guess, progress, verify, refine, mesh_tolerance, max_mesh_iterations,
                     mesh_options, solver_options) -> SolveRequest:
    names = [n for n, _ in phase_items(mission)]
    refinement = None
    if refine:
        tolerances = per_phase(mesh_tolerance, names, "mesh_tolerance")
        refinement = Refinement({n: make_options(1e-6 if t is None else t, max_mesh_iterations, mesh_options)
                                 for n, t in tolerances.items()})
        if refinement.first.regularization > 0:
            mission = regularized_mission(mission, refinement.first.regularization)
    phases = dict(phase_items(mission))
    methods = mission_methods(mission, phases, transcription, nodes, intervals, mesh,
                              options_per_phase(transcription_options, names), refine)
    dm = getattr(mission, "default_method", None)
    backend_options = dict(options or {})
    if transcription is None and dm is not None:
        backend_options = {**dm.options_for(solver), **backend_options}
    guesses = phase_guesses(mission, guess, names)
    solver = default_solver(mission, solver)
    if not refine:
        for n, pm in methods.items():
            try:
                pm.transcription = resolve_transcription(pm.transcription, pm.nodes, pm.intervals, pm.mesh,
                                                         pm.options)
                plugins.check_transcription(pm.transcription)
            except MethodOptionError as exc:
                raise MethodOptionError(f"phase {n!r}: {exc}") from exc
    backend = resolve_solver(solver, {**backend_options, **solver_options})
    return SolveRequest(problem=mission, phases=phases, methods=methods, backend=backend,
                        transforms=resolve_transforms(transforms), guesses=guesses, refinement=refinement,
                        verify=verify, progress=progress,
                        warm_start=bool(solver_options.get("warm_start", False)))


def regularized_mission(mission: MultiPhaseProblem, weight: float) -> MultiPhaseProblem:
    """``mission`` with every phase regularized (:func:`ocp.mesh_refinement.regularized_problem`)."""
    import copy

    reg = copy.copy(mission)
    reg.phases = {n: regularized_problem(p, weight) for n, p in phase_items(mission)}
    return reg
