"""The barrier mode of sqp (bounds="barrier") on the 14 library problems against IPOPT, one run:
status, iterations, wall time, relative error vs the published optimum (docs/backends.md table).

    PYTHONPATH=. .venv/bin/python benchmarks/sqp_barrier_library.py
"""
import time
import ocp
from ocp.solve import resolve_problem
probs = "brachistochrone,bryson-denham,double-integrator,hypersensitive,particle-steering,cart-pole,goddard,robot-arm,hang-glider,free-flying-robot,moon-lander,catalyst-mixing,orbit-raising,shuttle-reentry".split(",")
for p in probs:
    ref = resolve_problem(p).published_optimum
    row = [p]
    for solver, kw in (("ipopt", {}), ("sqp", {"bounds": "barrier", "max_wall_time": 120})):
        t = time.perf_counter()
        try:
            s = ocp.solve(p, solver=solver, verify=False, **kw)
            dt = time.perf_counter() - t
            err = abs(s.objective - ref) / max(1e-12, abs(ref)) if ref else float("nan")
            row += [solver, s.status, s.stats.get("iterations"), f"{dt:.2f}", f"{err:.1e}", f"{s.objective:.9g}"]
        except Exception as e:
            row += [solver, "EXC " + str(e)[:60]]
    print(" | ".join(str(c) for c in row), flush=True)
