"""The benchmark gate: a stored baseline of a bench run, and the check of a new run against it.

The baseline keeps, per case (matched across runs by :func:`~ocp.bench.cases.case_key`), what
does not depend on the machine's speed: the status, the objective, whether it met its accuracy
tier, the iterations, the problem's tier and sense; and the wall time only as a ratio to a
*reference solve* of the same run (:data:`REFERENCE_CASE`), so that a slower or busier machine
moves no number in it.

:func:`check` fails a new run on

* ``lost optimum``: a case that succeeded no longer does, or its objective is worse than the
  baseline's (in the minimised sense) by more than the problem's tier;
* ``accuracy miss``: a case that met its tier misses it;
* ``more iterations``: the iterations grew by more than :data:`ITERATION_MARGIN`;
* ``missing``: a case of the baseline did not run (unless the check is ``partial``).

It reports, without failing: a better objective, fewer iterations, a wall-time ratio that moved
by more than :data:`TIME_NOTE_FACTOR`, cases the baseline does not have, and a tier newly met.
Iteration counts depend on rounding, so they can differ between machines; the margin leaves
room for that, and a deliberate change regenerates the baseline (``--write-baseline``).
"""

from __future__ import annotations

import json
import math
import os
import statistics
from dataclasses import dataclass
from typing import Any, Sequence

from .cases import case_key

SCHEMA = "ocpkit-bench-baseline/1"

#: the reference solve whose wall time divides every other case's (present in the quick profile)
REFERENCE_CASE = {"problem": "brachistochrone", "transcription": "lg", "solver": "ipopt", "default_method": True}

#: iterations may grow by this factor *and* this many before the gate fails: (1.5, 10) fails
#: 20 -> 31 (x1.55, +11) but not 20 -> 29 or 4 -> 12.  Measured: changing only the rounding (two
#: BLAS threads instead of one) moved 6 of the quick profile's 74 cases, all quadrotor ones, by
#: -15 % to +11 % (100 -> 85, 70 -> 62, 53 -> 59, 83 -> 85), and no objective by more than 4.2e-7
ITERATION_MARGIN = (1.5, 10)

#: a wall-time ratio (to the reference solve) that moved by more than this factor, relative to
#: the median move of the run's ratios (one slow reference solve moves them all), is reported;
#: between a sequential run and a ``--jobs 2`` run of the quick profile the ratios moved by
#: 0.91 - 1.28
TIME_NOTE_FACTOR = 2.0

#: finding kinds that fail the gate
FAILURES = ("lost optimum", "accuracy miss", "more iterations", "missing")

#: the fields the baseline keeps per case
KEPT = ("id", "problem", "transcription", "solver", "nodes", "intervals", "default_method", "status",
        "success", "objective", "within_tolerance", "tolerance", "sense", "iterations")


@dataclass(frozen=True)
class GateFinding:
    """One difference between a new run and the baseline."""

    id: str
    kind: str
    detail: str

    @property
    def fails(self) -> bool:
        return self.kind in FAILURES

    def line(self) -> str:
        return f"{'FAIL' if self.fails else 'note'} {self.kind:16s} {self.id}: {self.detail}"


def reference_solve(cases: Sequence[dict]) -> dict | None:
    """The case of :data:`REFERENCE_CASE` in a run, if it ran and succeeded."""
    for c in cases:
        if all(c.get(k) == v for k, v in REFERENCE_CASE.items()) and c.get("success") and c.get("wall_time_s"):
            return c
    return None


def make_baseline(results: dict) -> dict:
    """The baseline of a bench run (the dict of ``results.json``)."""
    from ..errors import MethodOptionError

    cases = results["cases"]
    ref = reference_solve(cases)
    if ref is None:
        raise MethodOptionError(
            "the run has no successful reference solve ("
            + ", ".join(f"{k}={v}" for k, v in REFERENCE_CASE.items())
            + "), which the baseline's time ratios divide by; run a selection that includes it "
              "(e.g. --profile quick)")
    meta = results.get("meta") or {}
    kept = {}
    for c in cases:
        rec = {k: c.get(k) for k in KEPT}
        wall = c.get("wall_time_s")
        rec["time_ratio"] = round(wall / ref["wall_time_s"], 3) if wall else None
        kept[case_key(c)] = rec
    return {"schema": SCHEMA, "iteration_margin": list(ITERATION_MARGIN),
            "reference_case": ref["id"], "reference_wall_time_s": ref["wall_time_s"],
            "made_from": {k: meta.get(k) for k in ("started", "command", "options", "versions", "machine")},
            "cases": kept}


def write_baseline(path: str | os.PathLike, baseline: dict) -> None:
    """Write a baseline as JSON, atomically (a temporary file beside it, then renamed)."""
    from ..files import write_json_atomic

    write_json_atomic(path, baseline, indent=1, sort_keys=True, default=str)


def load_baseline(path: str | os.PathLike) -> dict:
    from ..errors import SolutionFileError
    from ..files import read_json

    data = read_json(path, "bench baseline")
    if not isinstance(data, dict) or data.get("schema") != SCHEMA:
        raise SolutionFileError(f"{str(path)!r} is not an `ocp bench` baseline (schema {SCHEMA!r}); "
                                "write one with `ocp bench --profile quick --write-baseline PATH`")
    return data


def check(baseline: dict, cases: Sequence[dict], partial: bool = False) -> list[GateFinding]:
    """The findings of a new run's ``cases`` against ``baseline``, failures first.

    ``partial``: the run covers only part of the baseline (its missing cases are not findings).
    """
    old = baseline["cases"]
    moves = _time_moves(old, cases)
    typical = statistics.median(moves.values()) if moves else 1.0
    out: list[GateFinding] = []
    seen = set()
    for c in cases:
        key = case_key(c)
        seen.add(key)
        o = old.get(key)
        if o is None:
            out.append(GateFinding(c.get("id", "?"), "new case", "not in the baseline"))
            continue
        out += _case_findings(o, c, baseline.get("iteration_margin") or ITERATION_MARGIN)
        if key in moves and max(moves[key] / typical, typical / moves[key]) > TIME_NOTE_FACTOR:
            out.append(GateFinding(c.get("id", "?"), "time ratio",
                                   f"{o['time_ratio']:.3g} -> {moves[key] * o['time_ratio']:.3g} times the reference "
                                   f"solve, x{moves[key] / typical:.2f} against the run's median move "
                                   "(not a failure: times are noisy)"))
    if not partial:
        out += [GateFinding(o["id"], "missing", "in the baseline, not run") for k, o in old.items() if k not in seen]
    out.sort(key=lambda f: (not f.fails, FAILURES.index(f.kind) if f.fails else 0, f.id))
    return out


def _time_moves(old: dict, cases: Sequence[dict]) -> dict[str, float]:
    """Per case of both runs: its new wall-time ratio to the reference solve over its old one."""
    ref = reference_solve(cases)
    if ref is None:
        return {}
    out = {}
    for c in cases:
        o = old.get(case_key(c))
        if o and o.get("time_ratio") and c.get("success") and c.get("wall_time_s"):
            out[case_key(c)] = c["wall_time_s"] / ref["wall_time_s"] / o["time_ratio"]
    return out


def _case_findings(o: dict, c: dict, margin: Sequence[float]) -> list[GateFinding]:
    cid = c.get("id", o["id"])
    if o.get("success") and not c.get("success"):
        return [GateFinding(cid, "lost optimum", f"status {o.get('status')} -> {c.get('status')}")]
    if not (o.get("success") and c.get("success")):
        return []
    found = []
    worse = _worse_by(o, c)
    tol = o.get("tolerance") or 1e-6
    if worse is not None and worse > tol:
        found.append(GateFinding(cid, "lost optimum", f"objective {o['objective']:.10g} -> {c['objective']:.10g} "
                                                     f"(worse by {worse:.1e}, tier {tol:g})"))
    elif worse is not None and -worse > tol:
        found.append(GateFinding(cid, "better optimum", f"objective {o['objective']:.10g} -> {c['objective']:.10g} "
                                                       f"(better by {-worse:.1e}); regenerate the baseline"))
    if o.get("within_tolerance") is True and c.get("within_tolerance") is False:
        found.append(GateFinding(cid, "accuracy miss", f"met its tier {tol:g}, now misses it "
                                                      f"(error {c.get('objective_error') or math.nan:.1e})"))
    elif o.get("within_tolerance") is False and c.get("within_tolerance") is True:
        found.append(GateFinding(cid, "tier met", "missed its tier in the baseline, meets it now"))
    found += _iteration_findings(cid, o.get("iterations"), c.get("iterations"), margin)
    return found


def _worse_by(o: dict, c: dict) -> float | None:
    """How much worse the new objective is than the old one, relative, in the minimised sense."""
    a, b = o.get("objective"), c.get("objective")
    if a is None or b is None:
        return None
    sign = -1.0 if (o.get("sense") or "min") == "max" else 1.0
    return sign * (b - a) / max(abs(a), 1e-12)


def _iteration_findings(cid: str, old: Any, new: Any, margin: Sequence[float]) -> list[GateFinding]:
    if not isinstance(old, int) or not isinstance(new, int):
        return []
    factor, extra = margin
    if new > old * factor and new - old > extra:
        return [GateFinding(cid, "more iterations", f"{old} -> {new} (margin x{factor:g} and +{extra:g})")]
    if old > new * factor and old - new > extra:
        return [GateFinding(cid, "fewer iterations", f"{old} -> {new}")]
    return []


def gate_failed(findings: Sequence[GateFinding]) -> bool:
    return any(f.fails for f in findings)
