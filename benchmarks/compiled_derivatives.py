"""Compiled derivatives (IPOPT's option ``compiled``) against the structured SX functions.

Usage::

    PYTHONPATH=. python benchmarks/compiled_derivatives.py [--problems all|name,...] [--repeat 5]
        [--flags=-O1,-O2] [--mesh NODES,INTERVALS] [--json out.json]

For each problem of benchmarks/derivative_speed.py (its default method; the quadrotor at LG 30)
the NLP is built once and solved by the IPOPT backend (tol 1e-8, ``derivatives="structure"``,
one BLAS thread) in one prepared session per form: ``structured`` (the SX functions in CasADi's
virtual machine, the default) and ``compiled`` with each of ``--flags`` (a fresh cache folder
per flag, so every first solve compiles).  Each session's first solve builds it (and compiles);
then ``repeat`` re-solves from the same start, interleaved over the forms, are timed.  "Best
of" is each quantity's minimum over the repeats.

Reported: IPOPT's iterations and the objective of each form (they must agree), the time per
iteration of the re-solves, the time of one evaluation of the five functions IPOPT calls
(f, g, grad_f, jac_g, hess_lag at the start point, best of 20 x ``repeat``), the compile time
(generating the C code and compiling it), the set-up of a cache hit (hashing and loading), and
the break-even solves: compile time / (structured - compiled) solve time.
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
import warnings

import numpy as np

import ocp
from solvers.compiled import compiled_problem  # noqa: F401 - documented: what the compiled form calls
from solvers.ipopt import Ipopt, exact_derivatives, exact_problem
from solvers.threads import blas_threads

try:
    from derivative_speed import build
except ImportError:  # run as benchmarks/compiled_derivatives.py from the repository root
    import os
    import sys

    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from derivative_speed import build


def functions_time(fns: dict, nlp, repeat: int) -> float:
    """Seconds of one evaluation of the five functions at the start point (best of ``repeat`` x 20),
    called from one MX function (no Python between them)."""
    import casadi as ca

    x, p = ca.MX.sym("x", nlp.n), ca.MX.sym("p", nlp.n_p)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", nlp.m)
    outs = [fns["f"](x, p), fns["g"](x, p), *fns["grad_f"](x, p), *fns["jac_g"](x, p),
            fns["hess_lag"](x, p, lam_f, lam_g)]
    every = ca.Function("every", [x, p, lam_f, lam_g], outs)
    args = (nlp.x0, nlp.p_value if nlp.p_value is not None else np.zeros(nlp.n_p), 1.0, np.ones(nlp.m))
    best = math.inf
    with blas_threads(1):
        for _ in range(repeat):
            t = time.perf_counter()
            for _ in range(20):
                every(*args)
            best = min(best, (time.perf_counter() - t) / 20)
    return best


def structured_functions(nlp) -> dict:
    """The five functions of the structured form, as IPOPT gets them."""
    import casadi as ca

    pr = exact_problem(nlp)
    d = exact_derivatives(nlp)
    return {"f": ca.Function("f", [pr["x"], pr["p"]], [pr["f"]]), "g": ca.Function("g", [pr["x"], pr["p"]], [pr["g"]]),
            "grad_f": d["grad_f"], "jac_g": d["jac_g"], "hess_lag": d["hess_lag"]}


def backend_class(solver: str):
    """The backend class of ``--solver`` (``ipopt`` or ``sqp``)."""
    if solver == "sqp":
        from solvers.sqp.method import Sqp

        return Sqp
    return Ipopt


SOLVER = "ipopt"


def session(nlp, compiled, flags: str | None):
    """(prepared session of ``--solver``, its first result) of one form."""
    opts = {"tol": 1e-8, "derivatives": "structure"}
    if compiled:
        opts.update(compiled=True, compile_flags=flags)
    s = backend_class(SOLVER)(**opts).prepare(nlp)
    return s, s.solve(nlp)


def build_lg(name: str, nodes: int, intervals: int):
    """(nlp, label) of a library problem at LG ``nodes`` x ``intervals``."""
    from ocp.solve import resolve_transcription

    model = ocp.compile_problem(ocp.registry.get("problems", name)())
    return resolve_transcription("lg", nodes, intervals, None, {}).transcribe(model).nlp, f"lg {nodes} x {intervals}"


def run_problem(name: str, flags: list[str], repeat: int, mesh: tuple[int, int] | None = None) -> dict:
    nlp, label = build_lg(name, *mesh) if mesh else build(name)[::2]
    forms = {"structured": None, **{f: f for f in flags}}
    sessions, row = {}, {"problem": name, "method": label, "n": nlp.n, "m": nlp.m}
    for form, flag in forms.items():
        with tempfile.TemporaryDirectory(prefix="ocpkit-bench-cache-") as folder:
            import os

            os.environ["OCPKIT_CACHE"] = folder
            s, first = session(nlp, flag is not None, flag)
            st = first.stats
            row[f"compile_{form}"] = st.get("compile_time_s", 0.0)
            if SOLVER != "ipopt":       # the two columns are of IPOPT's five functions
                row[f"hit_setup_{form}"] = row[f"functions_{form}"] = math.nan
            elif flag is not None:
                t = time.perf_counter()
                hit = Ipopt(tol=1e-8, derivatives="structure", compiled=True, compile_flags=flag).compiled_plan(nlp)
                row[f"hit_setup_{form}"] = time.perf_counter() - t
                assert hit.compiled is not None and hit.compiled.cache_hit
                row[f"functions_{form}"] = functions_time(hit.compiled.functions, nlp, repeat)
            else:
                row[f"functions_{form}"] = functions_time(structured_functions(nlp), nlp, repeat)
        sessions[form] = s
        row[f"iterations_{form}"], row[f"objective_{form}"] = first.iterations, first.f
        row[f"status_{form}"] = first.status
    for form in flags:
        if (row[f"iterations_{form}"], row[f"status_{form}"]) != (row["iterations_structured"], row["status_structured"]):
            print(f"note: {name} {form}: {row[f'status_{form}']} in {row[f'iterations_{form}']} iterations, structured "
                  f"{row['status_structured']} in {row['iterations_structured']}")
    times: dict[str, list[float]] = {form: [] for form in forms}
    for _ in range(repeat):
        for form, s in sessions.items():
            r = s.solve(nlp)
            if r.iterations != row[f"iterations_{form}"] or r.f != row[f"objective_{form}"]:
                print(f"note: {name} {form}: a re-solve differs ({r.iterations} iterations, f {r.f!r})")
            times[form].append(r.solve_time)
    for form in forms:
        row[f"solve_{form}"] = min(times[form])
        row[f"per_iteration_{form}"] = row[f"solve_{form}"] / max(row[f"iterations_{form}"], 1)
    return row


def table(rows: list[dict], flags: list[str]) -> str:
    f0 = flags[0]
    head = ("| problem (method, n) | iterations structured / compiled | objective rel. diff. | per iteration "
            f"structured / compiled {f0} [ms] | ratio | functions structured / compiled {f0} [ms] | ratio | "
            f"compile {' / '.join(flags)} [s] | cache-hit set-up [s] | break-even solves |")
    out = [head, "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        s, c = r["per_iteration_structured"], r[f"per_iteration_{f0}"]
        saving = r["solve_structured"] - r[f"solve_{f0}"]
        even = f"{r[f'compile_{f0}'] / saving:.0f}" if saving > 0 else "never (no saving)"
        rel = abs(r[f"objective_{f0}"] - r["objective_structured"]) / max(abs(r["objective_structured"]), 1e-300)
        fs, fc = r["functions_structured"], r[f"functions_{f0}"]
        out.append(f"| {r['problem']} ({r['method']}, {r['n']}) | {r['iterations_structured']} / {r[f'iterations_{f0}']} | "
                   f"{rel:.1e} | {1e3 * s:.2f} / {1e3 * c:.2f} | {c / s:.2f} | {1e3 * fs:.3f} / {1e3 * fc:.3f} | "
                   f"{fc / fs:.2f} | {' / '.join(format(r['compile_' + f], '.2f') for f in flags)} | "
                   f"{r['hit_setup_' + f0]:.3f} | {even} |")
    return "\n".join(out)


def flag_table(rows: list[dict], flags: list[str]) -> str:
    out = ["| problem | " + " | ".join(f"{f}: compile [s] / functions [ms] / per iteration [ms]" for f in flags) + " |",
           "|---|" + "---|" * len(flags)]
    for r in rows:
        out.append(f"| {r['problem']} | " + " | ".join(
            f"{r[f'compile_{f}']:.2f} / {1e3 * r[f'functions_{f}']:.3f} / {1e3 * r[f'per_iteration_{f}']:.2f}"
            for f in flags) + " |")
    return "\n".join(out)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", default="all")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--flags", default="-O1", help="comma-separated compiler flags, the first in the main table")
    ap.add_argument("--mesh", default=None, help="NODES,INTERVALS: LG at this mesh instead of the default method")
    ap.add_argument("--solver", default="ipopt", choices=("ipopt", "sqp"),
                    help="the backend (with sqp the functions and cache-hit columns are not measured)")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    flags = a.flags.split(",")
    global SOLVER
    SOLVER = a.solver
    names = [n for n in ocp.registry.BUILTINS["problems"]
             if not isinstance(ocp.registry.get("problems", n)(), ocp.MultiPhaseProblem)] \
        if a.problems == "all" else a.problems.split(",")
    rows = []
    for name in names:
        mesh = tuple(int(v) for v in a.mesh.split(",")) if a.mesh else None
        rows.append(run_problem(name, flags, a.repeat, mesh))
        print(f"done {name}", flush=True)
    from ocp.bench.report import versions

    print(f"\ncommit {versions()['ocpkit_commit']}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
          f"best of {a.repeat} (each quantity its minimum), one BLAS thread\n")
    print(table(rows, flags))
    if len(flags) > 1:
        print("\n" + flag_table(rows, flags))
    if a.json:
        from ocp.files import write_json_atomic

        write_json_atomic(a.json, rows, indent=1)
    f0 = flags[0]
    big = sorted(rows, key=lambda r: -r["n"])[:5]
    ratios = [r[f"per_iteration_{f0}"] / r["per_iteration_structured"] for r in big]
    print(f"\nper-iteration ratio compiled / structured on the five largest ({', '.join(r['problem'] for r in big)}): "
          + ", ".join(f"{x:.2f}" for x in ratios))


if __name__ == "__main__":
    main()
