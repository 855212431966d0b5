"""IPOPT's barrier settings over the whole library and the quadrotor's peer ladders.

Usage::

    PYTHONPATH=. python benchmarks/barrier_candidates.py [--repeat 3] [--candidates a,b,...]
        [--problems a,b,...] [--ladder lg:4:12,lgr:4:24,...] [--skip-library] [--skip-ladder]
        [--json out.json]

Each *candidate* is a set of IPOPT options (:data:`CANDIDATES`; ``{}`` is the backend's
default).  Each library problem is solved with ``ocp.solve(name, verify=False,
options=candidate)`` at its default method (the quadrotor, which has none, at ocpkit's default
mesh); each rung of the quadrotor ladders of the peer comparison (``benchmarks/peers``: LG and
LGR, 4 nodes x k intervals, IPOPT tol 1e-8) likewise.  The candidates are interleaved ``--repeat``
times after a warm-up solve of each; the time is the process's CPU time of the call, the
minimum over the repeats.  Per solve: status, IPOPT iterations, CPU time and the relative error
of the objective against the problem's reference (the quadrotor's ladders: against the peer
comparison's 12.560700, its pass rule: ``optimal`` and within 1e-4).  Then the totals per
candidate: CPU over the library, problems off their reference at their tolerance tier
(``problem.tolerance``), and the peer harness' matched rung of each ladder family (the first
rung that passes and whose next finer rung passes too) with its CPU time.
"""

from __future__ import annotations

import argparse
import json
import time
import warnings

import ocp
from ocp import registry

#: name -> IPOPT options (added to the backend's defaults): ``{}`` is the backend's default, the
#: adaptive rule with the switch to the monotone one after ``mu_stall_iterations`` iterations at
#: ``mu_min``; ``no-switch`` is the same without the switch; ``mu_strategy="adaptive"`` set
#: explicitly is IPOPT's adaptive rule without the switch, also where a problem's own options
#: choose another rule)
CANDIDATES = {
    "default": {},
    "no-switch": {"mu_stall_iterations": None},
    "adaptive": {"mu_strategy": "adaptive"},
    "stall-5": {"mu_stall_iterations": 5},
    "stall-20": {"mu_stall_iterations": 20},
    "monotone": {"mu_strategy": "monotone"},
}

QUADROTOR_TF = 12.560700            # benchmarks/peers/common.py
LADDER_TOL = 1e-4
LADDER = [(tr, 4, k) for tr in ("lg", "lgr") for k in (8, 12, 16, 24, 32, 48, 64)]


def solve_cpu(problem, options: dict, **method) -> tuple[float, ocp.Solution]:
    t = time.process_time()
    sol = ocp.solve(problem, verify=False, options=options, **method)
    return time.process_time() - t, sol


def measure(cases: list[tuple[str, dict]], candidates: dict[str, dict], repeat: int, reference) -> dict:
    """``{case label: {candidate: row}}``, the candidates interleaved per case."""
    out: dict = {}
    for label, method in cases:
        problem = method.pop("problem")
        for opts in candidates.values():
            solve_cpu(problem, opts, **method)                      # warm-up
        best, sols = {c: float("inf") for c in candidates}, {}
        for _ in range(repeat):
            for c, opts in candidates.items():
                t, sols[c] = solve_cpu(problem, opts, **method)
                best[c] = min(best[c], t)
        ref = reference(problem)
        out[label] = {c: {"status": sols[c].status, "iterations": int(sols[c].stats.get("iterations", 0)),
                          "cpu_s": best[c], "rel_error": (sols[c].objective - ref) / abs(ref)}
                      for c in candidates}
        row = " | ".join(f"{r['status'][:4]} {r['iterations']} {r['cpu_s']:.3f} {r['rel_error']:+.1e}"
                         for r in out[label].values())
        print(f"| {label} | {row} |", flush=True)
    return out


def library_cases(names: list[str]) -> list[tuple[str, dict]]:
    return [(n, {"problem": n}) for n in names]


def ladder_cases(rungs) -> list[tuple[str, dict]]:
    return [(f"quadrotor {tr.upper()} {n} x {k}", {"problem": "quadrotor", "transcription": tr, "nodes": n,
                                                   "intervals": k, "solver": "ipopt"}) for tr, n, k in rungs]


def library_reference(name: str) -> float:
    return float(registry.get("problems", name)().published_optimum)


def summary(library: dict, ladder: dict, candidates: list[str]) -> None:
    print("\n| candidate | library CPU [s] | off reference (tier) | not optimal | library iterations | "
          "quadrotor matched rung: LG family | LGR family |\n|---|---|---|---|---|---|---|")
    tol = {n: registry.get("problems", n)().tolerance for n in library}
    for c in candidates:
        cpu = sum(library[n][c]["cpu_s"] for n in library)
        its = sum(library[n][c]["iterations"] for n in library)
        off = [n for n in library if abs(library[n][c]["rel_error"]) > tol[n]]
        bad = [n for n in library if library[n][c]["status"] != "optimal"]
        fams = []
        for tr in ("LG", "LGR"):
            rungs = [(k, r[c]) for k, r in ladder.items() if f" {tr} " in k]
            ok = [r["status"] == "optimal" and abs(r["rel_error"]) <= LADDER_TOL for _, r in rungs]
            hit = next((i for i in range(len(ok) - 1) if ok[i] and ok[i + 1]), None)
            fams.append("-" if hit is None else
                        f"{rungs[hit][0].split(' ', 2)[2]}: {rungs[hit][1]['iterations']} its, "
                        f"{rungs[hit][1]['cpu_s']:.3f} s")
        print(f"| {c} | {cpu:.2f} | {', '.join(off) or '-'} | {', '.join(bad) or '-'} | {its} | {fams[0]} | "
              f"{fams[1]} |")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--candidates", default=None, help="comma-separated names of CANDIDATES (default all)")
    ap.add_argument("--extra", default=None, help='JSON {name: options} of further candidates')
    ap.add_argument("--problems", default=None, help="comma-separated library problems (default: all)")
    ap.add_argument("--ladder", default=None, help="rungs tr:nodes:intervals,... (default LG and LGR 4 x 8..64)")
    ap.add_argument("--skip-library", action="store_true")
    ap.add_argument("--skip-ladder", action="store_true")
    ap.add_argument("--json", default=None, help="write every row to this file")
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    cands = {k: CANDIDATES[k] for k in (a.candidates.split(",") if a.candidates else CANDIDATES)}
    cands.update(json.loads(a.extra) if a.extra else {})
    names = a.problems.split(",") if a.problems else sorted(registry.BUILTINS["problems"])
    rungs = ([(t, int(n), int(k)) for t, n, k in (r.split(":") for r in a.ladder.split(","))]
             if a.ladder else LADDER)
    from ocp.bench.report import versions

    print(f"commit {versions()['ocpkit_commit']}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, CPU "
          f"time of ocp.solve, the minimum of {a.repeat}; each cell: status, iterations, CPU [s], rel. error\n")
    print("| case | " + " | ".join(cands) + " |\n|---|" + "---|" * len(cands))
    library = {} if a.skip_library else measure(library_cases(names), cands, a.repeat, library_reference)
    ladder = {} if a.skip_ladder else measure(ladder_cases(rungs), cands, a.repeat, lambda p: QUADROTOR_TF)
    if library or ladder:
        summary(library, ladder, list(cands))
    if a.json:
        from ocp.files import write_text_atomic

        write_text_atomic(a.json, json.dumps({"library": library, "ladder": ladder, "candidates": cands},
                                             indent=1))


if __name__ == "__main__":
    main()
