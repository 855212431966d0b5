"""Reading and writing solution files (JSON, versioned, lossless, atomic, checked).

A solution writes itself (:meth:`ocp.Solution.to_dict`, :meth:`ocp.MultiPhaseSolution.to_dict`;
values through :func:`ocp.files.encode`, files through :func:`ocp.files.write_text_atomic`, with a
checksum of the content, :func:`ocp.files.content_checksum`); this module reads either kind back
(:func:`load_solution`) and checks what it reads: the checksum (an edited or damaged file is
refused), every field's type and shape, finite times, increasing node times, a known status, and,
with a problem given, that the problem's names and sizes are the file's.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from .errors import SolutionFileError
from .files import CHECKSUM_KEY, content_checksum, decode, read_json, with_checksum, write_text_atomic
from .multiphase.solution import MISSION_FIELDS, MISSION_FORMAT, MISSION_FORMAT_VERSION, MultiPhaseSolution
from .nlp import STATUSES, SUCCESS_STATUSES
from .solution import FILE_ALGEBRAIC, FILE_ARRAYS, FILE_SCALARS, FORMAT, FORMAT_VERSION, Segment, Solution


def solution_to_dict(sol) -> dict:
    """A JSON-ready dictionary of every field of a solution (single- or multi-phase)."""
    return sol.to_dict()


def solution_from_dict(d: dict, source: str = "<dict>"):
    """Rebuild a solution from :func:`solution_to_dict` output (checked, see the module docstring)."""
    if isinstance(d, dict) and d.get("format") == MISSION_FORMAT:
        check_version(d, source, MISSION_FORMAT_VERSION, "multi-phase ")
        check_checksum(d, source)
        return _mission_from_dict(d, source)
    check_phase_format(d, source)
    check_checksum(d, source)
    return _phase_from_dict(d, source)


def check_phase_format(d: Any, source: str) -> None:
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        raise SolutionFileError(f"{source} is not an ocpkit solution file (no 'format': {FORMAT!r})")
    check_version(d, source, FORMAT_VERSION, "")


def check_version(d: dict, source: str, newest: int, kind: str) -> None:
    ver = d.get("format_version")
    if not isinstance(ver, int) or isinstance(ver, bool) or ver > newest or ver < 1:
        raise SolutionFileError(
            f"{source} has {kind}format version {ver!r}; this ocpkit reads versions 1..{newest} "
            "(upgrade ocpkit to read newer files)")


def check_checksum(d: dict, source: str) -> None:
    """The file's checksum against its content (files of format version 1 have none)."""
    given = d.get(CHECKSUM_KEY)
    if given is None:
        if d.get("format_version", 1) >= 2:
            raise SolutionFileError(f"{source} has no checksum (format version {d['format_version']} "
                                    "writes one): it was not written by ocpkit or was edited")
        return
    if given != content_checksum(d):
        raise SolutionFileError(
            f"{source} does not match its checksum: its content was edited or damaged after it was "
            "written (re-run the solve, or restore the file)")


def _phase_from_dict(d: dict, source: str) -> Solution:
    try:
        kw = {k: decode(d[k]) for k in FILE_ARRAYS + FILE_SCALARS}
        kw.update({k: decode(d[k]) for k in FILE_ALGEBRAIC if k in d})
        segs = [Segment(**decode(s)) for s in d["segments"]]
        sol = Solution(segments=segs, stats=decode(d["stats"]), extras=decode(d.get("extras", {})),
                       input_values=decode(d.get("input_values", {})), **kw)
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise SolutionFileError(f"{source} is missing or has a malformed field: {exc}") from exc
    check_phase(sol, source)
    return sol


def _mission_from_dict(d: dict, source: str) -> MultiPhaseSolution:
    try:
        kw = {k: decode(d[k]) for k in MISSION_FIELDS}
        if not isinstance(d["phases"], dict) or not d["phases"]:
            raise ValueError("'phases' is not a non-empty mapping of phase name -> solution")
        phases = {}
        for n, p in d["phases"].items():          # the mission's checksum covers its phases
            check_phase_format(p, f"{source} (phase {n!r})")
            phases[n] = _phase_from_dict(p, f"{source} (phase {n!r})")
        kw["parameter_values"] = np.asarray(kw["parameter_values"], float)
        sol = MultiPhaseSolution(phases=phases, **kw)
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise SolutionFileError(f"{source} is missing or has a malformed field: {exc}") from exc
    check_common(sol, source)
    if sol.parameter_values.shape != (len(sol.parameter_names),):
        bad(source, "parameter_values", f"{sol.parameter_values.size} values for "
                                        f"{len(sol.parameter_names)} parameter names")
    return sol


def bad(source: str, field: str, why: str):
    raise SolutionFileError(f"{source}: field {field!r} {why}; the file is damaged or was not written by ocpkit")


def check_common(sol, source: str) -> None:
    """The fields every solution has: texts, a known status, the sense, the objective, the records."""
    for field in ("problem_name", "transcription", "solver", "status", "message", "log"):
        if not isinstance(getattr(sol, field), str):
            bad(source, field, f"is {type(getattr(sol, field)).__name__}, not text")
    if sol.status not in STATUSES:
        bad(source, "status", f"is {sol.status!r}, not one of {', '.join(STATUSES)}")
    if sol.sense not in ("min", "max"):
        bad(source, "sense", f"is {sol.sense!r}, not 'min' or 'max'")
    if isinstance(sol.objective_min, bool) or not isinstance(sol.objective_min, (int, float)):
        bad(source, "objective_min", f"is {type(sol.objective_min).__name__}, not a number")
    if sol.status in SUCCESS_STATUSES and not math.isfinite(sol.objective_min):
        bad(source, "objective_min", f"is {sol.objective_min} for a solve with status {sol.status!r}")
    for field in ("stats", "extras"):
        if not isinstance(getattr(sol, field), dict):
            bad(source, field, f"is {type(getattr(sol, field)).__name__}, not a mapping")
    if sol.verification is not None and not isinstance(sol.verification, dict):
        bad(source, "verification", "is neither null nor a mapping")
    if not isinstance(sol.transforms, list):
        bad(source, "transforms", "is not a list")


def names(source: str, field: str, value: Any) -> int:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        bad(source, field, "is not a list of names")
    return len(value)


def array(source: str, field: str, value: Any, shape: tuple, finite: bool) -> np.ndarray:
    """``value`` as a float array of ``shape`` (None: any length), finite when asked."""
    try:
        a = np.asarray(value, float)
    except (TypeError, ValueError):
        bad(source, field, "is not an array of numbers")
    if a.ndim != len(shape) or any(n is not None and n != m for n, m in zip(shape, a.shape)):
        want = " x ".join("n" if n is None else str(n) for n in shape) or "a number"
        bad(source, field, f"has shape {a.shape}, not {want}")
    if finite and not np.all(np.isfinite(a)):
        bad(source, field, "holds NaN or infinite values")
    return a


def check_phase(sol: Solution, source: str) -> None:
    """Types, shapes, finite times, increasing node times of one phase's solution."""
    check_common(sol, source)
    nx, nu = names(source, "state_names", sol.state_names), names(source, "control_names", sol.control_names)
    npar = names(source, "parameter_names", sol.parameter_names)
    solved = sol.status in SUCCESS_STATUSES
    for field in ("t0", "tf"):
        v = getattr(sol, field)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            bad(source, field, f"is {v!r}, not a finite number")
    if not sol.tf > sol.t0:
        bad(source, "tf", f"({sol.tf:g}) is not after t0 ({sol.t0:g})")
    t = array(source, "t", sol.t, (None,), True)
    span = 1e-9 * max(1.0, abs(sol.t0), abs(sol.tf))
    if t.size < 2 or np.any(np.diff(t) < 0) or t[0] < sol.t0 - span or t[-1] > sol.tf + span:
        bad(source, "t", f"is not an increasing grid of at least two times in [t0, tf] = [{sol.t0:g}, {sol.tf:g}]")
    array(source, "state_values", sol.state_values, (t.size, nx), solved)
    index = np.asarray(sol.colloc_index)
    if index.ndim != 1 or index.dtype.kind not in "iu" or np.any(index < 0) or np.any(index >= t.size):
        bad(source, "colloc_index", f"is not a list of node indices in 0..{t.size - 1}")
    array(source, "control_values_colloc", sol.control_values_colloc, (index.size, nu), solved)
    array(source, "parameter_values", sol.parameter_values, (npar,), solved)
    for field, n in (("x_lo", nx), ("x_up", nx), ("u_lo", nu), ("u_up", nu)):
        array(source, field, getattr(sol, field), (n,), False)
    if sol.costate_values is not None:
        array(source, "costate_values", sol.costate_values, (t.size, nx), False)
    if not sol.segments:
        bad(source, "segments", "is empty")
    for k, seg in enumerate(sol.segments):
        label = f"segments[{k}]"
        if not (math.isfinite(seg.t_start) and math.isfinite(seg.t_end) and seg.t_end >= seg.t_start):
            bad(source, label, f"spans [{seg.t_start}, {seg.t_end}], not an interval of finite times")
        ns, nc = np.asarray(seg.state_times).size, np.asarray(seg.control_times).size
        array(source, f"{label}.state_values", seg.state_values, (ns, nx), solved)
        array(source, f"{label}.control_values", seg.control_values, (nc, nu), solved)


def check_against_model(sol, model, source: str) -> None:
    """The problem's names (problem, states, controls, parameters; phases of a mission) against the file's."""
    if sol.problem_name != model.name:
        raise SolutionFileError(f"{source} is a solution of problem {sol.problem_name!r}, but the problem "
                                f"given is {model.name!r}; pass the problem the file was solved for")
    if isinstance(sol, MultiPhaseSolution):
        if list(sol.phases) != list(model.phase_names):
            raise SolutionFileError(f"{source} has the phases {', '.join(sol.phases)}, the problem given "
                                    f"{', '.join(model.phase_names)}")
        for name, phase in sol.phases.items():
            check_phase_names(phase, model.models[name], f"{source} (phase {name!r})")
        return
    check_phase_names(sol, model, source)


def check_phase_names(sol: Solution, model, source: str) -> None:
    for kind, mine, theirs in (("states", sol.state_names, model.state_names),
                               ("controls", sol.control_names, model.control_names),
                               ("parameters", sol.parameter_names, model.parameter_names)):
        if list(mine) != list(theirs):
            raise SolutionFileError(
                f"{source} has the {kind} {', '.join(mine) or '(none)'} ({len(mine)}), the problem given "
                f"{', '.join(theirs) or '(none)'} ({len(theirs)}); pass the problem the file was solved for")


def save_solution(sol, path) -> None:
    """Write ``sol`` to ``path`` atomically, with the checksum of its content."""
    write_text_atomic(path, json.dumps(with_checksum(sol.to_dict()), allow_nan=True))


def load_solution(path, problem=None):
    """Read a solution written by :meth:`Solution.save`, checked (see the module docstring).

    Parameters
    ----------
    path : str or Path
    problem : OptimalControlProblem or MultiPhaseProblem, optional
        When given, its names (problem, states, controls, parameters; phases) must be the file's,
        and the solution is linked to it: :meth:`Solution.verify` then recomputes every figure with
        this problem (the figures stored in the file stay in ``stored_verification``), and
        :meth:`Solution.hamiltonian` works.  A multi-phase file gives an
        :class:`ocp.MultiPhaseSolution`.

    Raises
    ------
    SolutionFileError
        On a missing, truncated, corrupt, edited (checksum), malformed or newer-version file, or
        a problem that is not the file's.
    """
    source = repr(str(path))
    sol = solution_from_dict(read_json(path, "solution file"), source=source)
    for part in [sol, *getattr(sol, "phases", {}).values()]:
        part.stored_verification, part.verification = part.verification, None
    if problem is not None:
        from .model import compile_problem
        from .multiphase import MultiPhaseProblem, compile_mission

        if isinstance(sol, MultiPhaseSolution) != isinstance(problem, MultiPhaseProblem):
            kind = "a multi-phase" if isinstance(sol, MultiPhaseSolution) else "a single-phase"
            raise SolutionFileError(
                f"{source} holds {kind} solution, but the problem given is "
                f"{'not ' if isinstance(sol, MultiPhaseSolution) else ''}a multi-phase problem")
        model = compile_mission(problem) if isinstance(problem, MultiPhaseProblem) else compile_problem(problem)
        check_against_model(sol, model, source)
        sol.attach(model)
    return sol
