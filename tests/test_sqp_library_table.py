"""benchmarks/sqp_library_table.py: the docs table is computed from the run's rows."""

from __future__ import annotations

from benchmarks.sqp_library_table import run, table


def _row(problem, its_s, wall_s, its_i, wall_i):
    return {"problem": problem, "n": 87, "m": 63, "ipopt_status": "optimal", "ipopt_iterations": its_i,
            "ipopt_wall_s": wall_i, "sqp_status": "optimal", "sqp_iterations": its_s, "sqp_wall_s": wall_s,
            "sqp_kkt": 1e-9, "objective_rel_diff": 2e-12, "ipopt_objective": 1.0, "sqp_objective": 1.0,
            "ratio": wall_s / wall_i}


def test_table_rows_ratios_and_summary():
    lines = table([_row("brachistochrone", 10, 0.2, 14, 0.1), _row("goddard", 20, 0.05, 16, 0.1)]).splitlines()
    assert lines[0].startswith("| problem (n, m) | sqp status | sqp KKT")
    assert lines[2] == ("| brachistochrone (87, 63) | optimal | 1.0e-09 | 2.0e-12 | 10 | 14 | 0.200 | 0.100 | 20.0 "
                        "| 7.1 | 2.00 |")
    assert lines[-1] == ("Time ratio sqp / IPOPT: geometric mean 1.00, largest 2.00; 2 of 2 sqp solves optimal.")


def test_run_solves_the_same_nlp_with_both_backends():
    rows = run(["double-integrator"], repeat=1)
    assert rows[0]["sqp_status"] == "optimal" and rows[0]["ipopt_status"] == "optimal"
    assert rows[0]["objective_rel_diff"] <= 1e-6
