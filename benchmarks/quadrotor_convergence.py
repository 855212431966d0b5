"""Quadrotor condition I: how the LG final time settles as the node count grows.

Run: ``python benchmarks/quadrotor_convergence.py`` (prints a markdown table; the numbers
are quoted in docs/quadrotor.md).
"""

from __future__ import annotations

import argparse

import ocp
from problems.quadrotor import Quadrotor


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--nodes", default="20,30,40,60")
    ap.add_argument("--intervals", type=int, default=1)
    ap.add_argument("--omega-max", default="750")
    args = ap.parse_args()
    print("| omega_max [rad/s] | intervals | nodes | status | tf [s] | iterations | wall [s] | "
          "terminal error | propagation error |")
    print("|---|---|---|---|---|---|---|---|---|")
    for w in [float(v) for v in args.omega_max.split(",")]:
        for n in [int(v) for v in args.nodes.split(",")]:
            s = ocp.solve(Quadrotor(omega_max=w), transcription="lg", nodes=n, intervals=args.intervals)
            v = s.verify()
            print(f"| {w:g} | {args.intervals} | {n} | {s.status} | {s.final_time:.6f} | "
                  f"{s.stats['iterations']} | {s.stats['wall_time_s']:.2f} | {v['terminal_error']:.1e} | "
                  f"{v['propagation_error']:.2e} |", flush=True)


if __name__ == "__main__":
    main()
