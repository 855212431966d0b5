"""The sqp-against-IPOPT table of docs/backends.md from an ``ocp bench`` results file.

Usage::

    ocp bench --problems <names> --transcriptions lg --solvers ipopt,sqp --nodes default \\
        --timeout 90 --jobs 1 --out DIR --no-figures
    python benchmarks/sqp_library_table.py DIR/results.json [--solver sqp] [--timeout 90]

One row per problem: the status of the compared solver, the relative errors of both against
the published optimum (the bench's ``objective_error``), the iteration counts and the wall
times (``wall_time_s``: the solve including the backend's set-up) with their ratios to IPOPT
from the same run.  A timed-out case has no iteration count (the bench kills the worker).
Numbers are read from the file, never edited by hand.
"""

from __future__ import annotations

import argparse
import json
from typing import Any


def _err(case: dict[str, Any]) -> str:
    v = case.get("objective_error")
    return "-" if v is None else f"{v:.1e}"


def table(results: dict[str, Any], solver: str = "sqp", timeout: float = 90.0) -> str:
    """The markdown table of ``solver`` against ``ipopt`` for every problem in ``results``."""
    by: dict[str, dict[str, dict[str, Any]]] = {}
    for c in results["cases"]:
        by.setdefault(c["problem"], {})[c["solver"]] = c
    lines = [f"| problem (n, m) | {solver} status | rel. error vs published ({solver}) | rel. error (IPOPT) | "
             f"{solver} iterations | IPOPT iterations | iter. ratio | {solver} wall [s] | IPOPT wall [s] | time ratio |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for name, cases in by.items():
        ref, s = cases.get("ipopt"), cases.get(solver)
        if ref is None or s is None:
            continue
        label = f"{name} ({ref.get('n_variables')}, {ref.get('n_constraints')})"
        t_ref = ref["wall_time_s"]
        if s["status"] == "timeout" or s.get("iterations") is None:
            lines.append(f"| {label} | {s['status']} ({timeout:g} s) | - | {_err(ref)} | - | {ref['iterations']} | - | "
                         f"{timeout:.2f} | {t_ref:.3f} | {timeout / t_ref:.0f} |")
            continue
        lines.append(f"| {label} | {s['status']} | {_err(s)} | {_err(ref)} | {s['iterations']} | {ref['iterations']} | "
                     f"{s['iterations'] / ref['iterations']:.2f} | {s['wall_time_s']:.2f} | {t_ref:.3f} | "
                     f"{s['wall_time_s'] / t_ref:.0f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", help="results.json written by `ocp bench --out DIR`")
    ap.add_argument("--solver", default="sqp", help="the solver compared with ipopt (default sqp)")
    ap.add_argument("--timeout", type=float, default=90.0, help="the bench's --timeout, for timed-out rows")
    a = ap.parse_args(argv)
    with open(a.results, encoding="utf-8") as fh:
        print(table(json.load(fh), a.solver, a.timeout))


if __name__ == "__main__":
    main()
