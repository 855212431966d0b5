"""ocpkit vs an independent hand-written CasADi transcription of the quadrotor, side by side.

Solves quadrotor condition I (LG, one interval, N nodes, IPOPT) with

* ``benchmarks/quadrotor_handwritten.py`` (imports nothing from ocpkit), and
* ``ocp.solve(Quadrotor(), transcription="lg", nodes=N, solver="ipopt")``,

alternating the two ``--repeat`` times in one process, and prints the final times, their relative
difference (must be <= 1e-4) and the ratio of in-process wall times (transcription + solve,
imports excluded; median over the repeats): ocpkit / hand-written.

Run: ``python benchmarks/quadrotor_compare.py [--nodes 30] [--repeat 5]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import ocp  # noqa: E402
from problems.quadrotor import Quadrotor  # noqa: E402
from quadrotor_handwritten import solve_handwritten  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--nodes", type=int, default=30)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    hw_t, ok_t = [], []
    hw = ours = None
    for _ in range(args.repeat):
        hw = solve_handwritten(args.nodes)
        hw_t.append(hw["wall_time_s"])
        ours = ocp.solve(Quadrotor(), transcription="lg", nodes=args.nodes, solver="ipopt", verify=False)
        ok_t.append(ours.stats["wall_time_s"])
    rel = abs(ours.final_time - hw["final_time"]) / hw["final_time"]
    ratio = statistics.median(ok_t) / statistics.median(hw_t)
    print(f"quadrotor condition I, LG, N = {args.nodes}, IPOPT, {args.repeat} alternating runs")
    print(f"{'':14s} {'tf [s]':>14s} {'status':>18s} {'iter':>5s} {'wall median [s]':>16s} {'n_var':>6s} {'n_con':>6s}")
    print(f"{'hand-written':14s} {hw['final_time']:14.8f} {hw['status']:>18s} {hw['iterations']:5d} "
          f"{statistics.median(hw_t):16.4f} {hw['n_variables']:6d} {hw['n_constraints']:6d}")
    print(f"{'ocpkit':14s} {ours.final_time:14.8f} {ours.status:>18s} {ours.stats['iterations']:5d} "
          f"{statistics.median(ok_t):16.4f} {ours.stats['n_variables']:6d} {ours.stats['n_constraints']:6d}")
    print(f"relative difference of tf: {rel:.2e} (required <= 1e-4)")
    print(f"wall-time ratio ocpkit / hand-written: {ratio:.3f} (aim 1.0, accept <= 1.5)")
    return 0 if rel <= 1e-4 else 1


if __name__ == "__main__":
    sys.exit(main())
