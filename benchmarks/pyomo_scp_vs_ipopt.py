"""Objective agreement, iterations and wall time of the ``pyomo`` and ``scp`` backends vs ``ipopt``.

Run: ``PYTHONPATH=$PWD python benchmarks/pyomo_scp_vs_ipopt.py``.  Every number
is measured in this one run (the same NLP, LG, 20 nodes); times are ratios to
IPOPT on the same NLP.  ``scp (warm)`` starts from IPOPT's solution perturbed
by 1 % (relative, seeded): the "reasonable initial guess" SCP needs.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from ocp.model import compile_problem  # noqa: E402
from problems.quadrotor import Quadrotor  # noqa: E402
from solvers.ipopt import Ipopt  # noqa: E402
from solvers.pyomo_backend import PyomoBackend  # noqa: E402
from solvers.scp import SCP  # noqa: E402
from test_backend_pyomo_scp import LQ, Brachistochrone, BrysonDenham  # noqa: E402
from transcriptions.lg import LG  # noqa: E402


def run(backend, nlp):
    t = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = backend.solve(nlp)
    return r, time.perf_counter() - t


def main(scp_iter: int = 300) -> None:
    rows = []
    for prob in (LQ(), Brachistochrone(), BrysonDenham(), Quadrotor()):
        nlp = LG(nodes=20).transcribe(compile_problem(prob)).nlp
        r0, t0 = run(Ipopt(), nlp)
        cases = [("pyomo", PyomoBackend(), nlp), ("scp", SCP(max_iter=scp_iter), nlp),
                 ("scp quadratic=auto", SCP(max_iter=scp_iter, quadratic="auto"), nlp)]
        if prob.name == "quadrotor":
            rng = np.random.default_rng(1)
            warm = dataclasses.replace(nlp, x0=r0.x * (1 + 1e-2 * rng.standard_normal(nlp.n)))
            cases.append(("scp (warm, 1 %)", SCP(max_iter=scp_iter), warm))
        rows.append((prob.name, "ipopt", r0.status, r0.f * nlp.f_scale, 0.0, r0.iterations, 1.0, t0, ""))
        for label, b, p in cases:
            r, t = run(b, p)
            rel = abs(r.f / r0.f - 1) if math.isfinite(r.f) else math.nan
            rows.append((prob.name, label, r.status, r.f * nlp.f_scale, rel, r.iterations,
                         t / t0, t, str(r.stats.get("pyomo_path", ""))))
    print("| problem | backend | status | objective | rel. diff. to ipopt | iterations | time / ipopt | time [s] | path |")
    print("|---|---|---|---|---|---|---|---|---|")
    for row in rows:
        print(f"| {row[0]} | {row[1]} | {row[2]} | {row[3]:.12g} | {row[4]:.2e} | {row[5]} | "
              f"{row[6]:.1f} | {row[7]:.2f} | {row[8]} |")


if __name__ == "__main__":
    main()
