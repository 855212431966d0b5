"""The mesh-refinement driver: one loop for problems of one or many phases.

Each phase keeps a :class:`PhaseMesh`, the state machine of its mesh (the ph update and switch
detection of :mod:`ocp.mesh_refinement`, free mesh points at bang-bang switches, the polishing
solve).  Each mesh iteration :func:`refine` asks every phase for its transcription (built once
per mesh), hands them to ``solve_on`` (the pipeline's transcribe -> run -> solution stages, given
by :mod:`ocp.pipeline`: this module never calls a front end and imports nothing above it), then
lets each phase observe its part of the solution and choose its next mesh.  Phases that meet the
tolerance keep their mesh while the others refine; the loop ends when every phase meets its
tolerance, a cap is reached, or a solve fails or is interrupted (the last solved mesh is returned
then, with a status that is not a success: ``mesh_not_converged``, ``max_time``, ``interrupted`` or
the failed NLP's, see :func:`refine`).

What the loop tunes in the backend is asked of the backend, never read off its name:

* ``backend.mesh_loop_options(tolerance)``: options for a refined solve (IPOPT: a tighter
  ``tol`` and MUMPS settings that keep the factorisation cheap on growing meshes);
* ``backend.time_limit_option``: the option that caps one solve's wall time, set to what is left
  of the loop's ``max_time_s``;
* a ``warm_start`` option in ``backend.option_defaults``: switched on exactly when the next NLP
  starts from moved multipliers.

An option the caller set explicitly (``backend.explicit_options``) is never changed.
"""

from __future__ import annotations

import logging
import math
import time
import warnings
from typing import Any, Callable

import numpy as np

from . import plugins
from .errors import OcpWarning, ResourceLimitError
from .nlp import SUCCESS_STATUSES
from .mesh_refinement import (DEFAULT_INITIAL_INTERVALS, DEFAULT_INITIAL_NODES, MeshOptions, guess_from_solution,
                              interval_errors, mesh_update)

_log = logging.getLogger("ocp.mesh")


class PhaseMesh:
    """The mesh of one phase through the refinement loop, and its history.

    The loop alternates :meth:`transcription` (the transcription of the next solve, built once
    per mesh), :meth:`observe` (the solution on that mesh: optimised mesh points, interval
    errors, a history entry) and :meth:`step` (the next mesh: a polishing solve, a refined mesh,
    or converged).  ``guess`` and ``multipliers`` are the warm start of the next solve.
    """

    def __init__(self, tcls, t_opts: dict, nodes, intervals, mesh, opts: MeshOptions, name: str = ""):
        if nodes is None and intervals is None and mesh is None:
            nodes, intervals = DEFAULT_INITIAL_NODES, DEFAULT_INITIAL_INTERVALS
        start = plugins.construct(tcls, "transcriptions",
                                  {"nodes": nodes if nodes is not None else max(DEFAULT_INITIAL_NODES, opts.min_degree),
                                   "intervals": intervals or 1, "mesh": mesh}, dict(t_opts))
        self.name = name
        self.tcls, self.t_opts, self.opts = tcls, dict(t_opts), opts
        self.boundaries = np.asarray(start.boundaries, float)
        self.degrees = [int(d) for d in start.degrees]
        self.history: list[dict[str, Any]] = []
        self.errors = np.zeros(0)
        self.free: list[int] = []                       # free mesh points (boundary ids)
        self.fixed: dict[int, dict[int, float]] = {}    # controls fixed on known bang arcs
        self.use_free = opts.scheme == "switch" and opts.free_switches and getattr(tcls, "supports_free_boundaries", True)
        self.polish = False                             # this solve re-checks a converged free/fixed mesh
        self.guess: dict | None = None                  # warm start of the next solve
        self.multipliers = None                         # multiplier data of the next solve's warm start
        self.built: tuple[Any, Any] | None = None       # (mesh key, transcription) of the current mesh

    def transcription(self):
        """The transcription of the current mesh (built on the first call after the mesh changed)."""
        key = (tuple(self.degrees), self.boundaries.tobytes(), tuple(self.free), repr(self.fixed))
        if self.built is None or self.built[0] != key:
            options = dict(self.t_opts)
            if self.free or self.fixed:
                options.update(free_boundaries=list(self.free), fixed_controls=self.fixed,
                               min_boundary_gap=self.opts.min_switch_gap)
            tr = plugins.construct(self.tcls, "transcriptions",
                                   {"nodes": list(self.degrees), "mesh": list(np.diff(self.boundaries))}, options)
            plugins.check_transcription(tr)
            self.built = (key, tr)
        return self.built[1]

    def observe(self, sol, it: int, wall: float) -> None:
        """Record the solution on the current mesh (errors, optimised mesh points, history)."""
        if self.free and sol.success:            # the optimised mesh points
            tb = np.r_[[sg.t_start for sg in sol.segments], sol.segments[-1].t_end]
            self.boundaries = -1.0 + 2.0 * (tb - sol.t0) / (sol.tf - sol.t0)
            self.boundaries[0], self.boundaries[-1] = -1.0, 1.0
        # a transcription may estimate its own intervals' errors (multiple shooting: its integrator's)
        estimate = getattr(self.tcls, "interval_errors", None) or interval_errors
        self.errors = estimate(sol, extra_points=self.opts.extra_points) if sol.success else \
            np.full(len(self.degrees), math.nan)
        self.history.append(self.entry(sol, it, wall))

    def entry(self, sol, it: int, wall: float) -> dict[str, Any]:
        """The history entry of the solve on the current mesh."""
        errors, boundaries, degrees = self.errors, self.boundaries, self.degrees
        t_bounds = sol.t0 + (sol.tf - sol.t0) * (boundaries + 1.0) * 0.5
        stats = sol.stats
        return {
            "iteration": it, "intervals": len(degrees), "degrees": list(degrees),
            "boundaries": [float(x) for x in boundaries], "time_boundaries": [float(x) for x in t_bounds],
            "errors": [float(e) for e in errors], "max_error": float(np.max(errors)) if errors.size else math.nan,
            "nodes": int(sum(degrees)), "n_variables": int(stats.get("n_variables", 0)),
            "n_constraints": int(stats.get("n_constraints", 0)),
            "nlp_iterations": int(stats.get("iterations", 0)),
            "build_time_s": float(stats.get("build_time_s", math.nan)),
            "solve_time_s": float(stats.get("solve_time_s", math.nan)),
            "wall_time_s": float(wall), "status": sol.status,
            "objective": float(sol.objective), "final_time": float(sol.tf),
            "warm_start": bool(it > 0 and self.opts.warm_start), "tolerance": float(self.opts.tolerance),
            "free_boundaries": list(self.free), "fixed_controls": {str(k): {str(i): v for i, v in d.items()}
                                                                   for k, d in self.fixed.items()},
            "polish": bool(self.polish),
        }

    @property
    def met(self) -> bool:
        """Whether every interval of the last observed mesh meets the tolerance."""
        return bool(np.all(self.errors <= self.opts.tolerance))

    def step(self, sol) -> str:
        """The next mesh after :meth:`observe`: ``"converged"``, ``"polish"``, ``"refine"`` or a stop reason.

        ``"polish"``: the tolerance is met with controls fixed on detected bang arcs, so the same
        (optimised) mesh is solved once more with every control free to confirm the structure.
        A stop reason (``max_intervals``, ``max_nodes``) leaves the mesh unchanged.
        """
        self.guess = None
        self.multipliers = None
        if self.met:
            if self.fixed and not self.polish:
                self.polish, self.free, self.fixed = True, [], {}
                self.warm_from(sol, multipliers=False)
                return "polish"
            self.polish = False
            return "converged"
        if self.polish:            # the check with free controls failed: go on without fixed structure
            self.use_free = False
        self.polish = False
        new_b, new_d, free, fixed, notes = mesh_update(sol, self.boundaries, self.degrees, self.errors, self.opts,
                                                       self.free, self.use_free)
        self.history[-1].update(notes)
        if len(new_d) > self.opts.max_intervals:
            return f"max_intervals ({self.opts.max_intervals}) would be exceeded"
        if sum(new_d) > self.opts.max_nodes:
            return f"max_nodes ({self.opts.max_nodes}) would be exceeded"
        self.boundaries, self.degrees, self.free, self.fixed = self.laid_out(new_b, new_d, free, fixed)
        self.warm_from(sol, multipliers=True)
        return "refine"

    def laid_out(self, boundaries, degrees, free, fixed):
        """The mesh in the intervals the transcription lays out (and the error estimate sees).

        A segment transcription (trapezoidal, Hermite-Simpson) turns an interval of degree ``d``
        into ``d`` one-step segments (:meth:`transcriptions.base.Transcription.laid_out`), and the
        solution and its interval errors come per segment; the mesh is then kept in segments
        (free mesh points and fixed controls renumbered), so that the next update pairs each
        error with its own interval.
        """
        tb, td = self.tcls.laid_out(degrees, boundaries)
        if len(td) == len(degrees):
            return np.asarray(boundaries, float), [int(d) for d in degrees], free, fixed
        at = [int(np.argmin(np.abs(tb - b))) for b in boundaries]     # each boundary among the segments'
        fixed_seg = {s: dict(d) for k, d in fixed.items() for s in range(at[k], at[k + 1])}
        return tb, td, [at[j] for j in free], fixed_seg

    def warm_from(self, sol, multipliers: bool) -> None:
        """The warm start of the next solve on the current mesh: ``sol`` at the next
        transcription's points and, with ``multipliers``, its multiplier data."""
        if not self.opts.warm_start:
            return
        self.guess = guess_from_solution(sol, self.transcription().points())
        if multipliers and self.opts.warm_start_multipliers:
            self.multipliers = sol.multiplier_data

    def hold(self, sol) -> None:
        """Keep the mesh for the next solve (another phase refines), warm-started from ``sol``."""
        self.guess = self.multipliers = None
        self.warm_from(sol, multipliers=True)


# --------------------------------------------------------------------------------------
# what the loop asks of the backend
# --------------------------------------------------------------------------------------
def explicit_options(backend) -> frozenset:
    """The options the caller set on ``backend`` (all of them for a backend that does not say)."""
    given = getattr(backend, "explicit_options", None)
    return frozenset(backend.options) if given is None else frozenset(given)


def loop_backend(backend, tolerance: float):
    """``backend`` with its options for a refined solve (``mesh_loop_options``), except those
    the caller set."""
    ask = getattr(backend, "mesh_loop_options", None)
    extra = dict(ask(tolerance)) if callable(ask) else {}
    given = explicit_options(backend)
    extra = {k: v for k, v in extra.items() if k not in given}
    return plugins.with_options(backend, extra) if extra else backend


def iteration_backend(backend, given: frozenset, time_left: float, warm: bool):
    """The backend of one mesh iteration: the time left as its time limit, its ``warm_start``
    option on exactly when the NLP starts from moved multipliers (unless the caller set them)."""
    extra: dict[str, Any] = {}
    cap = getattr(backend, "time_limit_option", None)
    if cap and cap not in given:
        extra[cap] = max(1.0, time_left)
    if "warm_start" in (getattr(backend, "option_defaults", None) or {}) and "warm_start" not in given:
        extra["warm_start"] = bool(warm)
    return plugins.with_options(backend, extra) if extra else backend


# --------------------------------------------------------------------------------------
# the loop
# --------------------------------------------------------------------------------------
def refine(solve_on: Callable, meshes: dict[str, PhaseMesh], backend, guesses: dict[str, Any],
           move_multipliers: bool, name: str):
    """Refine every phase's mesh until each meets its tolerance (see the module docstring).

    Parameters
    ----------
    solve_on : callable
        ``solve_on(transcriptions, guesses, backend) -> (solution, {phase: phase solution})``:
        one solve on the given per-phase transcriptions.
    meshes : dict
        Phase name -> :class:`PhaseMesh` (its options: the tolerance; the first phase's caps).
    backend
        The configured backend.
    guesses : dict
        Phase name -> the caller's guess (the first solve's, and the next ones' without warm starts).
    move_multipliers : bool
        Move the multipliers to the new meshes (False with transforms).
    name : str
        The problem's name (for the warning).

    Returns
    -------
    Solution or MultiPhaseSolution
        The solution on the last solved mesh, with the refinement's records.  Its status is the
        last NLP's when every phase met its tolerance; otherwise the refinement's own (not a
        success): ``interrupted`` (Ctrl-C / SIGTERM during a solve or between them), ``max_time``
        (``max_time_s`` or the backend's time limit), ``mesh_not_converged`` (a cap on mesh
        iterations, intervals or nodes), or the failed NLP's status; the solution is then the
        best one so far (the last mesh whose NLP was solved).
    """
    caps = next(iter(meshes.values())).opts
    t_start = time.perf_counter()
    loop = RefinementLoop(solve_on, meshes, backend, guesses, move_multipliers)
    try:
        loop.run(caps, t_start)
    except KeyboardInterrupt:
        if loop.last_ok is None:
            raise
        loop.stop = ("interrupted", "interrupted by the user between mesh iterations")
        loop.sol = None
    sol, returned = loop.returned()
    record(sol, meshes, loop.history, returned, loop.stop, time.perf_counter() - t_start, name)
    return sol


class RefinementLoop:
    """The state of :func:`refine`: the history, the last solution, the last solved one and why
    the loop stopped (``stop``: (status or None when converged, reason))."""

    def __init__(self, solve_on: Callable, meshes: dict[str, PhaseMesh], backend, guesses: dict[str, Any],
                 move_multipliers: bool):
        self.solve_on, self.meshes, self.guesses, self.move_multipliers = solve_on, meshes, guesses, move_multipliers
        self.given = explicit_options(backend)
        self.backend = loop_backend(backend, min(pm.opts.tolerance for pm in meshes.values()))
        self.history: list[dict[str, Any]] = []
        self.sol, self.last_ok = None, None
        self.stop: tuple[str | None, str] = ("mesh_not_converged", "max_mesh_iterations")

    def run(self, caps: MeshOptions, t_start: float) -> None:
        meshes = self.meshes
        current, warm = dict(self.guesses), False
        for it in range(caps.max_iterations):
            t_it = time.perf_counter()
            backend_it = iteration_backend(self.backend, self.given, caps.max_time_s - (t_it - t_start), warm)
            try:
                sol, parts = self.solve_on({n: pm.transcription() for n, pm in meshes.items()}, current, backend_it)
            except ResourceLimitError as exc:     # the next mesh does not fit: keep the best so far
                if self.last_ok is None:
                    raise
                self.stop = ("mesh_not_converged", f"the next mesh is too large ({exc})")
                return
            self.sol = sol
            wall = time.perf_counter() - t_it
            for n, pm in meshes.items():
                pm.observe(parts[n], it, wall)
            self.history.append(mission_entry(sol, meshes, it, wall) if len(meshes) > 1
                                else meshes[next(iter(meshes))].history[-1])
            if sol.success:
                self.last_ok = (sol, it)        # recorded: an interruption from here on returns it
            log_iteration(self.history[-1])
            if not sol.success:
                self.stop = (sol.status, f"NLP status {sol.status}")
                return
            all_met = all(pm.met for pm in meshes.values())
            if not all_met and it == caps.max_iterations - 1:
                return
            if not all_met and time.perf_counter() - t_start > caps.max_time_s:
                self.stop = ("max_time", f"max_time_s ({caps.max_time_s:g} s) exceeded")
                return
            states = {n: pm.step(parts[n]) for n, pm in meshes.items()}
            if len(meshes) > 1:
                self.history[-1]["actions"] = dict(states)
            if all(s == "converged" for s in states.values()):
                self.stop = (None, "tolerance met")
                return
            bad = [(n, s) for n, s in states.items() if s not in ("converged", "polish", "refine")]
            if bad:
                self.stop = ("mesh_not_converged", bad[0][1] if len(meshes) == 1 else
                             "; ".join(f"phase {n!r}: {s}" for n, s in bad))
                return
            current, warm = next_guesses(meshes, states, parts, self.guesses, self.move_multipliers)

    def returned(self):
        """The solution to return and its mesh iteration: the last one, or the last solved one
        when the last NLP failed (or the loop was interrupted between solves)."""
        returned = len(self.history) - 1
        sol = self.sol
        if (sol is None or not sol.success) and self.last_ok is not None and self.last_ok[1] < returned \
                or sol is None:
            sol, returned = self.last_ok
            self.stop = (self.stop[0], self.stop[1] + f"; returned the solution of mesh iteration {returned}")
        return sol, returned


def verifiable(sol) -> bool:
    """Whether a refined solution is worth the a-posteriori check: its mesh's NLP was solved and
    the run was not interrupted (the user is waiting)."""
    return sol.stats.get("mesh_nlp_status", sol.status) in SUCCESS_STATUSES and sol.status != "interrupted"


def next_guesses(meshes: dict[str, PhaseMesh], states: dict[str, str], parts: dict, guesses: dict,
                 move_multipliers: bool) -> tuple[dict[str, Any], bool]:
    """Each phase's guess for the next solve, and whether any starts from moved multipliers."""
    out, warm = {}, False
    for n, pm in meshes.items():
        if states[n] == "converged":
            pm.hold(parts[n])
        if pm.guess is None:                # without warm starts the caller's guess stays
            out[n] = guesses.get(n)
            continue
        g = dict(pm.guess)
        if pm.multipliers is not None and move_multipliers:
            g["multipliers"] = pm.multipliers
            warm = True
        out[n] = g
    return out, warm


def mission_entry(sol, meshes: dict[str, PhaseMesh], it: int, wall: float) -> dict[str, Any]:
    """The history entry of one mesh iteration of several phases (``"phases"``: theirs)."""
    last = {n: pm.history[-1] for n, pm in meshes.items()}
    return {
        "iteration": it, "status": sol.status, "objective": float(sol.objective),
        "final_time": float(sol.final_time), "nlp_iterations": int(sol.stats.get("iterations", 0)),
        "n_variables": int(sol.stats.get("n_variables", 0)), "wall_time_s": float(wall),
        "nodes": int(sum(h["nodes"] for h in last.values())),
        "intervals": int(sum(h["intervals"] for h in last.values())),
        "max_error": float(max(h["max_error"] for h in last.values())),
        "phases": last,
    }


def log_iteration(h: dict) -> None:
    _log.info("mesh iteration %d: %d intervals, %d nodes, max error %.3e, tf %.8g, %d NLP iterations, "
              "%.2f s (%s)", h["iteration"], h["intervals"], h["nodes"], h["max_error"], h["final_time"],
              h["nlp_iterations"], h["wall_time_s"], h["status"])


def record(sol, meshes: dict[str, PhaseMesh], history: list[dict], returned: int, stop: tuple[str | None, str],
           total: float, name: str) -> None:
    """The refinement's records on the returned solution (mesh iteration ``returned``) and, with
    several phases, on each phase's solution; when it did not converge, its status (``stop[0]``,
    also on each phase), the message and the warning."""
    caps = next(iter(meshes.values())).opts
    status, stop_reason = stop
    converged = status is None
    if len(meshes) == 1:
        errors = np.asarray(history[returned]["errors"], float)
    else:
        errors = np.array([pm.history[returned]["max_error"] for pm in meshes.values()], float)
        for n, pm in meshes.items():
            h = pm.history[returned]
            phase = sol.phases[n]
            phase.extras["mesh_history"] = pm.history
            phase.extras["mesh_errors"] = np.asarray(h["errors"], float)
            phase.stats.update({"mesh_max_error": float(h["max_error"]), "mesh_tolerance": float(pm.opts.tolerance),
                                "mesh_iterations": len(history),
                                "mesh_converged": bool(h["max_error"] <= pm.opts.tolerance)})
    sol.extras["mesh_errors"] = errors
    sol.extras["mesh_history"] = history
    sol.stats.update({
        "mesh_max_error": float(np.max(errors)) if len(errors) else math.nan,
        "mesh_regularization": float(caps.regularization),
        "mesh_iterations": len(history), "mesh_converged": bool(converged),
        "mesh_tolerance": float(caps.tolerance), "mesh_stop_reason": stop_reason,
        "mesh_total_iterations": int(sum(h["nlp_iterations"] for h in history)),
        "mesh_total_time_s": float(total), "wall_time_s": float(total),
        "mesh_options": str(caps.__dict__), "mesh_nlp_status": sol.status,
    })
    if converged:
        return
    note = (f"mesh refinement NOT converged: max interval error {sol.stats['mesh_max_error']:.3g} > "
            f"mesh_tolerance {caps.tolerance:g} ({stop_reason})")
    sol.message = f"{sol.message}; {note}"
    for part in [sol, *getattr(sol, "phases", {}).values()]:
        part.status = status
    warnings.warn(
        f"mesh refinement of {name!r} stopped after {len(history)} mesh iteration(s) "
        f"({stop_reason}) with max interval error {sol.stats['mesh_max_error']:.3g} > mesh_tolerance "
        f"{caps.tolerance:g}: status {status}; raise max_mesh_iterations / max_intervals / max_nodes / "
        "max_time_s / max_degree or loosen the tolerance",
        OcpWarning, stacklevel=5,
    )
