"""Lossless, versioned, atomic persistence of solutions (JSON).

Floats are written with Python's shortest round-trip representation, so every
array and number reads back bit-identical; NaN and infinities are written as
the JSON extensions ``NaN``/``Infinity``.  A file is written to a temporary
file in the same folder and renamed into place, so a crash never leaves a
half-written file.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from .errors import SolutionFileError

FORMAT = "ocpkit-solution"
FORMAT_VERSION = 1
#: a multi-phase solution: the mission's fields and one single-phase record per phase
MISSION_FORMAT = "ocpkit-multiphase-solution"
MISSION_FORMAT_VERSION = 1

_ARRAYS = ("t", "state_values", "control_values_colloc", "colloc_index", "parameter_values",
           "x_lo", "x_up", "u_lo", "u_up", "costate_values")
_SCALARS = ("problem_name", "transcription", "solver", "status", "message", "objective_min",
            "sense", "state_names", "control_names", "parameter_names", "t0", "tf", "log",
            "verification", "transforms")


def _encode(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return {"__array__": obj.tolist(), "dtype": str(obj.dtype), "shape": list(obj.shape)}
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, dict):
        return {str(k): _encode(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_encode(v) for v in obj]
    return obj


def _decode(obj: Any) -> Any:
    if isinstance(obj, dict):
        if "__array__" in obj:
            a = np.asarray(obj["__array__"], dtype=obj.get("dtype", "float64"))
            return a.reshape(obj["shape"])
        return {k: _decode(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_decode(v) for v in obj]
    return obj


_MISSION_FIELDS = ("problem_name", "transcription", "solver", "status", "message", "objective_min",
                   "sense", "parameter_names", "parameter_values", "links", "stats", "log", "extras",
                   "verification", "transforms")


def solution_to_dict(sol) -> dict:
    """A JSON-ready dictionary of every field of a solution (single- or multi-phase)."""
    from .multiphase.solution import MultiPhaseSolution

    if isinstance(sol, MultiPhaseSolution):
        d = {"format": MISSION_FORMAT, "format_version": MISSION_FORMAT_VERSION}
        for k in _MISSION_FIELDS:
            d[k] = _encode(getattr(sol, k))
        d["phases"] = {n: solution_to_dict(s) for n, s in sol.phases.items()}
        return d
    d = {"format": FORMAT, "format_version": FORMAT_VERSION}
    for k in _ARRAYS + _SCALARS:
        d[k] = _encode(getattr(sol, k))
    d["segments"] = [_encode(s.__dict__) for s in sol.segments]
    d["stats"] = _encode(sol.stats)
    d["extras"] = _encode(sol.extras)
    return d


def solution_from_dict(d: dict, source: str = "<dict>"):
    """Rebuild a solution from :func:`solution_to_dict` output."""
    from .solution import Segment, Solution

    if isinstance(d, dict) and d.get("format") == MISSION_FORMAT:
        return _mission_from_dict(d, source)
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        raise SolutionFileError(f"{source} is not an ocpkit solution file (no 'format': {FORMAT!r})")
    ver = d.get("format_version")
    if not isinstance(ver, int) or ver > FORMAT_VERSION or ver < 1:
        raise SolutionFileError(
            f"{source} has format version {ver!r}; this ocpkit reads versions 1..{FORMAT_VERSION} "
            "(upgrade ocpkit to read newer files)"
        )
    try:
        kw = {k: _decode(d[k]) for k in _ARRAYS + _SCALARS}
        segs = [Segment(**_decode(s)) for s in d["segments"]]
        sol = Solution(segments=segs, stats=_decode(d["stats"]), extras=_decode(d.get("extras", {})), **kw)
    except (KeyError, TypeError, ValueError) as exc:
        raise SolutionFileError(f"{source} is missing or has a malformed field: {exc}") from exc
    return sol


def _mission_from_dict(d: dict, source: str):
    from .multiphase.solution import MultiPhaseSolution

    ver = d.get("format_version")
    if not isinstance(ver, int) or ver > MISSION_FORMAT_VERSION or ver < 1:
        raise SolutionFileError(
            f"{source} has multi-phase format version {ver!r}; this ocpkit reads versions "
            f"1..{MISSION_FORMAT_VERSION} (upgrade ocpkit to read newer files)")
    try:
        kw = {k: _decode(d[k]) for k in _MISSION_FIELDS}
        phases = {n: solution_from_dict(p, f"{source} (phase {n!r})") for n, p in d["phases"].items()}
        kw["parameter_values"] = np.asarray(kw["parameter_values"], float)
        return MultiPhaseSolution(phases=phases, **kw)
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise SolutionFileError(f"{source} is missing or has a malformed field: {exc}") from exc


def save_solution(sol, path) -> None:
    """Write ``sol`` to ``path`` atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(solution_to_dict(sol), allow_nan=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=str(path.parent))
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def load_solution(path, problem=None):
    """Read a solution written by :meth:`Solution.save`.

    Parameters
    ----------
    path : str or Path
    problem : OptimalControlProblem or MultiPhaseProblem, optional
        When given, the solution is linked to it so :meth:`Solution.verify`
        and :meth:`Solution.hamiltonian` work.  A multi-phase file gives an
        :class:`ocp.MultiPhaseSolution`.

    Raises
    ------
    SolutionFileError
        On a missing, truncated, corrupt or newer-version file.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SolutionFileError(f"no solution file at {str(path)!r}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SolutionFileError(f"cannot read {str(path)!r}: {exc}") from exc
    try:
        d = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SolutionFileError(
            f"{str(path)!r} is truncated or corrupt (invalid JSON at line {exc.lineno}, "
            f"column {exc.colno}); re-run the solve to regenerate it"
        ) from exc
    sol = solution_from_dict(d, source=repr(str(path)))
    if problem is not None:
        from .model import compile_problem
        from .multiphase import MultiPhaseProblem, MultiPhaseSolution, compile_mission

        if isinstance(sol, MultiPhaseSolution) != isinstance(problem, MultiPhaseProblem):
            kind = "a multi-phase" if isinstance(sol, MultiPhaseSolution) else "a single-phase"
            raise SolutionFileError(
                f"{str(path)!r} holds {kind} solution, but the problem given is "
                f"{'not ' if isinstance(sol, MultiPhaseSolution) else ''}a multi-phase problem")
        sol.attach(compile_mission(problem) if isinstance(problem, MultiPhaseProblem) else compile_problem(problem))
    return sol
