"""Fine uniform meshes from the problems' default guesses, with and without grid sequencing
(docs/benchmarks.md, "Grid sequencing").

Cases: the quadrotor on LG 4 x 128, the waypoints mission on LG 4 x 128 per phase, robot-arm on
LG 4 x 400; each solved by ``ocp.solve`` from its default guess with ``grid_sequencing`` on (the
default: the size rule) and off, IPOPT's ``max_wall_time`` ``--limit`` seconds.  Reported: the
status, IPOPT's iterations (the sequenced solve's levels apart and summed), the objective, the
wall and CPU time.

Usage::

    PYTHONPATH=. python benchmarks/grid_sequencing.py [--limit 120] [--cases quadrotor,waypoints,robot-arm]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
import warnings

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import ocp  # noqa: E402

#: case -> (registered problem, transcription, nodes, intervals)
CASES = {"quadrotor": ("quadrotor", "lg", 4, 128), "waypoints": ("quadrotor-waypoints", "lg", 4, 128),
         "robot-arm": ("robot-arm", "lg", 4, 400)}


def run(case: str, sequencing: bool, limit: float) -> dict:
    name, transcription, nodes, intervals = CASES[case]
    wall, cpu = time.perf_counter(), time.process_time()
    sol = ocp.solve(name, transcription=transcription, nodes=nodes, intervals=intervals,
                    grid_sequencing=None if sequencing else False, max_wall_time=limit, verify=False)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    levels = sol.stats.get("grid_sequencing") or []
    level_its = [int(lv.get("iterations", 0)) for lv in levels]
    return {"case": case, "sequencing": sequencing, "status": sol.status, "objective": float(sol.objective),
            "iterations": int(sol.stats.get("iterations", 0)), "level_iterations": level_its,
            "wall_s": wall, "cpu_s": cpu}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--limit", type=float, default=120.0, help="IPOPT's max_wall_time per solve (s)")
    ap.add_argument("--cases", default=",".join(CASES))
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore", ocp.OcpWarning)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                            cwd=os.path.dirname(os.path.abspath(__file__))).stdout.strip()
    print(f"commit {commit}, load {os.getloadavg()[0]:.1f}, IPOPT max_wall_time {args.limit:g} s\n")
    print("| case | mesh | grid sequencing | status | iterations (levels + requested mesh) | objective | wall s | CPU s |")
    print("|---|---|---|---|---|---|---|---|")
    for case in args.cases.split(","):
        _, transcription, nodes, intervals = CASES[case]
        for sequencing in (True, False):
            r = run(case, sequencing, args.limit)
            its = " + ".join(str(i) for i in r["level_iterations"] + [r["iterations"]])
            print(f"| {case} | {transcription.upper()} {nodes} x {intervals} | {'on' if sequencing else 'off'} | "
                  f"{r['status']} | {its} | {r['objective']:.9g} | {r['wall_s']:.2f} | {r['cpu_s']:.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
