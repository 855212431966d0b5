"""What phases cost: a problem split into k phases against the unsplit problem at equal total nodes.

Usage::

    python benchmarks/multiphase_split.py [--problems orbit-raising,brachistochrone,quadrotor]
        [--phases 2,3,6] [--intervals 12] [--nodes 6] [--repeat 3]

For each problem the unsplit solve uses ``intervals`` mesh intervals of ``nodes``
LGR points; the k-phase split (:func:`ocp.multiphase.split.split`, cuts at
``i/k``) uses ``intervals / k`` intervals per phase, so both have the same
mesh points and total nodes.  Times are the best of ``repeat`` solves in this
one process (build = transcription + composition, solve = IPOPT, wall = the
whole ``ocp.solve`` without verification); the ratios to the unsplit problem
are what docs/benchmarks.md reports.
"""

from __future__ import annotations

import argparse
import time
import warnings

import ocp
from ocp.multiphase.split import split


def measure(problem, transcription: str, nodes: int, intervals: int, repeat: int) -> dict:
    """Best-of-``repeat`` times of one solve."""
    best = None
    for _ in range(repeat):
        t = time.perf_counter()
        sol = ocp.solve(problem, transcription=transcription, nodes=nodes, intervals=intervals, verify=False)
        wall = time.perf_counter() - t
        row = {"wall": wall, "build": sol.stats["build_time_s"], "solve": sol.stats["solve_time_s"],
               "iterations": sol.stats["iterations"], "objective": sol.objective, "status": sol.status,
               "n": sol.stats["n_variables"]}
        if best is None or wall < best["wall"]:
            best = row
    return best


def run(problems, phases, intervals: int, nodes: int, repeat: int, transcription: str = "lgr") -> list[dict]:
    """The unsplit and split solves of each problem, interleaved ``repeat`` times (best of)."""
    rows = []
    for name in problems:
        base = ocp.registry.get("problems", name)()
        variants = [(1, base, intervals)] + [
            (k, split(base, [i / k for i in range(1, k)]), intervals // k) for k in phases if intervals % k == 0]
        best: dict[int, dict] = {}
        for _ in range(repeat):
            for k, prob, K in variants:
                r = measure(prob, transcription, nodes, K, 1)
                if k not in best or r["wall"] < best[k]["wall"]:
                    best[k] = r
        ref = best[1]
        rows.append({"problem": name, "phases": 1, **ref})
        for k, _, _ in variants[1:]:
            r = best[k]
            rows.append({"problem": name, "phases": k, **r,
                         "wall_ratio": r["wall"] / ref["wall"], "build_ratio": r["build"] / ref["build"],
                         "solve_ratio": r["solve"] / ref["solve"],
                         "per_iteration_ratio": (r["solve"] / max(r["iterations"], 1))
                         / (ref["solve"] / max(ref["iterations"], 1)),
                         "objective_difference": abs(r["objective"] - ref["objective"]) / abs(ref["objective"])})
    return rows


def table(rows: list[dict]) -> str:
    out = ["| problem | phases | variables | iterations | build [s] | solve [s] | wall [s] | wall ratio | "
           "solve/iteration ratio | rel. objective difference |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ratio = "1" if r["phases"] == 1 else f"{r['wall_ratio']:.2f}"
        pit = "1" if r["phases"] == 1 else f"{r['per_iteration_ratio']:.2f}"
        diff = "-" if r["phases"] == 1 else f"{r['objective_difference']:.1e}"
        out.append(f"| {r['problem']} | {r['phases']} | {r['n']} | {r['iterations']} | {r['build']:.3f} | "
                   f"{r['solve']:.3f} | {r['wall']:.3f} | {ratio} | {pit} | {diff} |")
    return "\n".join(out)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", default="orbit-raising,brachistochrone,quadrotor")
    ap.add_argument("--phases", default="2,3,6")
    ap.add_argument("--intervals", type=int, default=12)
    ap.add_argument("--nodes", type=int, default=6)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    rows = run(a.problems.split(","), [int(k) for k in a.phases.split(",")], a.intervals, a.nodes, a.repeat)
    print(table(rows))


if __name__ == "__main__":
    main()
