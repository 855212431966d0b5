"""Solver failures end in a Solution with the right status and the last iterate, never a traceback."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import ocp
from analytic import Brachistochrone
from failing_problems import Infeasible, NaNDuringSolve


def test_infeasible():
    s = ocp.solve(Infeasible(), nodes=5)
    assert s.status == "infeasible" and not s.success
    assert np.all(np.isfinite(s.state_values))
    assert s.stats["max_nlp_violation"] > 0.1


def test_iteration_limit_keeps_last_iterate():
    s = ocp.solve(Brachistochrone(), nodes=10, max_iter=3)
    assert s.status == "max_iterations" and s.stats["iterations"] == 3
    assert np.all(np.isfinite(s.state_values)) and s.final_time > 0


def test_nan_during_the_solve():
    s = ocp.solve(NaNDuringSolve(), nodes=5)
    assert s.status == "numerical_error"
    assert np.all(np.isfinite(s.state_values))


def test_exception_in_user_callback():
    def cb(it, f, inf, extras):
        if it == 3:
            raise ValueError("user callback failed")
    s = ocp.solve(Brachistochrone(), nodes=10, progress=cb)
    assert s.status == "error"
    assert "ValueError: user callback failed" in s.message
    assert s.stats["iterations"] >= 3 and np.all(np.isfinite(s.state_values))


def test_keyboard_interrupt_in_callback():
    def cb(it, f, inf, extras):
        if it == 2:
            raise KeyboardInterrupt
    s = ocp.solve(Brachistochrone(), nodes=10, progress=cb)
    assert s.status == "interrupted"
    assert np.all(np.isfinite(s.state_values))


def test_sigint_during_solve_returns_interrupted_solution(tmp_path):
    """A real Ctrl-C (SIGINT) during IPOPT ends in a Solution with status 'interrupted'."""
    ready = tmp_path / "ready"
    script = textwrap.dedent(f"""
        import json, pathlib, time, numpy as np, ocp
        from problems.quadrotor import Quadrotor

        def slow(it, f, inf, extras):
            if it == 1:
                pathlib.Path({str(ready)!r}).write_text("1")
            time.sleep(0.2)  # so the signal surely arrives mid-solve

        s = ocp.solve(Quadrotor(), nodes=20, progress=slow)
        print(json.dumps({{"status": s.status, "finite": bool(np.all(np.isfinite(s.state_values))),
                          "iterations": s.stats["iterations"]}}))
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=os.getcwd())
    deadline = time.time() + 120
    while not ready.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert "Traceback" not in err
    data = json.loads(out.strip().splitlines()[-1])
    assert data["status"] == "interrupted" and data["finite"]
    assert data["iterations"] < 20


def test_cli_failure_exits_nonzero_with_json(tmp_path):
    out = tmp_path / "r.json"
    r = subprocess.run([sys.executable, "-m", "ocp.cli", "solve", "quadrotor", "--nodes", "10",
                        "--option", "max_iter=2", "--json", str(out), "--quiet"],
                       capture_output=True, text=True)
    assert r.returncode == 1
    assert r.stderr.strip().splitlines() == ["ocp: solve did not succeed: status max_iterations "
                                             "(Maximum_Iterations_Exceeded)"]
    assert json.loads(out.read_text())["status"] == "max_iterations"


def test_batch_of_20_with_3_broken_cases_completes():
    """17 good solves and 3 deliberately broken ones (infeasible, NaN, a raising callback):
    the batch completes and reports 17 successes and 3 clear failures."""
    from problems.bryson_denham import BrysonDenham

    def raising(it, f, inf, extras):
        if it == 2:
            raise RuntimeError("callback exploded")

    # the library problem with its default method (a mesh split at the contact points 3l, 1 - 3l)
    cases = [dict(problem=BrysonDenham(l=l)) for l in np.linspace(0.1, 0.16, 17)]
    cases.insert(5, dict(problem=Infeasible(), nodes=5))
    cases.insert(11, dict(problem=NaNDuringSolve(), nodes=5))
    cases.insert(17, dict(problem=Brachistochrone(), nodes=10, progress=raising))
    assert len(cases) == 20
    results = [ocp.solve(**c) for c in cases]
    ok = [r for r in results if r.success]
    bad = [r for r in results if not r.success]
    assert len(ok) == 17 and len(bad) == 3
    for r, case in zip(results, cases):
        if r.success:
            assert r.objective == pytest.approx(4 / (9 * case["problem"].l), rel=1e-6)
    assert [(r.problem_name, r.status) for r in bad] == [
        ("infeasible", "infeasible"), ("nan-during-solve", "numerical_error"),
        ("brachistochrone-2a", "error")]
    assert "RuntimeError: callback exploded" in bad[2].message
    assert all(np.all(np.isfinite(r.state_values)) for r in bad)


@pytest.mark.parametrize("solver", ["ipopt", "slsqp", "sqp", "pyomo", "scp"])
@pytest.mark.parametrize("exc", [ValueError("boom"), KeyboardInterrupt()], ids=["raises", "ctrl-c"])
def test_callback_exception_and_interrupt_on_every_backend(solver, exc):
    import warnings

    def cb(it, f, inf, extras):
        if it == 2:
            raise exc

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = ocp.solve(Brachistochrone(), nodes=8, solver=solver, progress=cb, verify=False)
    if isinstance(exc, KeyboardInterrupt):
        assert s.status == "interrupted"
    else:
        assert s.status == "error" and "ValueError: boom" in s.message
    assert s.stats["iterations"] >= 1          # the last iterate, not the initial point
    assert np.all(np.isfinite(s.state_values))


def test_ipopt_status_table_maps_every_native_code():
    """Restoration failure has no deterministic trigger here; its mapping is checked directly."""
    from ocp.nlp import STATUSES
    from solvers.ipopt import STATUS_MAP, map_status

    assert map_status("Restoration_Failed") == "numerical_error"
    assert map_status("Invalid_Number_Detected") == "numerical_error"
    assert map_status("Infeasible_Problem_Detected") == "infeasible"
    assert map_status("Something_New") == "error"          # unknown codes map to error
    assert set(STATUS_MAP.values()) <= set(STATUSES)
