"""Run one benchmark case in this process: ``python -m ocp.bench.worker CASE.json RESULT.json``.

The runner starts one such process per case (so a hang or a crash costs one
case).  The result is written to ``RESULT.json`` atomically; a worker that
dies before writing it is recorded by the runner as ``"crashed"``, one that
overruns its time limit as ``"timeout"``.  A Python exception raised by the
solve (a bad problem, a solver that cannot run) is caught here and recorded
as status ``"error"`` with its message.  Solver output (IPOPT prints from C)
goes to this process's stdout, which the runner captures into a log.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
import traceback
from typing import Any

#: Result fields of every case (the CSV columns, in order, after the case fields).
RESULT_FIELDS = (
    "status", "success", "objective", "published_optimum", "objective_error", "within_tolerance",
    "tolerance", "final_time", "published_final_time", "final_time_error", "terminal_error",
    "max_path_violation", "propagation_error", "iterations", "wall_time_s", "solve_time_s",
    "build_time_s", "n_variables", "n_constraints", "sense", "message", "reference_kind", "reference_source",
)


def _import(target: str) -> Any:
    from ..registry import import_object

    return import_object(target)


def _resolve(kind: str, case: dict) -> Any:
    """The class of a case entry: by its import target, else by registry name."""
    from .. import registry

    target = (case.get("targets") or {}).get(kind[:-1])
    if target:
        try:
            return _import(target)
        except Exception as exc:  # noqa: BLE001 - fall back to the registry name
            name = case[kind[:-1]]
            if ":" in name or name not in registry.entries(kind):
                from ..errors import PluginError

                raise PluginError(
                    f"the benchmark worker cannot import {kind[:-1]} {target!r} "
                    f"({type(exc).__name__}: {exc}); a class must be importable by a fresh Python "
                    "process: define it in a module on the Python path (not in the running script) "
                    "and name it as module:Class") from exc
    return registry.get(kind, case[kind[:-1]])


def _num(v: Any) -> float | None:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def relative_error(value: float | None, reference: float | None) -> float | None:
    """|value - reference| / |reference| (absolute error when the reference is 0)."""
    if value is None or reference is None:
        return None
    d = abs(value - reference)
    return d / abs(reference) if reference != 0 else d


def run(case: dict) -> dict:
    """Solve one case in-process and return its result dict (never raises)."""
    t0 = time.perf_counter()
    out: dict[str, Any] = {"status": "error", "success": False, "message": ""}
    try:
        import ocp
        from ..problem import reference_of
        from ..solve import resolve_problem

        pcls = _resolve("problems", case)
        tcls = _resolve("transcriptions", case)
        scls = _resolve("solvers", case)
        problem = resolve_problem(pcls, **(case.get("params") or {}))
        out["sense"] = getattr(problem, "sense", "min")
        out["tolerance"] = _num(getattr(problem, "tolerance", None))
        reference = reference_of(problem)
        ref = None if reference is None else _num(reference.value)
        out["reference_kind"] = None if reference is None else reference.kind
        out["reference_source"] = None if reference is None else reference.source
        ref_tf = _num(getattr(problem, "published_final_time", None))
        out["published_optimum"] = ref
        out["published_final_time"] = ref_tf
        dm = getattr(problem, "default_method", None)
        opts = dict(case.get("options") or {})
        if case.get("default_method") and dm is not None and dm.transcription == case["transcription"]:
            # exactly what `ocp solve NAME` does: the recommended transcription, mesh and options
            sol = ocp.solve(problem, solver=scls, options=opts)
        elif case.get("default_method") and dm is not None:
            sol = ocp.solve(problem, transcription=tcls, nodes=dm.nodes, intervals=dm.intervals,
                            mesh=getattr(dm, "mesh", None), solver=scls, options=opts)
        else:
            mesh = case.get("mesh")
            sol = ocp.solve(problem, transcription=tcls, nodes=case.get("nodes"),
                            intervals=None if mesh else case.get("intervals"), mesh=mesh,
                            solver=scls, options=opts)
        s = sol.summary()
        for k in ("status", "success", "objective", "final_time", "terminal_error",
                  "max_path_violation", "propagation_error", "iterations", "wall_time_s",
                  "solve_time_s", "n_variables", "n_constraints"):
            out[k] = s.get(k)
        out["build_time_s"] = _num(sol.stats.get("build_time_s"))
        out["message"] = str(sol.message or "")
        out["objective_error"] = relative_error(out["objective"], ref)
        out["final_time_error"] = relative_error(out["final_time"], ref_tf)
        tol = out["tolerance"]
        err = out["objective_error"]
        out["within_tolerance"] = (bool(out["success"]) and err is not None and tol is not None
                                   and err <= tol) if ref is not None else None
    except BaseException as exc:  # noqa: BLE001 - one case must never take the batch down
        out["status"] = "error"
        out["success"] = False
        out["message"] = f"{type(exc).__name__}: {exc}"
        out["traceback"] = traceback.format_exc(limit=8)
    out["worker_time_s"] = time.perf_counter() - t0
    return out


def _write(path: str, data: dict) -> None:
    from ..files import write_json_atomic

    write_json_atomic(path, data, default=str)


def die_with_parent() -> None:
    """On Linux, end this worker when the process that started it dies (``kill -9`` of the bench
    leaves no worker running on); elsewhere nothing."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes
        import signal

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    parent = os.environ.get("OCPKIT_BENCH_PARENT")
    if parent and parent.isdigit() and os.getppid() != int(parent):   # died before the request took effect
        os._exit(1)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    die_with_parent()
    if len(argv) != 2:
        sys.stderr.write("usage: python -m ocp.bench.worker CASE.json RESULT.json\n")
        return 2
    with open(argv[0]) as fh:
        case = json.load(fh)
    for p in reversed(case.get("sys_path") or []):
        if p not in sys.path and os.path.isdir(p):
            sys.path.insert(0, p)
    import warnings

    warnings.simplefilter("ignore")
    result = run(case)
    sys.stdout.flush()
    _write(argv[1], result)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
