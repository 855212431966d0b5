"""Objective error vs NLP size for the four transcriptions on the brachistochrone.

The brachistochrone to (2, 2) with g = 9.8 (benchmark-problems.md 2a) is
smooth and has the analytic optimum tf* = 0.8247591431566251 (cycloid).  For LG
and LGR the sweep is over the number of collocation points N (one interval),
for the trapezoidal and Hermite-Simpson methods over the number of segments K.
Writes ``docs/figures/convergence.png`` and prints the table and the fitted
orders of the low-order methods (slope of log error vs log h).

    PYTHONPATH=$PWD python benchmarks/convergence.py [--out docs/figures/convergence.png]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import ocp  # noqa: E402
from _transcription_problems import Brachistochrone  # noqa: E402

SWEEPS = {
    "lg": [2, 3, 4, 5, 6, 7, 8, 10, 12],
    "lgr": [2, 3, 4, 5, 6, 7, 8, 10, 12],
    "trapezoidal": [5, 10, 20, 40, 80, 160, 320, 640],
    "hermite-simpson": [2, 4, 8, 16, 32, 64, 128],
}
STYLE = {"lg": "o-", "lgr": "s-", "trapezoidal": "^-", "hermite-simpson": "d-"}


def sweep():
    rows = []
    for tr, sizes in SWEEPS.items():
        for n in sizes:
            s = ocp.solve(Brachistochrone(), transcription=tr, nodes=n, tol=1e-14,
                          print_level=0, max_iter=500, verify=False)
            err = abs(s.tf - Brachistochrone.J)
            rows.append((tr, n, s.stats["n_variables"], s.status, s.tf, err))
            print(f"{tr:16s} {n:5d} {s.stats['n_variables']:6d} {s.status:>10s} {s.tf:.15f} {err:.3e}", flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=str(ROOT / "docs" / "figures" / "convergence.png"))
    a = ap.parse_args()
    print(f"{'transcription':16s} {'nodes':>5s} {'n_var':>6s} {'status':>10s} {'tf':>17s} {'|tf - tf*|':>10s}")
    rows = sweep()
    for tr in ("trapezoidal", "hermite-simpson"):
        r = [x for x in rows if x[0] == tr and x[5] > 1e-12]
        K = np.array([x[1] for x in r], float)
        e = np.array([x[5] for x in r])
        p_all = np.polyfit(np.log(1 / K), np.log(e), 1)[0]
        p_fine = np.polyfit(np.log(1 / K[-4:]), np.log(e[-4:]), 1)[0]
        print(f"{tr}: fitted order {p_all:.2f} (all K), {p_fine:.2f} (4 finest K)")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.8))
    for tr in SWEEPS:
        r = [x for x in rows if x[0] == tr]
        nv = [x[2] for x in r]
        e = [max(x[5], 1e-16) for x in r]
        ax.loglog(nv, e, STYLE[tr], label=tr, ms=5)
    ax.set_xlabel("number of NLP variables")
    ax.set_ylabel("|tf - tf*|  (objective error)")
    ax.set_title("Brachistochrone (tf* = 0.8247591431566251): objective error vs NLP size")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(a.out, dpi=120)
    print("wrote", a.out)


if __name__ == "__main__":
    main()
