"""``ocp bench``: problems x transcriptions x solvers x meshes, one subprocess per case.

Python use::

    from ocp.bench import Selection, run_bench
    res = run_bench(Selection(problems=["quadrotor"], nodes=[10, 20]), out="bench-out", jobs=2)
    res["cases"][0]["objective_error"]

Modules: :mod:`~ocp.bench.cases` (selection, profiles, product),
:mod:`~ocp.bench.worker` (one case in one process), :mod:`~ocp.bench.runner`
(sequential / ``jobs`` / Dask execution with time limits),
:mod:`~ocp.bench.report` (JSON, CSV, markdown, figures),
:mod:`~ocp.bench.compare` (``--compare``), :mod:`~ocp.bench.command` (the CLI).
"""

from __future__ import annotations

import time
from typing import Any

from .cases import PROFILES, Profile, Selection, build_cases, case_id, case_key, selection_from_profile
from .compare import Finding, compare
from .runner import run_case, run_cases


def run_bench(selection: Selection, out: str | None = "bench-out", timeout: float = 120.0,
              jobs: int = 1, scheduler: Any = None, progress: bool = False,
              figures: bool = True, options: dict | None = None, resume: bool = False,
              force: bool = False) -> dict:
    """Build the cases of ``selection``, run them, and write the outputs into ``out``.

    ``out`` is locked for the run and each finished case is appended to its journal as it ends
    (:mod:`ocp.bench.journal`): an interrupted run keeps its finished cases, ``resume=True`` runs
    only those the journal lacks; a folder that holds a finished run (or an unfinished one) is
    refused unless ``force=True`` (start over) or ``resume=True``.

    Returns a dict with ``meta``, ``cases`` (results), ``skipped``, ``notes``,
    ``files`` (name -> path; empty when ``out`` is None) and ``resumed`` (how many results came
    from the journal).
    """
    from .journal import BenchFolder, in_case_order, pending

    t0 = time.time()
    cases, skipped, notes = build_cases(selection)
    folder = BenchFolder(out).open(resume=resume, force=force) if out is not None else None
    try:
        done = folder.done if folder is not None else {}
        new = run_cases(pending(cases, done), timeout=timeout, jobs=jobs, scheduler=scheduler, progress=progress,
                        on_result=folder.record if folder is not None else None,
                        tmp_root=str(folder.tmp) if folder is not None else None)
        results = in_case_order(cases, done, new)
        return _finished(selection, results, skipped, notes, folder, t0, timeout, jobs, scheduler, figures,
                         options, len(results) - len(new))
    finally:
        if folder is not None:
            folder.close()


def _finished(selection: Selection, results: list, skipped: list, notes: list, folder, t0: float, timeout: float,
              jobs: int, scheduler: Any, figures: bool, options: dict | None, resumed: int) -> dict:
    """The run's record, and its outputs written into the folder (``results.json`` last)."""
    from .report import make_meta, write_all

    opts = {"problems": _labels(selection.problems), "transcriptions": _labels(selection.transcriptions),
            "solvers": _labels(selection.solvers), "nodes": list(selection.nodes),
            "intervals": list(selection.intervals), "params": selection.params,
            "solver_options": selection.options, "timeout_s": timeout, "jobs": jobs,
            "scheduler": _scheduler_label(scheduler),
            **(options or {})}
    meta = make_meta(opts, t0, time.time())
    meta["notes"] = notes
    if resumed:
        meta["resumed_cases"] = resumed
    files = write_all(folder.path, meta, results, skipped, figures=figures) if folder is not None else {}
    return {"meta": meta, "cases": results, "skipped": skipped, "notes": notes, "files": files,
            "resumed": resumed}


def _labels(items):
    """Names as given; a class given directly as its ``module:qualname`` (JSON-able)."""
    if items is None:
        return None
    return [i if isinstance(i, str) else f"{getattr(i, '__module__', '?')}:{getattr(i, '__qualname__', i)}"
            for i in items]


def _scheduler_label(scheduler: Any) -> str | None:
    if scheduler is None:
        return None
    if isinstance(scheduler, str):
        return scheduler
    addr = getattr(getattr(scheduler, "scheduler", None), "address", None)
    return f"dask client {addr}" if addr else type(scheduler).__name__


__all__ = ["PROFILES", "Profile", "Selection", "build_cases", "case_id", "case_key",
           "selection_from_profile", "Finding", "compare", "run_case", "run_cases", "run_bench"]
