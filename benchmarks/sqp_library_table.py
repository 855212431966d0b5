"""sqp against IPOPT on the 14 library problems and the quadrotor (docs/backends.md table).

Usage::

    PYTHONPATH=. python benchmarks/sqp_library_table.py [--repeat 3] [--problems a,b,...]
        [--sqp-options "bounds='barrier'"] [--json out.json]

Every problem is transcribed with its default method (as ``ocp bench --nodes default``; the
quadrotor with LG 20 and LG 30 nodes and its default guess) and the NLP is handed to
``Ipopt()`` and ``Sqp()``.  Wall time is the backend's ``solve`` (its own set-up included: CasADi
functions, IPOPT's ``nlpsol`` / sqp's ``Function.factory``, the linear solver's analysis), the
minimum of ``--repeat`` solves, each of a freshly transcribed NLP, one solver after the other in
one process after a warm-up solve of each (the first solve in a process pays the imports and
plugin loading).  Each row has the
status, the KKT error, the objective's relative difference to IPOPT's, iterations, wall time
and wall time per iteration for both, and the time ratio; the last lines are the geometric
mean and the largest ratio.  Numbers are printed from the run, never edited by hand.
"""

from __future__ import annotations

import argparse
import json
import math
import time
import warnings
from typing import Any

LIBRARY = ("brachistochrone", "bryson-denham", "double-integrator", "hypersensitive", "particle-steering",
           "cart-pole", "goddard", "robot-arm", "hang-glider", "free-flying-robot", "moon-lander",
           "catalyst-mixing", "orbit-raising", "shuttle-reentry", "quadrotor-lg20", "quadrotor-lg30")


def library_nlp(name: str):
    """The NLP of a library problem with its default method; ``quadrotor-lgN``: LG with N nodes."""
    from ocp.model import compile_problem
    from ocp.solve import resolve_problem, resolve_transcription

    if name.startswith("quadrotor-lg"):
        prob = resolve_problem("quadrotor")
        tr = resolve_transcription("lg", int(name[len("quadrotor-lg"):]), None, None, None)
    else:
        prob = resolve_problem(name)
        dm = prob.default_method
        tr = resolve_transcription(dm.transcription, dm.nodes, dm.intervals, getattr(dm, "mesh", None), None)
    return tr.transcribe(compile_problem(prob)).nlp


def _timed(backend_factory, name, repeat: int):
    """The fastest of ``repeat`` solves, each of a freshly transcribed NLP (as ``ocp.solve`` would:
    CasADi caches derivatives of the problem's functions, which a second solve of the same NLP
    would reuse)."""
    best, result = math.inf, None
    for _ in range(repeat):
        nlp = library_nlp(name)
        backend = backend_factory()
        t0 = time.perf_counter()
        r = backend.solve(nlp)
        dt = time.perf_counter() - t0
        if dt < best:
            best, result = dt, r
    return result, best


def run(names=LIBRARY, repeat: int = 3, sqp_options: dict | None = None) -> list[dict[str, Any]]:
    """One row per problem (see the module docstring)."""
    from solvers.ipopt import Ipopt
    from solvers.sqp import Sqp

    warnings.simplefilter("ignore")
    small = library_nlp("double-integrator")
    Ipopt().solve(small)
    Sqp(**(sqp_options or {})).solve(small)
    rows = []
    for name in names:
        nlp = library_nlp(name)
        ri, ti = _timed(Ipopt, name, repeat)
        rs, ts = _timed(lambda: Sqp(**(sqp_options or {})), name, repeat)
        rows.append({
            "problem": name, "n": nlp.n, "m": nlp.m,
            "ipopt_status": ri.status, "ipopt_iterations": ri.iterations, "ipopt_wall_s": ti,
            "sqp_status": rs.status, "sqp_iterations": rs.iterations, "sqp_wall_s": ts,
            "sqp_kkt": rs.stats.get("kkt_error"),
            "objective_rel_diff": abs(rs.f - ri.f) / max(1.0, abs(ri.f)),
            "ipopt_objective": ri.f * nlp.f_scale, "sqp_objective": rs.f * nlp.f_scale,
            "ratio": ts / ti,
        })
        print(_row(rows[-1]), flush=True)
    return rows


HEADER = ("| problem (n, m) | sqp status | sqp KKT | rel. objective diff. | sqp iterations | IPOPT iterations "
          "| sqp wall [s] | IPOPT wall [s] | sqp per it. [ms] | IPOPT per it. [ms] | time ratio |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|")


def _row(r: dict[str, Any]) -> str:
    per_s = 1e3 * r["sqp_wall_s"] / max(1, r["sqp_iterations"])
    per_i = 1e3 * r["ipopt_wall_s"] / max(1, r["ipopt_iterations"])
    kkt = "-" if r["sqp_kkt"] is None else f"{r['sqp_kkt']:.1e}"
    return (f"| {r['problem']} ({r['n']}, {r['m']}) | {r['sqp_status']} | {kkt} | {r['objective_rel_diff']:.1e} | "
            f"{r['sqp_iterations']} | {r['ipopt_iterations']} | {r['sqp_wall_s']:.3f} | {r['ipopt_wall_s']:.3f} | "
            f"{per_s:.1f} | {per_i:.1f} | {r['ratio']:.2f} |")


def table(rows: list[dict[str, Any]]) -> str:
    """The markdown table of the rows, with the geometric mean and the largest time ratio."""
    ratios = [r["ratio"] for r in rows]
    geo = math.exp(sum(math.log(x) for x in ratios) / len(ratios)) if ratios else math.nan
    lines = [HEADER] + [_row(r) for r in rows]
    lines.append("")
    lines.append(f"Time ratio sqp / IPOPT: geometric mean {geo:.2f}, largest {max(ratios, default=math.nan):.2f}; "
                 f"{sum(r['sqp_status'] == 'optimal' for r in rows)} of {len(rows)} sqp solves optimal.")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="solves per backend and problem (the minimum counts)")
    ap.add_argument("--problems", default=",".join(LIBRARY))
    ap.add_argument("--sqp-options", default="", help="sqp options, e.g. \"bounds='barrier'\"")
    ap.add_argument("--json", default=None, help="write the rows to this file")
    a = ap.parse_args(argv)
    opts = eval(f"dict({a.sqp_options})")          # noqa: S307 - a command-line convenience
    print(HEADER)
    rows = run(a.problems.split(","), a.repeat, opts)
    print("\n" + table(rows).split("\n\n")[-1])
    if a.json:
        with open(a.json, "w", encoding="utf-8") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
