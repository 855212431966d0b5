"""Quadrotor condition I refined to a mesh tolerance, vs uniform single-interval LG meshes.

Part ``refine``: ``ocp.solve("quadrotor", transcription=T, mesh_tolerance=eps,
mesh_options={...})`` for T in LG and LGR (IPOPT), printing every mesh
iteration (intervals, points, max error, tf, IPOPT iterations, wall time) and
a summary line (converged?, final tf, nodes, intervals, mesh iterations,
total IPOPT iterations, total wall time).

Part ``uniform``: the same problem (same regularization) on one LG interval of
N points, N = 20, 30, 40, 60, 80, ..., each in a subprocess with a time limit:
tf, the max interval error of :func:`ocp.mesh_refinement.interval_errors` and
|tf - tf_ref| (tf_ref: the refined LG solution of part ``refine``).

    PYTHONPATH=$PWD python benchmarks/quadrotor_refinement.py [--parts refine,uniform]
        [--transcriptions lg,lgr] [--tol 1e-6] [--regularization 1e-4] [--max-time 1500]
        [--sizes 20,30,40,60,80,120] [--uniform-timeout 300] [--out out/quadrotor_refinement.json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
import warnings

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def refine(transcription: str, tol: float, reg: float, max_time: float, scheme: str, merge: bool,
           max_iter: int, init_intervals: int, init_nodes: int) -> dict:
    import logging

    import ocp

    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(message)s")
    logging.getLogger("ocp.mesh").setLevel(logging.INFO)
    t = time.perf_counter()
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        sol = ocp.solve("quadrotor", transcription=transcription, solver="ipopt", nodes=init_nodes,
                        intervals=init_intervals, mesh_tolerance=tol, max_mesh_iterations=max_iter,
                        mesh_options={"scheme": scheme, "regularization": reg, "max_time_s": max_time,
                                      "merge": merge},
                        verify=False, print_level=0)
    wall = time.perf_counter() - t
    hist = sol.mesh_history
    rows = [{k: h[k] for k in ("iteration", "intervals", "nodes", "max_error", "final_time",
                               "nlp_iterations", "wall_time_s", "status", "n_variables")}
            | {"switches": len(h.get("switch_times") or [])} for h in hist]
    return {"part": "refine", "transcription": transcription, "tol": tol, "regularization": reg,
            "scheme": scheme, "merge": merge,
            "converged": bool(sol.stats["mesh_converged"]), "stop_reason": sol.stats["mesh_stop_reason"],
            "final_time": float(sol.tf), "objective": float(sol.objective),
            "nodes": int(hist[-1]["nodes"]), "intervals": int(hist[-1]["intervals"]),
            "mesh_iterations": len(hist), "ipopt_iterations": int(sol.stats["mesh_total_iterations"]),
            "wall_time_s": wall, "max_error": float(hist[-1]["max_error"]), "history": rows,
            "final_mesh": {"time_boundaries": hist[-1]["time_boundaries"], "degrees": hist[-1]["degrees"]},
            "warnings": [str(x.message) for x in w if "plugin" not in str(x.message)]}


def uniform_child(n: int, reg: float) -> dict:
    import numpy as np

    import ocp
    from ocp.mesh_refinement import interval_errors, regularized_problem
    from problems.quadrotor import Quadrotor

    prob = Quadrotor()
    if reg > 0:
        prob = regularized_problem(prob, reg)
    t = time.perf_counter()
    sol = ocp.solve(prob, transcription="lg", nodes=n, intervals=1, solver="ipopt", verify=False,
                    print_level=0, mumps_pivot_order=6, mumps_pivtol=1e-8, tol=1e-8, max_iter=3000)
    wall = time.perf_counter() - t
    e = interval_errors(sol)
    return {"part": "uniform", "N": n, "status": sol.status, "final_time": float(sol.tf),
            "max_error": float(np.max(e)), "ipopt_iterations": int(sol.stats["iterations"]),
            "wall_time_s": wall}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--parts", default="refine,uniform")
    ap.add_argument("--transcriptions", default="lg,lgr")
    ap.add_argument("--tol", type=float, default=1e-6)
    ap.add_argument("--regularization", type=float, default=1e-4)
    ap.add_argument("--scheme", default="switch")
    ap.add_argument("--merge", action="store_true")
    ap.add_argument("--max-time", type=float, default=1500.0)
    ap.add_argument("--max-iter", type=int, default=25)
    ap.add_argument("--init-intervals", type=int, default=10)
    ap.add_argument("--init-nodes", type=int, default=4)
    ap.add_argument("--sizes", default="20,30,40,60,80,120")
    ap.add_argument("--uniform-timeout", type=float, default=300.0)
    ap.add_argument("--tf-ref", type=float, default=None)
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "quadrotor_refinement.json"))
    ap.add_argument("--child", type=int, default=None, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child is not None:
        print(json.dumps(uniform_child(a.child, a.regularization)))
        return
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    results = []
    tf_ref = a.tf_ref
    parts = a.parts.split(",")
    if "refine" in parts:
        for tr in a.transcriptions.split(","):
            r = refine(tr, a.tol, a.regularization, a.max_time, a.scheme, a.merge, a.max_iter,
                       a.init_intervals, a.init_nodes)
            results.append(r)
            print(f"\n{tr}: converged={r['converged']} ({r['stop_reason']}) tf={r['final_time']:.9f} "
                  f"nodes={r['nodes']} intervals={r['intervals']} mesh_its={r['mesh_iterations']} "
                  f"ipopt_its={r['ipopt_iterations']} wall={r['wall_time_s']:.1f}s max_err={r['max_error']:.2e}")
            print("| it | intervals | points | switches | max error | tf [s] | IPOPT it | wall [s] | status |")
            for h in r["history"]:
                print(f"| {h['iteration']} | {h['intervals']} | {h['nodes']} | {h['switches']} | "
                      f"{h['max_error']:.1e} | {h['final_time']:.9f} | {h['nlp_iterations']} | "
                      f"{h['wall_time_s']:.1f} | {h['status']} |", flush=True)
            if tr == "lg" and tf_ref is None and r["converged"]:
                tf_ref = r["final_time"]
            with open(a.out, "w") as fh:
                json.dump(results, fh, indent=1)
    if "uniform" in parts:
        print("\n| N | status | tf [s] | max interval error | abs(tf - tf_ref) | IPOPT it | wall [s] |")
        for n in [int(x) for x in a.sizes.split(",")]:
            env = dict(os.environ, PYTHONPATH=ROOT, OMP_NUM_THREADS="1")
            try:
                out = subprocess.run([sys.executable, __file__, "--child", str(n),
                                      "--regularization", str(a.regularization)],
                                     capture_output=True, text=True, timeout=a.uniform_timeout, env=env)
                r = json.loads(out.stdout.strip().splitlines()[-1])
            except subprocess.TimeoutExpired:
                r = {"part": "uniform", "N": n, "status": f"timeout {a.uniform_timeout:g} s"}
            except Exception as exc:  # noqa: BLE001
                r = {"part": "uniform", "N": n, "status": f"failed: {exc}"}
            results.append(r)
            if "final_time" in r:
                d = abs(r["final_time"] - tf_ref) if tf_ref is not None else float("nan")
                print(f"| {n} | {r['status']} | {r['final_time']:.9f} | {r['max_error']:.1e} | {d:.1e} | "
                      f"{r['ipopt_iterations']} | {r['wall_time_s']:.1f} |", flush=True)
            else:
                print(f"| {n} | {r['status']} | | | | | |", flush=True)
            with open(a.out, "w") as fh:
                json.dump(results, fh, indent=1)


if __name__ == "__main__":
    main()
