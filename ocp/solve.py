"""The solve front end: the one place that knows every stage.

    problem -> transforms.apply -> compile (validate) -> Transcription.transcribe -> NLP
            -> Backend.solve -> NLPResult -> Solution -> verify -> transforms.invert
"""

from __future__ import annotations

import time
from typing import Any, Callable, Sequence

from . import plugins, registry
from .errors import MethodOptionError, ProblemDefinitionError, UnknownNameError
from .guess import front_end_guess
from .model import compile_problem
from .progress import GuardedProgress, interrupted_result
from .problem import OptimalControlProblem


def resolve_problem(problem: Any, **settings: Any):
    """A problem instance from an instance, a class or a registry name (+ settings).

    Returns an :class:`OptimalControlProblem` or an :class:`ocp.MultiPhaseProblem`.
    """
    from .multiphase.problem import MultiPhaseProblem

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
        except TypeError as exc:
            raise ProblemDefinitionError(f"cannot create problem {problem.__name__}: {exc}") from exc
    elif settings:
        raise ProblemDefinitionError("settings can only be given with a problem name or class")
    if not isinstance(problem, kinds):
        raise ProblemDefinitionError(
            f"expected an ocp.OptimalControlProblem or ocp.MultiPhaseProblem (instance, class or name), "
            f"got {type(problem).__name__}"
        )
    return problem


def _check_int(name: str, value: Any, minimum: int):
    """``value`` checked as a whole number >= ``minimum`` (numpy integers accepted and made
    ``int``; for ``nodes`` also a list or array of them); ``None`` stays ``None``."""
    import numpy as np

    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        if isinstance(value, (list, tuple, np.ndarray)) and name == "nodes":
            return [_check_int(name, v, minimum) for v in np.asarray(value, dtype=object).reshape(-1)]
        raise MethodOptionError(f"{name} must be a whole number >= {minimum}, got {value!r}")
    if value < minimum:
        raise MethodOptionError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def resolve_transcription(transcription: Any, nodes=None, intervals=None, mesh=None, options=None):
    """A transcription instance from a name, class or instance."""
    options = dict(options or {})
    if isinstance(transcription, str):
        transcription = registry.get("transcriptions", transcription)
    if isinstance(transcription, type):
        kw = {}
        if nodes is not None:
            kw["nodes"] = nodes
        if intervals is not None:
            kw["intervals"] = intervals
        if mesh is not None:
            kw["mesh"] = mesh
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


def resolve_solver(solver: Any, options: dict | None = None):
    """A backend instance from a name, class or instance."""
    options = dict(options or {})
    if isinstance(solver, str):
        solver = registry.get("solvers", solver)
    if isinstance(solver, type):
        return plugins.construct(solver, "solvers", {}, options)
    if not hasattr(solver, "solve"):
        raise UnknownNameError(f"solver must be a name, a Backend class or instance, got {solver!r}")
    if options:  # on a copy: the caller's configured instance is left as it was
        plugins.check_backend(solver)
        solver = plugins.with_options(solver, options)
    return solver


def resolve_transforms(transforms: Sequence[Any] | None) -> list:
    out = []
    for t in transforms or []:
        if isinstance(t, str):
            t = registry.get("transforms", t)
        if isinstance(t, type):
            t = plugins.construct(t, "transforms", {}, {})
        plugins.check_transform(t)
        out.append(t)
    return out


def solve(problem: Any, transcription: Any = None, nodes: int | Sequence[int] | None = None,
          solver: Any = None, intervals: int | None = None, mesh: Sequence[float] | None = None,
          options: dict | None = None, transcription_options: dict | None = None,
          transforms: Sequence[Any] | None = None, guess: Any = None,
          progress: Callable[[int, float, float, dict], None] | None = None,
          verify: bool = True, mesh_tolerance: float | None = None,
          max_mesh_iterations: int | None = None, mesh_options: dict | None = None,
          **solver_options: Any):
    """Solve an optimal control problem by direct transcription.

    Parameters
    ----------
    problem : OptimalControlProblem, class or str
        The problem (a registry name uses its default settings).
    transcription : str, class or instance, optional
        ``"lg"`` (default unless the problem recommends another), ...
    nodes : int or sequence of int, optional
        Nodes per interval (collocation points for pseudospectral methods,
        segments for low-order methods).
    solver : str, class or instance, optional
        ``"ipopt"`` (default), ...
    intervals : int, optional
        Number of uniform mesh intervals (default 1).
    mesh : sequence of float, optional
        Relative interval lengths (overrides ``intervals``).
    options, **solver_options
        Backend options (e.g. ``tol=1e-10``, ``max_iter=500``).
    transcription_options : dict, optional
        Transcription options (e.g. ``{"scale": False}``).
    transforms : sequence, optional
        Problem transforms applied before transcription, inverted after.
    guess : dict or Solution, optional
        Initial guess overriding ``problem.guess()`` (same format, see :mod:`ocp.guess`;
        an unknown key or name raises), or any earlier :class:`Solution` of the problem
        (any transcription, mesh or backend; ``sol.as_guess()`` is the dict).  With the
        option ``warm_start=True`` the solution's multipliers are moved onto the new mesh
        too (IPOPT: its warm-start mode; a backend without a ``warm_start`` option starts
        from them whenever it uses initial multipliers); without multipliers to start from
        ``warm_start=True`` warns.
    progress : callable, optional
        Called each iteration as ``progress(iteration, objective, infeasibility, extras)``.
    verify : bool
        Run the a-posteriori check (default True).
    mesh_tolerance : float, optional
        When given, refine the mesh (ph scheme of Patterson, Hager & Rao 2015,
        see :mod:`ocp.mesh_refinement`) until every interval's relative error
        estimate is <= this; ``nodes``/``intervals``/``mesh`` are the initial mesh.
    max_mesh_iterations : int, optional
        Maximum number of mesh iterations (default 10).
    mesh_options : dict, optional
        Other refinement options: ``min_degree``, ``max_degree``,
        ``max_intervals``, ``warm_start``, ``extra_points``.

    Returns
    -------
    Solution
    """
    t_start = time.perf_counter()
    user_problem = resolve_problem(problem)
    if _is_mission(user_problem):
        from .multiphase.solve import solve_mission

        return solve_mission(user_problem, transcription=transcription, nodes=nodes, solver=solver,
                             intervals=intervals, mesh=mesh, options=options,
                             transcription_options=transcription_options, transforms=transforms,
                             guess=guess, progress=progress, verify=verify,
                             mesh_tolerance=mesh_tolerance, max_mesh_iterations=max_mesh_iterations,
                             mesh_options=mesh_options, **solver_options)
    if mesh_tolerance is not None or max_mesh_iterations is not None or mesh_options:
        from .mesh_refinement import solve_refined

        return solve_refined(user_problem, transcription, nodes, solver, intervals, mesh, options,
                             transcription_options, transforms, guess, progress, verify,
                             mesh_tolerance=1e-6 if mesh_tolerance is None else mesh_tolerance,
                             max_mesh_iterations=max_mesh_iterations, mesh_options=mesh_options,
                             **solver_options)
    transcription, nodes, intervals, mesh, options = default_method(
        user_problem, transcription, nodes, intervals, mesh, options, solver)
    if solver is None:
        dm = getattr(user_problem, "default_method", None)
        solver = dm.solver if dm is not None else "ipopt"
    solver_opts = dict(options or {})
    solver_opts.update(solver_options)
    guess, solver_opts = front_end_guess(guess, solver, solver_opts)   # a Solution, warm_start

    tr = resolve_transcription(transcription, nodes, intervals, mesh, transcription_options)
    backend = resolve_solver(solver, solver_opts)
    chain = resolve_transforms(transforms)
    plugins.check_transcription(tr)
    plugins.check_backend(backend)

    prob, inverse = apply_transforms(chain, user_problem)
    tp = transcribe(tr, prob, guess, inverse)
    result = run(backend, tp.nlp, progress)
    sol = tp.solution(result, wall_time=time.perf_counter() - t_start)
    sol = finish(sol, tr, backend, inverse, user_problem)
    if verify:
        from .verify import verify_counted

        verify_counted(sol)            # its time is part of wall_time_s
    return sol


def _is_mission(problem: Any) -> bool:
    from .multiphase.problem import MultiPhaseProblem

    return isinstance(problem, MultiPhaseProblem)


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
    nodes = _check_int("nodes", nodes, 1)
    intervals = _check_int("intervals", intervals, 1)
    return transcription, nodes, intervals, mesh, options


def apply_transforms(chain: Sequence[Any], problem: OptimalControlProblem):
    """``problem`` through the transforms of ``chain`` in order: (new problem, inverse data)."""
    inverse = []
    for t in chain:
        problem, data = plugins.apply_transform(t, problem)
        inverse.append((t, data))
    return problem, inverse


def transcribe(tr: Any, problem: OptimalControlProblem, guess: dict | None, inverse: list, model=None):
    """Compile (validate) ``problem`` (unless its ``model`` is given) and transcribe it;
    multipliers of ``guess`` warm-start it."""
    model = compile_problem(problem) if model is None else model
    tp = plugins.transcribe(tr, model, guess)
    if guess and guess.get("multipliers") is not None and not inverse:
        _warm_multipliers(tp, guess["multipliers"])
    return tp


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


def finish(sol, tr: Any, backend: Any, inverse: list, user_problem: OptimalControlProblem):
    """The solution of the user's problem: method records, transforms inverted, model attached."""
    sol.stats["transcription_options"] = str(tr.describe())
    sol.stats["solver_options"] = str(backend.describe())
    if not getattr(backend, "returns_multipliers", True):
        sol.stats["costates"] = f"unavailable: solver {getattr(backend, 'name', backend)!r} returns no multipliers"
    for t, data in reversed(inverse):
        sol = plugins.invert_transform(t, sol, data)
    if inverse:
        sol.attach(compile_problem(user_problem))
    return sol


def _warm_multipliers(tp, data) -> None:
    """Initial multipliers of ``tp.nlp`` from another mesh's solution (see
    :mod:`transcriptions.multipliers`); skipped when the transcription has no layout for it."""
    from transcriptions.multipliers import initial_multipliers

    if getattr(tp, "layout", None) is None or not hasattr(tp.layout, "defect_rows"):
        return
    try:
        tp.nlp.lam_g0, tp.nlp.lam_x0 = initial_multipliers(tp, data)
    except Exception as exc:  # noqa: BLE001 - a warm start is an optimisation, never fatal
        import logging

        logging.getLogger("ocp.solve").info("multiplier warm start skipped: %s", exc)
