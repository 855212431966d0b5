"""BLAS threads during IPOPT's solve: CasADi's OpenBLAS at its own setting against one thread.

Run: ``PYTHONPATH=. python benchmarks/blas_threads.py [--nodes 20] [--repeat 4]``.

The quadrotor (condition I), LG with ``--nodes`` points on one interval, solved by IPOPT with
``blas_threads=None`` (the library's setting: as many threads as cores) and ``blas_threads=1``,
alternating, in one process; prints the median wall and CPU time (``os.times``, all threads)
and the iterations of each (docs/benchmarks.md, "BLAS threads").
"""

from __future__ import annotations

import argparse
import os
import time
import warnings

import numpy as np

import ocp
from problems.quadrotor import Quadrotor


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nodes", type=int, default=20)
    ap.add_argument("--repeat", type=int, default=4)
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    method = dict(transcription="lg", nodes=a.nodes, solver="ipopt", verify=False)
    ocp.solve(Quadrotor(), **method)                     # warm-up: imports, plugin loading
    runs: dict = {None: [], 1: []}
    for _ in range(a.repeat):
        for threads in runs:
            c0, t0 = os.times(), time.perf_counter()
            sol = ocp.solve(Quadrotor(), blas_threads=threads, **method)
            wall, c1 = time.perf_counter() - t0, os.times()
            cpu = (c1.user - c0.user) + (c1.system - c0.system)
            runs[threads].append((wall, cpu, sol.stats["iterations"]))
    print("| blas_threads | wall median [s] | CPU median [s] | iterations |\n|---|---|---|---|")
    for threads, rows in runs.items():
        r = np.array(rows)
        print(f"| {threads} | {np.median(r[:, 0]):.3f} | {np.median(r[:, 1]):.3f} | "
              f"{sorted(set(int(i) for i in r[:, 2]))} |")


if __name__ == "__main__":
    main()
