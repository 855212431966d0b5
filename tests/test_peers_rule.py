"""The peer comparison's matching rule and report (benchmarks/peers/), without the peer libraries."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

PEERS = Path(__file__).resolve().parents[1] / "benchmarks" / "peers"
sys.path.insert(0, str(PEERS))

import common  # noqa: E402
import run  # noqa: E402


def _rung(err, status="optimal", wall=1.0, rung=("h", 1)):
    ref = common.REFERENCE["miser3"]
    return {"value": ref * (1 + err), "rel_error": err, "status": status, "wall_time_s": wall,
            "cpu_time_s": 0.9 * wall,
            "iterations": 5, "n_variables": 10, "n_constraints": 5, "method": str(rung), "rung": list(rung)}


def test_a_pass_followed_by_a_failure_is_not_a_match():
    tol = common.TOLERANCE["miser3"]
    rungs = [_rung(10 * tol), _rung(tol / 2), _rung(2 * tol), _rung(tol / 3), _rung(tol / 4), _rung(tol / 5)]
    assert common.match_family(rungs, "miser3") == 3          # rung 1 passed by luck: rung 2 fails
    assert common.match_family(rungs[:2], "miser3") is None   # the finest rung alone is unconfirmed


def test_a_failed_solve_does_not_pass_even_when_close():
    tol = common.TOLERANCE["miser3"]
    rungs = [_rung(tol / 2, status="failed: Maximum_Iterations_Exceeded"), _rung(tol / 2), _rung(tol / 2)]
    assert common.match_family(rungs, "miser3") == 1
    assert not common.passes({"status": "error", "error": "x"}, "miser3")


def test_finish_takes_the_cheapest_matched_family_and_reports_unconfirmed_passes():
    tol = common.TOLERANCE["miser3"]
    out = {"families": {"p": {"rungs": [], "matched": dict(_rung(tol / 2, wall=2.0), family="p")},
                        "h": {"rungs": [], "matched": dict(_rung(tol / 3, wall=0.5), family="h")}}}
    assert run.finish(out, "miser3")["matched"]["family"] == "h"
    out = {"families": {"h": {"rungs": [_rung(10 * tol, wall=0.1), _rung(tol / 2, wall=3.0)]}}}
    res = run.finish(out, "miser3")
    assert "matched" not in res and res["status"] == "tolerance not reached"
    assert res["unconfirmed"]["cpu_time_s"] == 0.9 * 3.0 and res["best"]["rel_error"] == tol / 2


def test_report_names_the_fastest_peer_and_the_ratio():
    tol = common.TOLERANCE["miser3"]
    res = [{"library": "ocpkit", "problem": "miser3", "version": "0",
            "matched": dict(_rung(tol / 2, wall=0.1), family="p"), "families": {}},
           {"library": "pycollo", "problem": "miser3", "version": "1",
            "matched": dict(_rung(tol / 2, wall=0.25), family="h"), "families": {}},
           {"library": "rockit", "problem": "miser3", "status": "timeout", "error": "killed", "families": {}}]
    meta = {"started": "now", "machine": "m", "cpus": 2, "load": 1.0, "load_end": 1.0, "versions": {},
            "repeat": 1, "timeout": 10.0, "problems": ["miser3"]}
    md = run.report(res, meta)
    assert "| miser3 | 1e-06 | 0.090 | pycollo | 0.225 | 2.50 | missed |" in md
    assert "**timeout**: killed" in md


@pytest.mark.parametrize("problem", common.PROBLEMS)
def test_every_problem_has_a_reference_tolerance_and_an_ocpkit_ladder(problem):
    import ocpkit_impl

    assert common.TOLERANCE[problem] == (1e-4 if problem == "quadrotor" else 1e-6)
    fams = ocpkit_impl.LADDERS[problem]
    assert fams and all(len(r) >= 4 for r in fams.values())


def test_ocpkit_solves_a_multiphase_rung_at_matched_accuracy():
    import ocpkit_impl

    r = ocpkit_impl.solve("miser3", ("fixed", None, 6, 1))
    assert r["status"] == "optimal"
    assert common.relative_error(r["value"], common.REFERENCE["miser3"]) < common.TOLERANCE["miser3"]
    assert r["n_variables"] > 0 and r["iterations"] > 0


def test_a_rung_gets_what_is_left_of_its_time_share_where_the_library_takes_a_limit():
    """run._quiet_solve passes ``time_limit`` to a library whose solve accepts it (ocpkit and
    rockit: IPOPT's max_wall_time) and calls one that does not (pycollo) without it."""
    import types

    seen = []

    def with_limit(problem, rung, tol=1e-8, time_limit=None):
        seen.append(time_limit)
        return {"value": common.REFERENCE[problem], "status": "optimal", "wall_time_s": 0.0}

    def without_limit(problem, rung, tol=1e-8):
        seen.append("none")
        return {"value": common.REFERENCE[problem], "status": "optimal", "wall_time_s": 0.0}

    run._quiet_solve(types.SimpleNamespace(solve=with_limit), "miser3", ("h", 1), 12.5)
    run._quiet_solve(types.SimpleNamespace(solve=without_limit), "miser3", ("h", 1), 12.5)
    run._quiet_solve(types.SimpleNamespace(solve=with_limit), "miser3", ("h", 1))
    assert seen == [12.5, "none", None]


def test_ocpkit_rung_stops_at_its_time_limit():
    import ocpkit_impl

    r = ocpkit_impl.solve("quadrotor", ("fixed", None, 4, 128), time_limit=0.5)
    assert r["status"] == "max_time"
