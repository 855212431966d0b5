"""IPOPT's time per iteration on ocpkit's NLP against the same NLP expanded to SX, and set-up times.

Usage::

    python benchmarks/derivative_speed.py [--problems all|name,...] [--repeat 3] [--json out.json]

For each problem (its default method; the quadrotor at LG 30 nodes) the NLP is built once
(``set-up``: compile + transcribe) and solved by IPOPT (exact Hessian, tol 1e-8) in three forms,
interleaved ``repeat`` times (best of):

* ``ocpkit``: the NLP as the transcription builds it (MX skeleton around SX functions);
* ``expanded``: ``nlp.expanded()`` (the whole graph as SX), its expansion time reported apart;
* ``nlpsol-expand``: the ocpkit NLP with IPOPT's ``expand=True`` (CasADi expands at set-up).

Reported per form: the derivative set-up (``nlpsol`` construction), the solve, IPOPT's iterations
and the time per iteration; the ratio ocpkit / expanded of the time per iteration is the figure
issue #20 asks to bring within 1.1.
"""

from __future__ import annotations

import argparse
import json
import time
import warnings

import casadi as ca
import numpy as np

import ocp
from ocp.solve import default_method, resolve_transcription

OPTS = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-8,
        "ipopt.mu_strategy": "adaptive", "ipopt.max_iter": 3000}


def build(name: str):
    """(nlp, set-up seconds, method label) of a library problem's default method."""
    problem = ocp.registry.get("problems", name)()
    if name == "quadrotor":
        t, n, k, m, opts = "lg", 30, 1, None, {}
    else:
        t, n, k, m, opts = default_method(problem, None, None, None, None, None)
    t0 = time.perf_counter()
    model = ocp.compile_problem(problem)
    tp = resolve_transcription(t, n, k, m).transcribe(model)
    return tp.nlp, time.perf_counter() - t0, f"{t} {n} x {k if m is None else len(m)}"


def solve(x, f, g, nlp, extra=None) -> dict:
    t = time.perf_counter()
    S = ca.nlpsol("s", "ipopt", {"x": x, "f": f, "g": g}, {**OPTS, **(extra or {})})
    t_setup = time.perf_counter() - t
    t = time.perf_counter()
    S(x0=nlp.x0, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
    t_solve = time.perf_counter() - t
    st = S.stats()
    it = int(st["iter_count"])
    return {"setup": t_setup, "solve": t_solve, "iterations": it, "per_iteration": t_solve / max(it, 1),
            "status": st["return_status"]}


def run(names, repeat: int) -> list[dict]:
    rows = []
    for name in names:
        nlp, t_build, label = build(name)
        t = time.perf_counter()
        ex = nlp.expanded()
        t_expand = time.perf_counter() - t
        best: dict[str, dict] = {}
        for _ in range(repeat):
            for form, args, extra in (("ocpkit", (nlp.x, nlp.f, nlp.g), None),
                                      ("expanded", (ex.x, ex.f, ex.g), None),
                                      ("nlpsol-expand", (nlp.x, nlp.f, nlp.g), {"expand": True})):
                r = solve(*args, nlp, extra)
                if form not in best or r["solve"] + r["setup"] < best[form]["solve"] + best[form]["setup"]:
                    best[form] = r
        o, e = best["ocpkit"], best["expanded"]
        rows.append({"problem": name, "method": label, "n": nlp.n, "m": nlp.m, "build": t_build,
                     "expand": t_expand, **{f"{k}_{form}": v for form, r in best.items() for k, v in r.items()},
                     "ratio_per_iteration": o["per_iteration"] / e["per_iteration"]})
    return rows


def table(rows: list[dict]) -> str:
    out = ["| problem (method, n) | build [s] | expand [s] | nlpsol set-up ocpkit / expanded / expand=True [s] | "
           "iterations | per iteration ocpkit / expanded / expand=True [ms] | ratio ocpkit / expanded |",
           "|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(
            f"| {r['problem']} ({r['method']}, {r['n']}) | {r['build']:.3f} | {r['expand']:.3f} | "
            f"{r['setup_ocpkit']:.3f} / {r['setup_expanded']:.3f} / {r['setup_nlpsol-expand']:.3f} | "
            f"{r['iterations_ocpkit']} | {1e3 * r['per_iteration_ocpkit']:.2f} / {1e3 * r['per_iteration_expanded']:.2f}"
            f" / {1e3 * r['per_iteration_nlpsol-expand']:.2f} | {r['ratio_per_iteration']:.2f} |")
    return "\n".join(out)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", default="all")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    names = [n for n in ocp.registry.BUILTINS["problems"]
             if not isinstance(ocp.registry.get("problems", n)(), ocp.MultiPhaseProblem)] \
        if a.problems == "all" else a.problems.split(",")
    rows = run(names, a.repeat)
    print(table(rows))
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    ratios = np.array([r["ratio_per_iteration"] for r in rows])
    print(f"\nper-iteration ratio ocpkit / expanded: max {ratios.max():.2f}, geometric mean "
          f"{np.exp(np.log(ratios).mean()):.2f}")


if __name__ == "__main__":
    main()
