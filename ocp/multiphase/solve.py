"""The front end of multi-phase problems (:func:`ocp.solve` dispatches here).

    mission -> compile_mission (validate phases, links, events)
            -> per phase: method, transforms.apply, compile, Transcription.transcribe -> NLP block
            -> compose (blocks + link, tie and event rows) -> NLP
            -> Backend.solve -> NLPResult -> split per phase -> Solution per phase
            -> transforms.invert per phase -> MultiPhaseSolution -> verify

Every per-phase stage is the single-phase front end's own (:mod:`ocp.solve`).
"""

from __future__ import annotations

import time
from typing import Any, Callable, Mapping, Sequence

import casadi as ca
import numpy as np

from .. import plugins
from ..errors import MethodOptionError, ProblemDefinitionError
from ..model import compile_problem
from ..named import named
from .compose import compose
from .model import MissionModel, compile_mission
from .problem import MultiPhaseProblem
from .solution import MultiPhaseSolution

#: arguments of ocp.solve that may be given per phase (a dict by phase name)
PER_PHASE = ("transcription", "nodes", "intervals", "mesh", "transcription_options", "guess",
             "mesh_tolerance")


def per_phase(value: Any, names: Sequence[str], what: str, dict_means_phases: bool = True) -> dict[str, Any]:
    """``value`` for every phase: a dict by phase name (missing phases: ``None``) or one value for all.

    Raises
    ------
    MethodOptionError
        A dict naming a phase the mission does not have.
    """
    if isinstance(value, Mapping) and dict_means_phases:
        unknown = [k for k in value if k not in names]
        if unknown:
            raise MethodOptionError(
                f"{what} names {', '.join(repr(k) for k in unknown)}, which "
                f"{'is not a phase' if len(unknown) == 1 else 'are not phases'}; the phases are: "
                f"{', '.join(names)}")
        return {n: value.get(n) for n in names}
    return {n: value for n in names}


def _options_per_phase(value: Any, names: Sequence[str]) -> dict[str, Any]:
    """transcription_options: one dict of options for all phases, or a dict of dicts by phase name."""
    if isinstance(value, Mapping) and value and all(k in names for k in value) \
            and all(isinstance(v, Mapping) or v is None for v in value.values()):
        return per_phase(value, names, "transcription_options")
    if isinstance(value, Mapping) and any(k in names for k in value):
        raise MethodOptionError(
            "transcription_options mixes phase names and option names; give either one dict of "
            "options for every phase or {phase: {options}}")
    return {n: value for n in names}


def _guesses(mission: MultiPhaseProblem, guess: Any, names: Sequence[str]) -> dict[str, Any]:
    if isinstance(guess, MultiPhaseSolution):
        missing = [n for n in names if n not in guess.phases]
        if missing:
            raise MethodOptionError(
                f"guess: the solution has no phase {', '.join(map(repr, missing))}; its phases are: "
                f"{', '.join(guess.phases)}")
        return {n: solution_guess(guess.phases[n]) for n in names}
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
        if g is not None and not isinstance(g, Mapping):
            from ..solution import Solution

            if isinstance(g, Solution):
                g = solution_guess(g)
            else:
                raise MethodOptionError(f"guess[{n!r}] must be a dict (single-phase format), got {type(g).__name__}")
        merged = dict(base[n] or {})
        merged.update(g or {})
        out[n] = merged or None
    return out


def solution_guess(sol) -> dict[str, Any]:
    """A single-phase guess dict from a :class:`ocp.Solution` (its nodes; controls interpolated)."""
    t = np.asarray(sol.t, float)
    keep = np.r_[True, np.diff(t) > 0]
    return {"t": t[keep], "t0": float(sol.t0), "tf": float(sol.tf),
            "states": {n: np.asarray(v)[keep] for n, v in sol.states.items()},
            "controls": {n: np.asarray(v)[keep] for n, v in sol.controls.items()},
            "parameters": dict(sol.parameters)}


def _phase_transforms(chain: list, names: Sequence[str], phases: dict) -> dict[str, list]:
    """Which transforms apply to which phase (a transform's ``multiphase`` scope)."""
    out = {n: [] for n in names}
    for t in chain:
        scope = getattr(t, "multiphase", "each")
        who = plugins.origin(t, "transforms")
        if scope is None:
            reason = getattr(t, "multiphase_reason", "") or "it does not support phases"
            raise ProblemDefinitionError(f"{who} cannot be applied to a multi-phase problem: {reason}")
        if scope == "last":
            targets = [names[-1]]
        elif scope == "each":
            acc = getattr(t, "accepts", None)
            targets = [n for n in names if not callable(acc) or acc(phases[n])]
            if not targets:
                raise ProblemDefinitionError(f"{who} accepts none of the phases {', '.join(names)}")
        else:
            raise ProblemDefinitionError(
                f"{who} has multiphase = {scope!r}; it must be 'each', 'last' or None")
        for n in targets:
            out[n].append(t)
    return out


def ends_map(user: Any, transformed: Any) -> ca.Function | None:
    """``(t0, x0, tf, xf, p)`` of ``transformed`` -> those of the user's phase ``user`` (None: identity).

    Follows ``transformed.base`` down to ``user`` through each derived problem's
    ``ends_of_base``; a transformed problem without that hook must keep the
    user's states and parameters as its first entries.
    """
    if transformed is user:
        return None
    mt = compile_problem(transformed)
    t0, tf = ca.SX.sym("t0"), ca.SX.sym("tf")
    x0, xf = ca.SX.sym("x0", mt.nx), ca.SX.sym("xf", mt.nx)
    p = ca.SX.sym("p", mt.np_)
    ends = (t0, named(x0, mt.state_names), tf, named(xf, mt.state_names), named(p, mt.parameter_names))
    prob = transformed
    while prob is not user:
        hook = getattr(prob, "ends_of_base", None)
        base = getattr(prob, "base", None)
        if callable(hook) and base is not None:
            e = hook(*ends)
            ends = (e[0], named(ca.vertcat(e[1]), [v.name for v in base.states]), e[2],
                    named(ca.vertcat(e[3]), [v.name for v in base.states]),
                    named(ca.vertcat(e[4]), [v.name for v in (base.parameters or [])]))
            prob = base
            continue
        ux = [v.name for v in user.states]
        upn = [v.name for v in (user.parameters or [])]
        tx = [v.name for v in prob.states]
        tpn = [v.name for v in (prob.parameters or [])]
        if tx[:len(ux)] != ux or tpn[:len(upn)] != upn:
            raise ProblemDefinitionError(
                f"a transform changed the states or parameters of phase {getattr(user, 'name', '?')!r} "
                "without saying how its ends map back (give the transformed problem a `base` and an "
                "ends_of_base(t0, x0, tf, xf, p) method, as ocp.transforms.DerivedProblem does)")
        ends = (ends[0], ends[1][0:len(ux)], ends[2], ends[3][0:len(ux)], ends[4][0:len(upn)])
        break
    col = [ca.reshape(ca.SX(e), -1, 1) for e in ends]
    return ca.Function("ends_map", [t0, x0, tf, xf, p], col)


def _methods(mission: MultiPhaseProblem, mm: MissionModel, transcription, nodes, intervals, mesh, options,
             solver=None):
    """Per phase (transcription, nodes, intervals, mesh) and the mission's solver options."""
    from ..solve import default_method

    names = mm.phase_names
    dm = getattr(mission, "default_method", None)
    tr = per_phase(transcription, names, "transcription")
    nd = per_phase(nodes, names, "nodes")
    iv = per_phase(intervals, names, "intervals")
    ms = per_phase(mesh, names, "mesh")
    opts = dict(options or {})
    if transcription is None and dm is not None:
        merged = dm.options_for(solver)
        merged.update(opts)
        opts = merged
    out = {}
    for n in names:
        t, k, m, i = tr[n], nd[n], ms[n], iv[n]
        if t is None and dm is not None:
            t = per_phase(dm.transcription, names, "default_method.transcription")[n]
            if k is None and i is None and m is None:
                k = per_phase(dm.nodes, names, "default_method.nodes")[n]
                i = per_phase(dm.intervals, names, "default_method.intervals")[n]
                m = per_phase(getattr(dm, "mesh", None), names, "default_method.mesh")[n]
        try:
            t, k, i, m, _ = default_method(mm.phases[n], t, k, i, m, None)
        except MethodOptionError as exc:
            raise MethodOptionError(f"phase {n!r}: {exc}") from exc
        out[n] = (t, k, i, m)
    return out, opts


def solve_mission(mission: MultiPhaseProblem, transcription: Any = None, nodes: Any = None,
                  solver: Any = None, intervals: Any = None, mesh: Any = None,
                  options: dict | None = None, transcription_options: dict | None = None,
                  transforms: Sequence[Any] | None = None, guess: Any = None,
                  progress: Callable | None = None, verify: bool = True,
                  mesh_tolerance: Any = None, max_mesh_iterations: int | None = None,
                  mesh_options: dict | None = None, **solver_options: Any) -> MultiPhaseSolution:
    """Solve a multi-phase problem; the arguments are those of :func:`ocp.solve`.

    ``transcription``, ``nodes``, ``intervals``, ``mesh``, ``transcription_options``,
    ``guess`` and ``mesh_tolerance`` take one value for every phase or a dict by
    phase name; the solver and its options are the mission's (one NLP).
    """
    if mesh_tolerance is not None or max_mesh_iterations is not None or mesh_options:
        from .refine import solve_mission_refined

        return solve_mission_refined(
            mission, transcription=transcription, nodes=nodes, solver=solver, intervals=intervals,
            mesh=mesh, options=options, transcription_options=transcription_options,
            transforms=transforms, guess=guess, progress=progress, verify=verify,
            mesh_tolerance=mesh_tolerance, max_mesh_iterations=max_mesh_iterations,
            mesh_options=mesh_options, **solver_options)
    t_start = time.perf_counter()
    mm = compile_mission(mission)
    prepared = prepare_mission(mission, mm, transcription, nodes, solver, intervals, mesh, options,
                               transcription_options, transforms, guess, solver_options)
    return solve_prepared(prepared, progress, verify, t_start)


def prepare_mission(mission, mm, transcription, nodes, solver, intervals, mesh, options,
                    transcription_options, transforms, guess, solver_options):
    """Every stage up to the composed NLP: methods, transforms, blocks, composition, backend."""
    from ..solve import apply_transforms, resolve_solver, resolve_transcription, resolve_transforms, transcribe

    names = mm.phase_names
    methods, opts = _methods(mission, mm, transcription, nodes, intervals, mesh, options, solver)
    topts = _options_per_phase(transcription_options, names)
    guesses = _guesses(mission, guess, names)
    dm = getattr(mission, "default_method", None)
    if solver is None:
        solver = dm.solver if dm is not None else "ipopt"
    solver_opts = dict(opts)
    solver_opts.update(solver_options)
    trs = {}
    for n in names:
        t, k, i, m = methods[n]
        try:
            trs[n] = resolve_transcription(t, k, i, m, topts[n])
            plugins.check_transcription(trs[n])
        except MethodOptionError as exc:
            raise MethodOptionError(f"phase {n!r}: {exc}") from exc
    backend = resolve_solver(solver, solver_opts)
    plugins.check_backend(backend)
    chains = _phase_transforms(resolve_transforms(transforms), names, mm.phases)
    tps, inverse, maps = {}, {}, {}
    for n in names:
        prob, inverse[n] = apply_transforms(chains[n], mm.phases[n])
        tps[n] = transcribe(trs[n], prob, guesses[n], inverse[n],
                            model=mm.models[n] if prob is mm.phases[n] else None)
        maps[n] = ends_map(mm.phases[n], prob)
    scale = all(bool(getattr(trs[n], "options", {}).get("scale", True)) for n in names)
    cp = compose(mm, tps, maps, scale=scale)
    return {"mission": mission, "model": mm, "transcriptions": trs, "backend": backend, "tps": tps,
            "inverse": inverse, "composed": cp}


def solve_prepared(prepared: dict, progress: Callable | None, verify: bool, t_start: float):
    """Solve a prepared mission: the backend on the composed NLP, then one solution per phase."""
    from ..solve import finish, run

    mm, cp, backend = prepared["model"], prepared["composed"], prepared["backend"]
    trs, tps, inverse = prepared["transcriptions"], prepared["tps"], prepared["inverse"]
    result = run(backend, cp.nlp, progress)
    wall = time.perf_counter() - t_start
    subs = cp.split(result)
    phases = {}
    for n in mm.phase_names:
        s = tps[n].solution(subs[n], wall_time=wall)
        phases[n] = finish(s, trs[n], backend, inverse[n], mm.phases[n])
    nlp = cp.nlp
    stats = {
        "iterations": int(result.iterations), "solve_time_s": float(result.solve_time),
        "build_time_s": float(sum(tp.build_time for tp in tps.values()) + cp.build_time),
        "wall_time_s": float(wall), "n_variables": nlp.n, "n_constraints": nlp.m,
        "nodes": {n: phases[n].stats.get("nodes") for n in mm.phase_names},
        "intervals": {n: phases[n].stats.get("intervals") for n in mm.phase_names},
        "mesh": {n: phases[n].stats.get("mesh") for n in mm.phase_names},
        "native_status": str(result.native_status),
        "max_nlp_violation": float(nlp.violation(result.x, result.g))
        if result.g is not None and len(result.g) == nlp.m else float("nan"),
        "transcription_options": str({n: trs[n].describe() for n in mm.phase_names}),
        "solver_options": str(backend.describe()),
        **{k: v for k, v in result.stats.items() if isinstance(v, (int, float, str, bool))},
    }
    sol = MultiPhaseSolution(
        problem_name=mm.name,
        transcription="+".join(dict.fromkeys(s.transcription for s in phases.values())),
        solver=result.backend, status=result.status, message=result.message,
        objective_min=float(result.f) * nlp.f_scale, sense=mm.problem.sense, phases=phases,
        parameter_names=[v.name for v in mm.shared], parameter_values=cp.shared_values(result),
        links=[{"a": lk.a, "b": lk.b, "states": list(lk.states), "jump": dict(lk.jump), "time": lk.time}
               for lk in mm.links],
        stats=stats, log=result.log,
    )
    sol.extras["ends"] = cp.ends(result)
    if result.lam_g is not None:
        lam_g, _ = nlp.unscale_multipliers(result.lam_g, None)
        sol.extras["lam_links"] = {lab: {k: float(lam_g[r]) for k, r in rows.items()}
                                   for lab, rows in cp.link_rows.items()}
        sol.extras["lam_events"] = lam_g[cp.event_rows].copy()
    sol.attach(mm)
    if verify:
        sol.verify()
    return sol
