"""benchmarks/sqp_library_table.py: the docs table is computed from a bench results file."""

from __future__ import annotations

from benchmarks.sqp_library_table import table


def _case(problem, solver, status, it, wall, err):
    return {"problem": problem, "solver": solver, "status": status, "iterations": it, "wall_time_s": wall,
            "objective_error": err, "n_variables": 87, "n_constraints": 63}


def test_table_rows_ratios_and_timeouts():
    res = {"cases": [_case("brachistochrone", "ipopt", "optimal", 14, 0.05, 3.7e-12),
                     _case("brachistochrone", "sqp", "optimal", 7, 0.5, 1e-10),
                     _case("moon-lander", "ipopt", "optimal", 19, 0.08, 2e-6),
                     _case("moon-lander", "sqp", "timeout", None, None, None)]}
    lines = table(res, "sqp", 90).splitlines()
    assert lines[0].startswith("| problem (n, m) | sqp status")
    assert lines[2] == ("| brachistochrone (87, 63) | optimal | 1.0e-10 | 3.7e-12 | 7 | 14 | 0.50 | 0.50 | 0.050 "
                        "| 10 |")
    assert lines[3] == "| moon-lander (87, 63) | timeout (90 s) | - | 2.0e-06 | - | 19 | - | 90.00 | 0.080 | 1125 |"
