"""Quadrotor condition I with every transcription and IPOPT.

Prints final time, node counts, NLP size, status and the Hamiltonian at the
collocation points for LG and LGR (N points, one interval) and the
trapezoidal and Hermite-Simpson methods (K segments).  For this Mayer-form
minimum-time problem (Phi = tf) the constant Hamiltonian is
H = -dPhi/dtf = -1, so the check is |H + 1|; the quadrature-weighted mean of
H is -1 up to the NLP tolerance for every transcription (it is the tf
stationarity condition of the NLP).

    PYTHONPATH=$PWD python benchmarks/quadrotor_transcriptions.py \
        [--pseudospectral 30 60] [--segments 100 200 400]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ocp import registry
from ocp.model import compile_problem
from ocp.solve import resolve_solver
from problems.quadrotor import Quadrotor


def run(transcription: str, nodes: int):
    t = time.perf_counter()
    model = compile_problem(Quadrotor())
    tr = registry.get("transcriptions", transcription)(nodes=nodes)
    tp = tr.transcribe(model)
    res = resolve_solver("ipopt", {"print_level": 0, "max_iter": 3000}).solve(tp.nlp)
    s = tp.solution(res)
    wall = time.perf_counter() - t
    return s, tp, wall


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--pseudospectral", type=int, nargs="*", default=[30])
    ap.add_argument("--segments", type=int, nargs="*", default=[100, 200])
    ap.add_argument("--only", nargs="*", default=None)
    a = ap.parse_args()
    cases = [(tr, n) for tr in ("lg", "lgr") for n in a.pseudospectral]
    cases += [(tr, n) for tr in ("trapezoidal", "hermite-simpson") for n in a.segments]
    if a.only:
        cases = [c for c in cases if c[0] in a.only]
    print(f"{'transcription':16s} {'nodes':>5s} {'points':>6s} {'n_var':>6s} {'status':>8s} {'tf [s]':>12s} "
          f"{'iter':>5s} {'wall [s]':>8s} {'max|H+1|':>10s} {'wmean H+1':>10s}", flush=True)
    np.set_printoptions(precision=4, linewidth=140)
    for tr, n in cases:
        s, tp, wall = run(tr, n)
        H = s.hamiltonian()
        w = tp.quadrature / tp.quadrature.sum()
        dev = np.abs(H + 1.0)
        print(f"{tr:16s} {n:5d} {len(s.t):6d} {s.stats['n_variables']:6d} {s.status:>8s} {s.tf:12.6f} "
              f"{s.stats['iterations']:5d} {wall:8.2f} {dev.max():10.3e} {w @ H + 1.0:10.2e}", flush=True)
        if tr in ("lg", "lgr"):
            k = int(np.argmax(dev))
            u, X = s.control_values_colloc, s.state_values[s.colloc_index]
            at_u = (u <= 1e-4 * s.u_up) | (u >= (1 - 1e-4) * s.u_up)
            at_x = (X <= s.x_lo + 1e-4 * np.abs(s.x_lo)) | (X >= s.x_up - 1e-4 * np.abs(s.x_up))
            names = [nm for i, nm in enumerate(s.state_names) if at_x[:, i].any()]
            print(f"    H: min {H.min():.5f} max {H.max():.5f}, worst at t = {s.t_controls[k]:.3f} s; "
                  f"{100 * at_u.mean():.0f}% of rotor values at a bound; "
                  f"nodes with a state at its bound: {int(at_x.any(axis=1).sum())}/{len(H)} ({', '.join(names)})",
                  flush=True)
            print("    H + 1 =", H + 1.0, flush=True)


if __name__ == "__main__":
    main()
