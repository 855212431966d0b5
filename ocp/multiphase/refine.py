"""Mesh refinement of a multi-phase problem: every phase refined on its own error estimates.

Each phase keeps a :class:`ocp.mesh_refinement.PhaseMesh` (the same state
machine as a single-phase refined solve: switch detection, free mesh points at
bang-bang switches, the polishing solve, ph updates).  Each mesh iteration
solves the whole mission once; then every phase whose intervals miss the
tolerance gets a new mesh, the others keep theirs, and all are warm-started
from the last solution (with their multipliers).  The loop ends when every
phase meets the tolerance (``mesh_tolerance`` may differ per phase).
"""

from __future__ import annotations

import time
from typing import Any, Sequence

import numpy as np

from ..mesh_refinement import (PhaseMesh, finish_refined, is_ipopt, loop_solver_options, make_options,
                               regularized_problem, transcription_class)
from .problem import MultiPhaseProblem


def _regularized(mission: MultiPhaseProblem, weight: float) -> MultiPhaseProblem:
    import copy

    reg = copy.copy(mission)
    items = mission.phases.items() if hasattr(mission.phases, "items") else mission.phases
    reg.phases = {n: regularized_problem(p, weight) for n, p in items}
    return reg


def solve_mission_refined(mission: MultiPhaseProblem, transcription: Any = None, nodes: Any = None,
                          solver: Any = None, intervals: Any = None, mesh: Any = None,
                          options: dict | None = None, transcription_options: Any = None,
                          transforms: Sequence[Any] | None = None, guess: Any = None, progress=None,
                          verify: bool = True, mesh_tolerance: Any = None,
                          max_mesh_iterations: int | None = None, mesh_options: dict | None = None,
                          **solver_options: Any):
    """:func:`ocp.solve` of a mission with ``mesh_tolerance`` (one value or a dict by phase).

    Returns
    -------
    MultiPhaseSolution
        Each phase's solution carries its own ``mesh_history``, ``mesh_errors``
        and ``mesh_*`` stats; the mission's ``mesh_history`` has one entry per
        mesh iteration with ``"phases"``: the phases' entries.
    """
    from .model import compile_mission
    from .solve import _methods, _options_per_phase, per_phase, prepare_mission, solve_prepared

    t_start = time.perf_counter()
    mm0 = compile_mission(mission)
    names = mm0.phase_names
    tols = per_phase(mesh_tolerance, names, "mesh_tolerance")
    tols = {n: 1e-6 if t is None else t for n, t in tols.items()}
    opts = {n: make_options(tols[n], max_mesh_iterations, mesh_options) for n in names}
    o0 = opts[names[0]]
    if o0.regularization > 0:
        mission = _regularized(mission, o0.regularization)
    mm = compile_mission(mission)
    methods, sopts = _methods(mission, mm, transcription, nodes, intervals, mesh, options, solver)
    topts = _options_per_phase(transcription_options, names)
    dm = getattr(mission, "default_method", None)
    if solver is None:
        solver = dm.solver if dm is not None else "ipopt"
    solver_options = dict(solver_options)
    given = {**sopts, **solver_options}
    solver_options.update(loop_solver_options(solver, given, min(tols.values())))
    meshes: dict[str, PhaseMesh] = {}
    for n in names:
        t, k, i, m = methods[n]
        explicit = per_phase(nodes, names, "nodes")[n] is not None or \
            per_phase(intervals, names, "intervals")[n] is not None or \
            per_phase(mesh, names, "mesh")[n] is not None
        tcls, to, k, m = transcription_class(t, dict(topts[n] or {}), k if explicit else None,
                                             i if explicit else None, m if explicit else None)
        meshes[n] = PhaseMesh(tcls, to, k, i if explicit else None, m, opts[n], name=n)

    history: list[dict[str, Any]] = []
    sol = None
    converged = False
    stop_reason = "max_mesh_iterations"
    current = guess
    last_ok = None
    for it in range(o0.max_iterations):
        t_it = time.perf_counter()
        so_it = dict(solver_options)
        if is_ipopt(solver) and "max_wall_time" not in given:
            so_it["max_wall_time"] = max(1.0, o0.max_time_s - (time.perf_counter() - t_start))
        trs, nds, mss, tos = {}, {}, {}, {}
        for n, pm in meshes.items():
            nds[n], mss[n], tos[n] = pm.method()
            trs[n] = pm.tcls
        prepared = prepare_mission(mission, mm, trs, nds, solver, None, mss, sopts, tos, transforms,
                                   current, so_it)
        sol_it = solve_prepared(prepared, progress, False, t_it)
        wall = time.perf_counter() - t_it
        for n, pm in meshes.items():
            pm.observe(sol_it.phases[n], it, wall)
        history.append({
            "iteration": it, "status": sol_it.status, "objective": float(sol_it.objective),
            "final_time": float(sol_it.final_time), "nlp_iterations": int(sol_it.stats.get("iterations", 0)),
            "n_variables": int(sol_it.stats.get("n_variables", 0)), "wall_time_s": float(wall),
            "nodes": int(sum(pm.history[-1]["nodes"] for pm in meshes.values())),
            "intervals": int(sum(pm.history[-1]["intervals"] for pm in meshes.values())),
            "max_error": float(max(pm.history[-1]["max_error"] for pm in meshes.values())),
            "phases": {n: pm.history[-1] for n, pm in meshes.items()},
        })
        sol = sol_it
        if not sol_it.success:
            stop_reason = f"NLP status {sol_it.status}"
            break
        last_ok = (sol_it, it)
        all_met = all(pm.met for pm in meshes.values())
        if not all_met and (it == o0.max_iterations - 1):
            break
        if not all_met and time.perf_counter() - t_start > o0.max_time_s:
            stop_reason = f"max_time_s ({o0.max_time_s:g} s) exceeded"
            break
        states = {n: pm.step(sol_it.phases[n]) for n, pm in meshes.items()}
        history[-1]["actions"] = dict(states)
        if all(s == "converged" for s in states.values()):
            converged, stop_reason = True, "tolerance met"
            break
        bad = [f"phase {n!r}: {s}" for n, s in states.items() if s not in ("converged", "polish", "refine")]
        if bad:
            stop_reason = "; ".join(bad)
            break
        current = {}
        for n, pm in meshes.items():
            if states[n] == "converged":
                pm.hold(sol_it.phases[n])
            if pm.guess is None:
                current[n] = (guess or {}).get(n) if isinstance(guess, dict) else None
                continue
            g = dict(pm.guess)
            if pm.multipliers is not None and not transforms:
                g["multipliers"] = pm.multipliers
                if is_ipopt(solver) and "warm_start" not in given:
                    solver_options["warm_start"] = True
            current[n] = g
        current = {n: g for n, g in current.items() if g is not None}

    assert sol is not None
    k = len(history)                              # the mesh iteration whose solution is returned
    if not sol.success and last_ok is not None and last_ok[1] < len(history) - 1:
        sol, k = last_ok[0], last_ok[1] + 1
        stop_reason += f"; returned the solution of mesh iteration {last_ok[1]}"
    total = time.perf_counter() - t_start
    for n, pm in meshes.items():
        h = pm.history[k - 1]
        ph = sol.phases[n]
        ph.extras["mesh_history"] = pm.history[:k]
        ph.extras["mesh_errors"] = np.asarray(h["errors"], float)
        ph.stats.update({"mesh_max_error": float(h["max_error"]), "mesh_tolerance": float(opts[n].tolerance),
                         "mesh_iterations": k, "mesh_converged": bool(h["max_error"] <= opts[n].tolerance)})
    errors = np.array([pm.history[k - 1]["max_error"] for pm in meshes.values()], float)
    finish_refined(sol, errors, history[:k], converged, stop_reason, o0, total, mm.name)
    if verify and sol.success:
        sol.verify()
    return sol
