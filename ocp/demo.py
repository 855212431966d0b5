"""``make demo`` / ``ocp demo``: the seed paper's quadrotor as the paper solves it, then refined.

1. **The paper's case**: condition I, one Legendre-Gauss interval of 30 nodes,
   IPOPT (Hu, Liu & Yang's method).
2. **The same problem refined**: ph mesh refinement to ``mesh_tolerance`` 1e-6
   (dynamics *and* constraints between the nodes) from GPOPS-II's default 10 x 4
   mesh, with the small control regularisation that docs/mesh-refinement.md
   explains (the minimum time leaves the rotor speeds undetermined on the
   speed-bound arc; without it the controls chatter and no mesh converges).  The
   weight 1e-2 converges in 10 mesh iterations; it moves the final time by 3.5e-3 s
   against the converged optimum of the unregularised problem (docs/quadrotor.md);
   1e-4 moves it less but had not converged after 41 mesh iterations and 1500 s (measured).

Both are verified (:func:`ocp.verify.verify_solution`: ODE propagation of the
control interpolant, path constraints and bounds on a dense grid between the
nodes) and printed side by side; the figures of each go to ``OUT/paper/`` and
``OUT/refined/``, the summaries to ``OUT/demo.json``.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

from .files import write_json_atomic

#: the paper's method
PAPER = {"transcription": "lg", "nodes": 30, "solver": "ipopt"}
#: the refined solve (docs/mesh-refinement.md: the regularisation that converges on the quadrotor)
REFINED = {"transcription": "lg", "solver": "ipopt", "mesh_tolerance": 1e-6,
           "max_mesh_iterations": 30, "mesh_options": {"regularization": 1e-2}}
#: the CLI's threshold for the "large propagation error" note
PROPAGATION_NOTE = 1e-3


def _fmt(v, spec=".4g") -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return "inf" if math.isinf(v) else format(v, spec)
    return str(v)


def _violation_text(v: dict, kind: str, sol) -> str:
    val = v[f"max_{kind}_violation"]
    if not val:
        return "0" if kind == "bound" or sol.model.n_path else "0 (no path constraints)"
    text = f"{val:.3g}: {v[f'max_{kind}_violation_label']} at t = {v[f'max_{kind}_violation_time']:.4g} s"
    if kind == "bound":
        name = v["max_bound_violation_label"].split()[0]
        row = v["bound_violations"][name]
        m = sol.model
        if name in m.state_names:
            i = m.state_names.index(name)
            lo, up = m.x_lo[i], m.x_up[i]
        else:
            i = m.control_names.index(name)
            lo, up = m.u_lo[i], m.u_up[i]
        bound = lo if row["side"] == "lower" else up
        if math.isfinite(bound) and abs(bound) > 1:
            text += f" ({val / abs(bound):.1g} of the bound)"
    return text


def notes(sol) -> list[str]:
    """What the CLI would say about a solution (propagation error, failed solve)."""
    out = []
    if not sol.success:
        out.append(f"the solve did not succeed: status {sol.status}")
    v = sol.verification or {}
    pe = v.get("propagation_error", math.inf)
    if math.isfinite(pe) and pe > PROPAGATION_NOTE:
        out.append(f"large propagation error {pe:.3g}: the control interpolant does not reproduce the "
                   "trajectory (refine the mesh)")
    if sol.verification:
        from .verify import violation_notes

        out.extend(violation_notes(sol.verification, sol.model))
    if sol.stats.get("mesh_converged") is False:
        out.append(f"mesh refinement not converged: {sol.stats.get('mesh_stop_reason')}")
    return out


def _solve(label: str, live, **kwargs):
    from .solve import solve
    from .verify import verify_counted

    if live is not None:
        live.phase(f"solving: {label}")
    sol = solve("quadrotor", progress=live if live is not None and live.enabled else None, verify=False, **kwargs)
    if live is not None:
        live.phase(f"verifying: {label}")
    verify_counted(sol)
    return sol


def run(out: str | Path = "out", live=None, console=None, plugin_warnings: list[str] | None = None) -> dict[str, Any]:
    """Solve, verify, plot and print both cases (see the module docstring); returns both solutions.

    ``plugin_warnings`` is the CLI's list of plugins that failed to load (filled while the
    solves run); when it is not empty the table says so in a note, like ``ocp solve``.
    """
    from rich.console import Console
    from rich.table import Table

    out = Path(out)
    t0 = time.perf_counter()
    paper = _solve("the paper's case (LG, 30 nodes)", live, **PAPER)
    refined = _solve("the same problem refined", live, **REFINED)
    if live is not None:
        live.phase("writing figures")
    files = {"paper": paper.plot(out / "paper").paths, "refined": refined.plot(out / "refined").paths}
    if live is not None:
        live.close()

    reg = REFINED["mesh_options"]["regularization"]
    heads = ("", "the paper's case", "refined")
    rows = [
        ("method", "LG, 1 interval x 30 nodes, IPOPT",
         f"LG, ph refinement to {REFINED['mesh_tolerance']:g}, regularisation {reg:g}"),
        ("mesh", "30 nodes",
         f"{len(refined.segments)} intervals, {int(sum(len(s.control_times) for s in refined.segments))} nodes "
         f"({refined.stats.get('mesh_iterations')} mesh iterations)"),
        ("status", paper.status, refined.status
         + ("" if refined.stats.get("mesh_converged") else " (mesh NOT converged)")),
        ("final time tf \\[s]", f"{paper.tf:.6f}", f"{refined.tf:.6f}"),
        ("propagation error", _fmt(paper.verification["propagation_error"], ".3g"),
         _fmt(refined.verification["propagation_error"], ".3g")),
        ("bounds between the nodes", _violation_text(paper.verification, "bound", paper),
         _violation_text(refined.verification, "bound", refined)),
        ("path constraints between the nodes", _violation_text(paper.verification, "path", paper),
         _violation_text(refined.verification, "path", refined)),
        ("wall time \\[s] (verification)", f"{paper.stats['wall_time_s']:.2f} ({paper.stats['verify_time_s']:.2f})",
         f"{refined.stats['wall_time_s']:.2f} ({refined.stats['verify_time_s']:.2f})"),
    ]
    table = Table(title="ocpkit demo: the seed paper's quadrotor, condition I (target (2, 100, 100) m)")
    for h in heads:
        table.add_column(h, overflow="fold")
    for r in rows:
        table.add_row(*r)
    for label, sol in (("paper", paper), ("refined", refined)):
        for n in notes(sol):
            table.add_row("note", n if label == "paper" else "", "" if label == "paper" else n)
    if plugin_warnings:
        table.add_row("note", f"{len(plugin_warnings)} plugin(s) failed to load or were refused; "
                      "see `ocp list`", "")
    console = console or Console(width=140)
    console.print(table)
    summary = {"paper": _summary(paper), "refined": _summary(refined),
               "figures": files, "total_time_s": time.perf_counter() - t0}
    write_json_atomic(out / "demo.json", summary, indent=2, default=str)
    console.print(f"figures written to {out / 'paper'}/ and {out / 'refined'}/, summaries to {out / 'demo.json'}")
    return {"paper": paper, "refined": refined}


def _summary(sol) -> dict[str, Any]:
    from .console import JSON_KEYS

    s = sol.summary()
    d = {k: s.get(k) for k in JSON_KEYS}
    v = sol.verification or {}
    for k in ("max_bound_violation_label", "max_bound_violation_time", "max_path_violation_label",
              "max_path_violation_time", "max_bound_violation_nodes", "max_node_violation"):
        d[k] = v.get(k)
    if sol.mesh_history is not None:
        d["mesh_iterations"] = sol.stats.get("mesh_iterations")
        d["mesh_converged"] = sol.stats.get("mesh_converged")
        d["intervals"] = len(sol.segments)
    d["notes"] = notes(sol)
    return d
