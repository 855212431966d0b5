"""Iterations and wall time of every registered NLP backend, as ratios to IPOPT, in one run.

Each problem is transcribed once (LG, 20 nodes unless the problem recommends
another method) and the same NLP is handed to every backend in the registry
(so backends merged later appear automatically).  A backend that cannot take
an NLP (error at construction) is listed with its error.

    PYTHONPATH=$PWD python benchmarks/backends.py [--max-time 120] [--write docs/backends.md]

The table printed (and written with ``--write``) has, per problem and backend:
status, objective, relative difference to IPOPT's objective, iterations,
wall time, and the ratios iterations/IPOPT and time/IPOPT.
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import ocp  # noqa: E402
from ocp import registry  # noqa: E402
from ocp.model import compile_problem  # noqa: E402
from transcriptions.lg import LG  # noqa: E402

from benchmarks.backend_problems import PROBLEMS  # noqa: E402


def problem_set(include_registry: bool = True) -> dict:
    """The backend-comparison problems plus every problem in the registry (default settings)."""
    probs = {name: cls for name, cls in PROBLEMS.items()}
    if include_registry:
        for name in registry.available("problems"):
            if name not in probs:
                probs[name] = registry.get("problems", name)
    return probs


def _make_backend(cls, max_time: float | None):
    opts = {}
    known = getattr(cls, "option_defaults", {})
    if max_time is not None and ("max_wall_time" in known or getattr(cls, "passthrough_options", False)):
        opts["max_wall_time"] = max_time
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return cls(**opts)


def run(max_time: float | None = 120.0, nodes: int = 20, only: list[str] | None = None,
        solvers: list[str] | None = None) -> list[dict]:
    rows = []
    names = solvers or registry.available("solvers")
    if "ipopt" in names:
        names = ["ipopt"] + [n for n in names if n != "ipopt"]
    for pname, pcls in problem_set().items():
        if only and pname not in only:
            continue
        problem = pcls()
        tp = LG(nodes=nodes).transcribe(compile_problem(problem))
        nlp = tp.nlp
        ref = None
        for sname in names:
            cls = registry.get("solvers", sname)
            row = {"problem": pname, "solver": sname, "n": nlp.n, "m": nlp.m}
            try:
                backend = _make_backend(cls, max_time)
                t0 = time.perf_counter()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    r = backend.solve(nlp)
                wall = time.perf_counter() - t0
                row.update(status=r.status, f=r.f * nlp.f_scale, iterations=r.iterations, time=wall,
                           viol=nlp.violation(r.x), message=r.message)
            except Exception as exc:  # noqa: BLE001 - a broken backend is a row, not a crash
                row.update(status="error", f=math.nan, iterations=0, time=math.nan, viol=math.nan,
                           message=f"{type(exc).__name__}: {exc}")
            if sname == "ipopt":
                ref = row
            if ref is not None and ref.get("status") == "optimal":
                row["rel_f"] = abs(row["f"] - ref["f"]) / max(abs(ref["f"]), 1e-300)
                row["it_ratio"] = row["iterations"] / max(ref["iterations"], 1)
                row["time_ratio"] = row["time"] / ref["time"]
            rows.append(row)
            print(f"{pname:18s} {sname:8s} {row['status']:16s} f={row['f']:.10g} it={row['iterations']:5d} "
                  f"t={row['time']:8.3f}s rel_f={row.get('rel_f', math.nan):.1e}", flush=True)
    return rows


def table(rows: list[dict]) -> str:
    out = ["| problem (n, m) | backend | status | objective | rel. diff. to IPOPT | iterations | "
           "iter. / IPOPT | wall time [s] | time / IPOPT |",
           "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        def fmt(key, spec):
            v = r.get(key)
            return "—" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, spec)
        out.append(f"| {r['problem']} ({r['n']}, {r['m']}) | {r['solver']} | {r['status']} | {fmt('f', '.10g')} | "
                   f"{fmt('rel_f', '.1e')} | {r['iterations']} | {fmt('it_ratio', '.2f')} | "
                   f"{fmt('time', '.3f')} | {fmt('time_ratio', '.2f')} |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-time", type=float, default=120.0, help="wall-time limit per solve, s")
    ap.add_argument("--nodes", type=int, default=20)
    ap.add_argument("--problems", nargs="*", default=None)
    ap.add_argument("--solvers", nargs="*", default=None)
    ap.add_argument("--write", default=None, help="write the table (markdown) to this file")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    rows = run(a.max_time, a.nodes, a.problems, a.solvers)
    md = table(rows)
    print(md)
    if a.write:
        head = (f"<!-- generated by benchmarks/backends.py on {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
                f"python {platform.python_version()}, LG {a.nodes} nodes, max {a.max_time:g} s per solve, "
                f"total {time.perf_counter() - t0:.0f} s -->\n")
        Path(a.write).write_text(head + md + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
