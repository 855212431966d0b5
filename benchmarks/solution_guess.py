"""A Solution as a guess: IPOPT iterations of the quadrotor (LG, 30 nodes) from other solutions.

Run: ``PYTHONPATH=. python benchmarks/solution_guess.py``.  Prints a markdown table: for each
source solution (another transcription or mesh), the IPOPT iterations and the optimum reached
from it with the primal guess only (``guess=sol``) and with its multipliers too
(``guess=sol, warm_start=True``), against the cold start from the problem's own guess.
"""

from __future__ import annotations

import ocp
from problems.quadrotor import Quadrotor

SOURCES = [("lgr", 30, 1), ("lgr", 20, 1), ("lg", 20, 1), ("hermite-simpson", 60, 1),
           ("trapezoidal", 100, 1), ("lgr", 6, 5)]


def main() -> None:
    q = Quadrotor()
    cold = ocp.solve(q, transcription="lg", nodes=30, verify=False)
    print(f"cold start (the problem's guess): {cold.stats['iterations']} IPOPT iterations, "
          f"J = {cold.objective:.8f}\n")
    print("| source | its of the source | guess=sol: its | J | guess=sol, warm_start=True: its | J |")
    print("|---|---|---|---|---|---|")
    for tr, n, k in SOURCES:
        src = ocp.solve(q, transcription=tr, nodes=n, intervals=k, verify=False)
        p = ocp.solve(q, transcription="lg", nodes=30, guess=src, verify=False)
        w = ocp.solve(q, transcription="lg", nodes=30, guess=src, warm_start=True, verify=False)
        print(f"| {tr} {n} x {k} | {src.stats['iterations']} | {p.stats['iterations']} | {p.objective:.8f} "
              f"| {w.stats['iterations']} | {w.objective:.8f} |")


if __name__ == "__main__":
    main()
