"""The launch-vehicle tables of docs/problems.md: transcriptions, mesh refinement, guesses.

Usage::

    PYTHONPATH=$PWD python benchmarks/launch_vehicle.py [--repeat 3] [--part fixed,refined,guesses]

* ``fixed``: LGR and LG (nodes x intervals per phase) and Hermite-Simpson and
  trapezoidal (intervals per phase) on uniform meshes;
* ``refined``: ``mesh_tolerance=1e-6`` from the default initial mesh, every transcription;
* ``guesses``: the shipped guess (the model flown with a pitch program) against
  the guesses of the sources: each phase constant at the launch state (phase 4
  at the target orbit's perigee), as the PSOPT and GPOPS-II examples do, and a
  latitude / longitude / altitude interpolation from the launch site to that
  perigee with the velocity interpolated linearly (the idea of YAPSS's guess).

The wall time is the fastest of ``--repeat`` solves of ``ocp.solve`` in this
process; the relative errors are against YAPSS's 7529.712287 and against the
converged value of this model (lgr 10 x 10 and lg 10 x 10 per phase agree to 4e-11).
Numbers are measured, never edited by hand.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import casadi  # noqa: E402
import numpy as np  # noqa: E402

import ocp  # noqa: E402
from problems.launch_vehicle import ORBIT, PHASES, LaunchVehicle, orbit_state  # noqa: E402

PUBLISHED = 7529.712287
#: lgr 10 x 10 per phase: 7529.7122959707, lg 10 x 10: 7529.7122960013 (this model, IPOPT tol 1e-8)
CONVERGED = 7529.712296

FIXED = [("lgr", 6, 1), ("lgr", 10, 1), ("lgr", 15, 1), ("lgr", 6, 2), ("lgr", 10, 2), ("lgr", 8, 4),
         ("lg", 6, 1), ("lg", 10, 1), ("lg", 15, 1), ("lg", 6, 2), ("lg", 10, 2), ("lg", 8, 4),
         ("hermite-simpson", None, 10), ("hermite-simpson", None, 20), ("hermite-simpson", None, 40),
         ("hermite-simpson", None, 80),
         ("trapezoidal", None, 10), ("trapezoidal", None, 20), ("trapezoidal", None, 40),
         ("trapezoidal", None, 80)]
REFINED = ["lgr", "lg", "hermite-simpson", "trapezoidal"]
GUESS_MESHES = [("lgr", 10, 2), ("lg", 10, 2), ("lgr", 4, 1), ("lg", 4, 1)]


def _pack(t, R, V, M, U):
    st = {s: R[j] for j, s in enumerate(("x", "y", "z"))}
    st.update({s: V[j] for j, s in enumerate(("vx", "vy", "vz"))})
    st["m"] = M
    return {"t": t, "states": st, "controls": {"ux": U[0], "uy": U[1], "uz": U[2]}}


def constant_guess(p: LaunchVehicle, n: int = 5) -> dict:
    """PSOPT / GPOPS-II style: phases 1-3 at the launch state, phase 4 at the target perigee."""
    r0, v0, _ = p.launch
    rf, vf = orbit_state(**ORBIT, nu=0.0)
    t, out = p.times, {}
    for k, name in enumerate(PHASES):
        r, v = (r0, v0) if k < 3 else (rf, vf)
        mi, mf = p.masses[name]
        out[name] = _pack(np.linspace(t[k], t[k + 1], n), np.tile(r[:, None], n), np.tile(v[:, None], n),
                          np.linspace(mi, mf, n), [np.ones(n), np.zeros(n), np.zeros(n)])
    out["stage2"]["tf"] = t[4]
    return out


def interpolated_guess(p: LaunchVehicle, n: int = 9) -> dict:
    """Latitude, longitude and altitude interpolated launch site -> target perigee, v linear."""
    r0, v0, _ = p.launch
    rf, vf = orbit_state(**ORBIT, nu=0.0)
    R0, Rf = np.linalg.norm(r0), np.linalg.norm(rf)
    la0, laf = math.asin(r0[2] / R0), math.asin(rf[2] / Rf)
    lo0, lof = math.atan2(r0[1], r0[0]), math.atan2(rf[1], rf[0])
    dlo = math.atan2(math.sin(lof - lo0), math.cos(lof - lo0))
    t, out = p.times, {}
    for k, name in enumerate(PHASES):
        tt = np.linspace(t[k], t[k + 1], n)
        s = tt / t[4]
        la, lo, rr = la0 + s * (laf - la0), lo0 + s * dlo, R0 + s * (Rf - R0)
        R = np.vstack([rr * np.cos(la) * np.cos(lo), rr * np.cos(la) * np.sin(lo), rr * np.sin(la)])
        mi, mf = p.masses[name]
        out[name] = _pack(tt, R, v0[:, None] + s * (vf - v0)[:, None], np.linspace(mi, mf, n),
                          [np.zeros(n), np.ones(n), np.zeros(n)])
    out["stage2"]["tf"] = t[4]
    return out


def _solve(repeat: int, **kw):
    best, sol = math.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        sol = ocp.solve(LaunchVehicle(), **kw)
        best = min(best, time.perf_counter() - t0)
    return sol, best


def _row(label, sol, wall, extra=""):
    m = sol.objective
    return (f"| {label} | {sol.status} | {m:.7f} | {(m - PUBLISHED) / PUBLISHED:.1e} | "
            f"{(m - CONVERGED) / CONVERGED:.1e} | {sol.final_time:.4f} | {sol.stats['iterations']} | "
            f"{sol.stats['n_variables']} x {sol.stats['n_constraints']} | {wall:.2f} |{extra}")


HEAD = ("| {} | status | m_f [kg] | rel. error vs 7529.712287 | vs converged | tf [s] | iterations | "
        "NLP size (variables x constraints) | wall time [s] |{}")


def fixed(repeat: int) -> None:
    print(HEAD.format("method (per phase)", ""))
    print("|---" * 9 + "|")
    for tr, n, k in FIXED:
        kw = {"transcription": tr, "intervals": k}
        if n is not None:
            kw["nodes"] = n
        sol, wall = _solve(repeat, **kw)
        print(_row(f"{tr} {k} x {n}" if n is not None else f"{tr} {k} segments", sol, wall), flush=True)


def refined(repeat: int) -> None:
    print(HEAD.format("transcription", " mesh iterations | final nodes | max error | stop |"))
    print("|---" * 13 + "|")
    for tr in REFINED:
        sol, wall = _solve(repeat, transcription=tr, mesh_tolerance=1e-6)
        s = sol.stats
        iters = sum(h["nlp_iterations"] for h in sol.mesh_history)
        sol.stats["iterations"] = iters           # the table shows all NLP iterations of the loop
        print(_row(tr, sol, wall, f" {s['mesh_iterations']} | {sol.mesh_history[-1]['nodes']} | "
                                  f"{s['mesh_max_error']:.1e} | {s['mesh_stop_reason']} |"), flush=True)


def guesses(repeat: int) -> None:
    p = LaunchVehicle()
    builders = {"shipped (pitch program)": None, "constant (PSOPT, GPOPS-II)": constant_guess,
                "interpolated (YAPSS idea)": interpolated_guess}
    print(HEAD.format("guess, method", ""))
    print("|---" * 9 + "|")
    for tr, n, k in GUESS_MESHES:
        for label, build in builders.items():
            kw = {"transcription": tr, "nodes": n, "intervals": k}
            if build is not None:
                kw["guess"] = build(p)
            sol, wall = _solve(repeat, **kw)
            print(_row(f"{label}, {tr} {k} x {n}", sol, wall), flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--part", default="fixed,refined,guesses")
    args = ap.parse_args(argv)
    print(f"Measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} on {platform.node()} "
          f"({platform.machine()}, {os.cpu_count()} cores), Python {platform.python_version()}, "
          f"CasADi {casadi.__version__} (IPOPT + MUMPS), best of {args.repeat}.\n")
    for part in args.part.split(","):
        {"fixed": fixed, "refined": refined, "guesses": guesses}[part](args.repeat)
        print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
