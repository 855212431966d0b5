"""The comparison problems in ocpkit: ``ocp.solve`` on the registered library problems.

Every problem is ocpkit's library problem of the same name (``problems/``,
its own bounds, scaling and guess; the guess is also every peer's guess,
``common.guess``).  Methods: the problem's default transcription (LG for the
single-phase problems, LGR for the multi-phase ones) on

* ``"p"``: one interval with more nodes (smooth problems only),
* ``"h"``: more uniform intervals of 4 nodes (the hypersensitive problem:
  graded intervals, ``common.graded_mesh``, finer grading per rung),
* ``"h-lgr"`` / ``"h-lg"``: the same with the other pseudospectral transcription
  (every library gets one family of its alternative collocation scheme),
* ``"refine"``: ocpkit's mesh refinement (``mesh_tolerance``, its default
  switch-aware scheme) from 10 uniform intervals of 4 nodes -- the same start
  as pycollo's refinement -- with the tolerance falling by 10x per rung; the
  quadrotor with ``regularization=1e-4`` as docs/mesh-refinement.md
  recommends for its non-unique control arc.

IPOPT (ocpkit's default backend), tol 1e-8 (1e-8 is also what the peers'
IPOPT runs use).  Time: ``time.perf_counter`` around problem construction +
``ocp.solve`` (transcription, backend construction, solve; ``verify=False``).
"""

from __future__ import annotations

import time

import ocp
from common import HYPER, LIBRARY_NAME, MULTI_PHASE, graded_mesh

NAME = "ocpkit"

P_NODES = (4, 6, 8, 10, 12, 16, 20, 24, 30, 40, 50, 60)
H_INTERVALS = (1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64, 96, 128)
REFINE_TOLS = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)
#: graded meshes of the hypersensitive problem: (first interval, growth ratio), finer per rung
GRADINGS = ((2.0, 2.4), (1.0, 2.0), (0.5, 1.8), (0.25, 1.6), (0.15, 1.45), (0.1, 1.35), (0.07, 1.25),
            (0.05, 1.18), (0.04, 1.13), (0.03, 1.1))
#: rough problems: no one-interval p family
NONSMOOTH = ("double-integrator", "moon-lander", "goddard", "quadrotor")


def _ladders(problem: str) -> dict:
    """Families of rungs ``(kind, transcription, ...)``; ``None`` = the problem's default transcription."""
    alt = "lg" if problem in MULTI_PHASE else "lgr"        # the other pseudospectral scheme
    refine = [("refine", None, tol) for tol in REFINE_TOLS]
    if problem == "hypersensitive":
        return {"p": [("graded", None, n, 0.25, 1.6) for n in (3, 4, 5, 6, 8, 10, 12, 16)],
                "h": [("graded", None, 4, f, q) for f, q in GRADINGS],
                f"h-{alt}": [("graded", alt, 4, f, q) for f, q in GRADINGS], "refine": refine}
    fams = {} if problem in NONSMOOTH else {"p": [("fixed", None, n, 1) for n in P_NODES]}
    fams["h"] = [("fixed", None, 4, k) for k in H_INTERVALS]
    fams[f"h-{alt}"] = [("fixed", alt, 4, k) for k in H_INTERVALS]
    fams["refine"] = refine
    return fams


LADDERS = {prob: _ladders(prob) for prob in LIBRARY_NAME}


def version() -> str:
    return ocp.__version__


def solve(problem: str, rung: tuple, tol: float = 1e-8, time_limit: float | None = None) -> dict:
    kind = rung[0]
    t0 = time.perf_counter()
    prob = ocp.registry.get("problems", LIBRARY_NAME[problem])()
    tr = rung[1] or getattr(getattr(prob, "default_method", None), "transcription", None) or "lg"
    kw: dict = {"transcription": tr, "solver": "ipopt", "verify": False,
                "options": {"tol": tol, **({} if time_limit is None else {"max_wall_time": float(time_limit)})}}
    if kind == "refine":
        kw.update(nodes=4, intervals=10, mesh_tolerance=rung[2], max_mesh_iterations=30)
        if problem == "quadrotor":
            kw["mesh_options"] = {"regularization": 1e-4}
        what = f"{tr.upper()} mesh refinement to {rung[2]:g} from 10 x 4"
    elif kind == "graded":
        _, _, n, first, ratio = rung
        mesh = graded_mesh(HYPER["tf"], first, ratio)
        kw.update(nodes=n, mesh=mesh)
        what = f"{tr.upper()} {n} nodes x {len(mesh)} graded intervals (first {first:g}, ratio {ratio:g})"
    else:
        _, _, n, k = rung
        kw.update(nodes=n, intervals=k)
        what = f"{tr.upper()} {n} nodes x {k} interval(s)"
    sol = ocp.solve(prob, **kw)
    wall = time.perf_counter() - t0
    st = sol.stats
    out = {"value": float(sol.objective), "wall_time_s": wall,
           "iterations": int(st.get("mesh_total_iterations", st.get("iterations", 0)) or 0),
           "n_variables": int(st.get("n_variables", 0)), "n_constraints": int(st.get("n_constraints", 0)),
           "method": what + ", IPOPT", "status": sol.status}
    if kind == "refine":
        out["mesh_iterations"] = int(st.get("mesh_iterations", 0))
        out["method"] += (f" ({out['mesh_iterations']} meshes, "
                          + ("converged" if st.get("mesh_converged") else "not converged") + ")")
    return out
