"""How NLP build time, solve time and memory grow with the mesh; warm vs cold mesh refinement.

Part 1 solves the quadrotor (condition I, omega_max 750; or ``--problem hypersensitive``
(5b) or ``orbit-raising``) with LG on uniform
multi-interval meshes of ``--degree`` points per interval, from 100 to 2000
total collocation points, each size in a fresh subprocess (so the peak
resident memory, ``resource.getrusage``, belongs to that size alone), and fits
``quantity ~ nodes^p`` by least squares in log-log (the target is p <= 1.2).

Part 2 refines three problems (brachistochrone, double integrator, quadrotor)
with the ph scheme twice in the same run, once
warm started from the previous mesh's solution and once cold (every NLP from
the problem's default guess), and prints the ratio of total NLP iterations.

    PYTHONPATH=$PWD python benchmarks/mesh_scaling.py [--sizes 100,200,500,1000,2000]
        [--degree 5] [--pivot-order 6] [--pivtol 1e-8] [--permuting-scaling 0] [--mesh-tol 1e-6] [--max-mesh-iter 3] [--skip-scaling] [--skip-warm]
        [--scheme ph|switch]

Wall times on a shared machine include waiting for a core; the CPU times
(``time.process_time``) are the ones to fit.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


#: the problems of part 1: name -> (constructor, label)
SCALING_PROBLEMS = {
    "quadrotor": ("problems.quadrotor:Quadrotor", {}, "quadrotor condition I"),
    "hypersensitive": ("problems.hypersensitive:Hypersensitive", {"variant": "5b"},
                       "hypersensitive 5b (tf = 50, J* = 1.3308069049)"),
    "orbit-raising": ("problems.orbit_raising:OrbitRaising", {}, "orbit raising (r(tf)* = 1.5252777)"),
}


def child(nodes: int, degree: int, pivot_order: int, pivtol: float | None = None,
          problem: str = "quadrotor", permuting: int | None = None) -> dict:
    import resource
    import tracemalloc

    import importlib

    from ocp.model import compile_problem
    from solvers.ipopt import Ipopt
    from transcriptions.lg import LG

    path, kwargs, _ = SCALING_PROBLEMS[problem]
    mod, cls = path.split(":")
    model = compile_problem(getattr(importlib.import_module(mod), cls)(**kwargs))
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    K = nodes // degree
    LG(nodes=degree, intervals=2).transcribe(model)     # warm-up: first-call costs are not growth
    # the Python peak of a traced build (tracemalloc slows Python down many times), then the
    # timed build untraced
    tracemalloc.start()
    LG(nodes=degree, intervals=K).transcribe(model)
    py_peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    t, c = time.perf_counter(), time.process_time()
    tp = LG(nodes=degree, intervals=K).transcribe(model)
    build, build_cpu = time.perf_counter() - t, time.process_time() - c
    t = time.perf_counter()
    fn = tp.nlp.functions
    derivs = time.perf_counter() - t
    jnnz, hnnz = fn.jac_sparsity.nnz(), fn.hess_sparsity.nnz()
    c = time.process_time()
    extra = {} if pivtol is None else {"mumps_pivtol": pivtol}
    if permuting is not None:
        extra["mumps_permuting_scaling"] = permuting
    res = Ipopt(mumps_pivot_order=pivot_order, **extra).solve(tp.nlp)
    solve_cpu = time.process_time() - c
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    sol = tp.solution(res)
    return {"nodes": K * degree, "intervals": K, "n_variables": tp.nlp.n, "n_constraints": tp.nlp.m,
            "jac_nnz": jnnz, "hess_nnz": hnnz, "build_s": build, "build_cpu_s": build_cpu,
            "derivatives_s": derivs, "solve_cpu_s": solve_cpu,
            "solve_cpu_per_iteration_s": solve_cpu / max(res.iterations, 1),
            "solve_s": res.solve_time, "iterations": res.iterations,
            "per_iteration_s": res.solve_time / max(res.iterations, 1),
            "tf": sol.tf, "objective": sol.objective, "status": res.status, "rss_delta_mb": (rss1 - rss0) / 1024.0,
            "rss_peak_mb": rss1 / 1024.0, "build_python_peak_mb": py_peak / 2**20}


def fit(x, y) -> float:
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = (x > 0) & (y > 0)
    return float(np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)[0])


def scaling(sizes, degree, pivot_order, pivtol=None, problem="quadrotor", permuting=None):
    rows = []
    for n in sizes:
        # one thread: CPU time of spinning BLAS/OpenMP threads on a shared machine is not work
        env = dict(os.environ, PYTHONPATH=ROOT, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
                   MKL_NUM_THREADS="1")
        out = subprocess.run([sys.executable, __file__, "--child", str(n), "--degree", str(degree),
                              "--pivot-order", str(pivot_order), "--problem", problem]
                             + ([] if pivtol is None else ["--pivtol", repr(pivtol)])
                             + ([] if permuting is None else ["--permuting-scaling", str(permuting)]),
                             capture_output=True, text=True, env=env, cwd=ROOT, check=True)
        r = json.loads(out.stdout.strip().splitlines()[-1])
        rows.append(r)
        print(f"  nodes {r['nodes']:5d} ({r['intervals']:4d} x {degree}): vars {r['n_variables']:6d}  "
              f"jac nnz {r['jac_nnz']:7d}  hess nnz {r['hess_nnz']:6d}  build {r['build_s']:.3f} s  "
              f"solve {r['solve_s']:.2f} s wall, {r['solve_cpu_s']:.2f} s CPU ({r['iterations']} it, "
              f"{r['solve_cpu_per_iteration_s'] * 1e3:.1f} ms CPU/it)  "
              f"RSS +{r['rss_delta_mb']:.0f} MB (peak {r['rss_peak_mb']:.0f} MB)  tf {r['tf']:.5f}  "
              f"objective {r['objective']:.10g} ({r['status']})", flush=True)
    x = [r["nodes"] for r in rows]
    print("\nfitted exponents p in quantity ~ nodes^p (target <= 1.2):")
    for key in ("n_variables", "jac_nnz", "hess_nnz", "build_s", "build_cpu_s", "derivatives_s", "solve_s",
                "solve_cpu_s", "per_iteration_s", "solve_cpu_per_iteration_s", "iterations",
                "rss_delta_mb", "build_python_peak_mb"):
        print(f"  {key:22s} p = {fit(x, [r[key] for r in rows]):.3f}")
    return rows


def warm_vs_cold(tol: float, max_iter: int, scheme: str = "ph"):
    import ocp
    from problems.brachistochrone import Brachistochrone
    from problems.double_integrator import DoubleIntegrator
    from problems.quadrotor import Quadrotor

    cases = [("brachistochrone", Brachistochrone, {"nodes": 4, "intervals": 2}, 1e-8, 10),
             ("double-integrator", DoubleIntegrator, {"nodes": 4, "mesh": [0.27, 0.41, 0.32]}, 1e-6, 25),
             ("quadrotor", Quadrotor, {}, tol, max_iter)]
    modes = {"warm": {"warm_start": True, "warm_start_multipliers": True},
             "primal": {"warm_start": True, "warm_start_multipliers": False},
             "cold": {"warm_start": False}}
    tot = {m: 0 for m in modes}
    for name, cls, mesh, eps, iters in cases:
        out = {}
        for mode, mopts in modes.items():
            t = time.perf_counter()
            sol = ocp.solve(cls(), "lg", mesh_tolerance=eps, max_mesh_iterations=iters,
                            mesh_options={**mopts, "scheme": scheme}, verify=False, **mesh)
            wall = time.perf_counter() - t
            out[mode] = sol
            print(f"  {name} to {eps:g}, {mode}: objective {sol.objective:.10g}  mesh iterations "
                  f"{sol.stats['mesh_iterations']}  converged {sol.stats['mesh_converged']}  total NLP "
                  f"iterations {sol.stats['mesh_total_iterations']}  wall {wall:.1f} s", flush=True)
            for h in sol.mesh_history:
                print(f"     it {h['iteration']}: {h['intervals']:3d} intervals {h['nodes']:4d} nodes  "
                      f"max error {h['max_error']:.2e}  tf {h['final_time']:.8f}  "
                      f"{h['nlp_iterations']:4d} NLP it  {h['wall_time_s']:.1f} s", flush=True)
        w, p, c = (out[m].stats["mesh_total_iterations"] for m in ("warm", "primal", "cold"))
        for m in modes:
            tot[m] += out[m].stats["mesh_total_iterations"]
        print(f"  {name}: total NLP iterations warm (primal + multipliers) {w}, primal only {p}, cold {c}: "
              f"warm/cold = {w / c:.2f}, primal/cold = {p / c:.2f}", flush=True)
    print(f"  all cases: warm/cold total NLP iterations {tot['warm']}/{tot['cold']} = "
          f"{tot['warm'] / tot['cold']:.2f}; primal/cold {tot['primal']}/{tot['cold']} = "
          f"{tot['primal'] / tot['cold']:.2f}")


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--child", type=int, default=None)
    ap.add_argument("--degree", type=int, default=5)
    ap.add_argument("--problem", default="quadrotor", choices=sorted(SCALING_PROBLEMS),
                    help="part 1's problem (hypersensitive: variant 5b, to 20,000 points in docs/benchmarks.md)")
    ap.add_argument("--json", default=None, help="write part 1's rows to this file")
    ap.add_argument("--sizes", default="100,200,500,1000,2000")
    ap.add_argument("--pivtol", type=float, default=None,
                    help="IPOPT mumps_pivtol (default: IPOPT's 1e-6); 1e-8 removes most of the superlinear cost")
    ap.add_argument("--permuting-scaling", type=int, default=None,
                    help="IPOPT's mumps_permuting_scaling (default: IPOPT's, 7; 0 = no weighted matching)")
    ap.add_argument("--pivot-order", type=int, default=6,
                    help="IPOPT mumps_pivot_order (6 = QAMD, the refinement loop's default; 7 = IPOPT's auto)")
    ap.add_argument("--mesh-tol", type=float, default=1e-6, help="quadrotor mesh tolerance")
    ap.add_argument("--max-mesh-iter", type=int, default=3, help="quadrotor mesh iterations")
    ap.add_argument("--skip-scaling", action="store_true")
    ap.add_argument("--skip-warm", action="store_true")
    ap.add_argument("--scheme", default="ph", choices=["ph", "switch"], help="refinement scheme of the warm/cold runs")
    a = ap.parse_args(argv)
    if a.child is not None:
        print(json.dumps(child(a.child, a.degree, a.pivot_order, a.pivtol, a.problem, a.permuting_scaling)))
        return
    if not a.skip_scaling:
        print(f"{SCALING_PROBLEMS[a.problem][2]}, LG {a.degree} points per interval, IPOPT mumps_pivot_order "
              f"{a.pivot_order}, mumps_pivtol {a.pivtol or 'default'}, mumps_permuting_scaling "
              f"{'default' if a.permuting_scaling is None else a.permuting_scaling} (one subprocess per size)")
        rows = scaling([int(s) for s in a.sizes.split(",")], a.degree, a.pivot_order, a.pivtol, a.problem,
                       a.permuting_scaling)
        if a.json:
            with open(a.json, "w") as fh:
                json.dump(rows, fh, indent=1)
    if not a.skip_warm:
        print("\nph refinement: warm vs cold starts (same run)")
        warm_vs_cold(a.mesh_tol, a.max_mesh_iter, a.scheme)


if __name__ == "__main__":
    main()
