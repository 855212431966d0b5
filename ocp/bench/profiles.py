"""Dolan-More performance profiles of the methods a bench run compared.

A *method* is a (transcription, solver) pair.  An *instance* is one cell of the run's grid in
which at least two methods ran: the same problem and settings, nodes, intervals and mesh (the
default-method cases form cells of their own).  For a measure (wall time, iterations) the
performance ratio of method s on instance p is

    r_{p,s} = m_{p,s} / min_s m_{p,s},

infinite when the case did not succeed, when it missed the problem's accuracy tier (a problem
with a reference optimum; without one, success counts), or when the method did not run on the
cell (an incompatible combination).  The profile of method s is the fraction of instances it
solves within a factor tau of the best method,

    rho_s(tau) = |{p : r_{p,s} <= tau}| / |P|,

so rho_s(1) is the share of instances on which s is the best and rho_s(tau) for large tau the
share it solves at all (Dolan and More, Math. Programming 91, 2002; the form of the COPS
reports).  Times are compared only within one run.
"""

from __future__ import annotations

import json
import math
from typing import Any, Sequence

#: measure name -> the result field it reads
MEASURES = {"time": "wall_time_s", "iterations": "iterations"}

#: the factors tabulated in the report
TAUS = (1.0, 2.0, 4.0, 10.0, math.inf)


def method_of(case: dict) -> str:
    """The method label of a case: ``transcription/solver``."""
    return f"{case['transcription']}/{case['solver']}"


def instance_of(case: dict) -> str:
    """The grid cell of a case (problem, settings, nodes, intervals, mesh, default method)."""
    return json.dumps([case["problem"], case.get("params") or {}, case.get("nodes"), case.get("intervals"),
                       case.get("mesh"), bool(case.get("default_method"))], sort_keys=True, default=str)


def solved(case: dict) -> bool:
    """Whether a case counts as solved: it succeeded and did not miss its accuracy tier."""
    return bool(case.get("success")) and case.get("within_tolerance") is not False


def performance_ratios(cases: Sequence[dict], measure: str) -> dict[str, Any]:
    """The ratios r_{p,s} of one measure (``"time"`` or ``"iterations"``).

    Returns ``{"methods": [...], "instances": [...], "ratios": {method: [r per instance]}}``; the
    instances are the cells where at least two methods ran.
    """
    field = MEASURES[measure]
    methods = list(dict.fromkeys(method_of(c) for c in cases))
    cells: dict[str, dict[str, dict]] = {}
    for c in cases:
        cells.setdefault(instance_of(c), {})[method_of(c)] = c
    instances = [k for k, row in cells.items() if len(row) >= 2]
    ratios: dict[str, list[float]] = {m: [] for m in methods}
    for key in instances:
        row = cells[key]
        value = {m: _measure(row[m], field) for m in methods if m in row and solved(row[m])}
        value = {m: v for m, v in value.items() if v is not None}
        best = min(value.values(), default=None)
        for m in methods:
            ratios[m].append(value[m] / best if m in value and best else math.inf)
    return {"methods": methods, "instances": instances, "ratios": ratios}


def _measure(case: dict, field: str) -> float | None:
    v = case.get(field)
    if v is None:
        return None
    v = float(v)
    if not math.isfinite(v):
        return None
    return max(v, 1.0) if field == "iterations" else max(v, 1e-9)   # 0 iterations: the guess was optimal


def rho(ratios: Sequence[float], tau: float) -> float:
    """rho(tau): the fraction of the ratios at most ``tau`` (a failure, r = inf, never counts)."""
    return sum(math.isfinite(r) and r <= tau for r in ratios) / len(ratios) if ratios else 0.0


def profile_table(cases: Sequence[dict]) -> list[str]:
    """Markdown: per measure and method, rho at the factors :data:`TAUS` (empty without a comparison)."""
    lines: list[str] = []
    for measure in MEASURES:
        pr = performance_ratios(cases, measure)
        if len(pr["methods"]) < 2 or not pr["instances"]:
            continue
        head = ["method"] + [("rho(inf): solved" if math.isinf(t) else f"rho({t:g})") for t in TAUS]
        lines += [f"{measure} ({len(pr['instances'])} instances):", "",
                  "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for m in sorted(pr["methods"], key=lambda m: (-rho(pr["ratios"][m], 1.0), m)):
            lines.append("| " + " | ".join([m] + [f"{rho(pr['ratios'][m], t):.2f}" for t in TAUS]) + " |")
        lines.append("")
    return lines


def draw_profiles(cases: Sequence[dict], path: str) -> str | None:
    """The profiles for time and iterations side by side as a PNG at ``path``; None when the
    run compared fewer than two methods."""
    panels = [(m, performance_ratios(cases, m)) for m in MEASURES]
    panels = [(m, pr) for m, pr in panels if len(pr["methods"]) >= 2 and pr["instances"]]
    if not panels:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=(6.0 * len(panels), 4.2), squeeze=False)
    for ax, (measure, pr) in zip(axes.flat, panels):
        finite = [r for rs in pr["ratios"].values() for r in rs if math.isfinite(r)]
        top = max(2.0, 1.1 * max(finite, default=2.0))
        for m in sorted(pr["methods"]):
            rs = sorted(pr["ratios"][m])
            xs = [1.0] + [min(r, top) for r in rs if math.isfinite(r)] + [top]
            ys = [rho(rs, 1.0)] + [rho(rs, r) for r in rs if math.isfinite(r)] + [rho(rs, top)]
            ax.step(xs, ys, where="post", label=m)
        ax.set_xscale("log", base=2)
        ax.set_xlim(1.0, top)
        ax.set_ylim(0.0, 1.02)
        ax.set_xlabel(f"tau: within a factor of the best {measure}")
        ax.set_ylabel("fraction of instances solved")
        ax.set_title(f"performance profile: {measure} ({len(pr['instances'])} instances)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    from ..files import atomic_path

    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path
