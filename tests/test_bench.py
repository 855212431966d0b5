"""Tests of ``ocp bench``: subprocess cases, time limits, crashes, parallel and Dask runs, compare.

The fixture problems live in tests/_bench_problems.py (registered at run time;
the workers import them by their ``module:qualname`` target).
"""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _bench_problems as bp  # noqa: E402

from ocp import registry  # noqa: E402
from ocp.bench import Selection, build_cases, compare, run_bench, run_cases  # noqa: E402
from ocp.bench.cases import PROFILES, incompatibility, parse_int_list, selection_from_profile  # noqa: E402
from ocp.cli import main as cli_main  # noqa: E402
from ocp.errors import MethodOptionError, UnknownNameError  # noqa: E402

TANH = 0.5 * math.tanh(1.0)


@pytest.fixture(scope="module", autouse=True)
def _fixtures():
    bp.register_all()
    yield


@pytest.fixture(scope="module")
def sequential(tmp_path_factory):
    """One sequential run of 4 good cases plus a hanging, a crashing and a raising one."""
    out = tmp_path_factory.mktemp("seq")
    sel = Selection(problems=["bench-lq", "bench-double-integrator", "bench-sleep", "bench-crash",
                              "bench-raise"],
                    transcriptions=["lg"], solvers=["ipopt"], nodes=[6, 12],
                    params={"bench-sleep": {"seconds": 300.0}})
    return run_bench(sel, out=str(out), timeout=6.0), out


def _by_id(res):
    return {c["id"]: c for c in res["cases"]}


def test_sequential_run_writes_json_csv_markdown_and_figures(sequential):
    res, out = sequential
    cases = _by_id(res)
    assert len(cases) == 10
    # The smooth LQ problem: the LG transcription reaches the Riccati optimum tanh(1)/2.
    for n in (6, 12):
        c = cases[f"bench-lq/lg/ipopt/n{n}xk1"]
        assert c["status"] == "optimal"
        assert c["objective"] == pytest.approx(TANH, rel=1e-8)
        assert c["objective_error"] < 1e-8 and c["within_tolerance"] is True
        assert c["n_variables"] > 0 and c["iterations"] > 0 and c["wall_time_s"] > 0
        assert c["process_time_s"] >= c["wall_time_s"]
    # Bang-bang: tf* = 2, the error shrinks with the nodes.
    d6, d12 = cases["bench-double-integrator/lg/ipopt/n6xk1"], cases["bench-double-integrator/lg/ipopt/n12xk1"]
    assert d6["success"] and d12["success"]
    assert d12["objective"] == pytest.approx(2.0, rel=2e-2)
    assert d12["objective_error"] == pytest.approx(abs(d12["objective"] - 2.0) / 2.0)
    assert d12["final_time_error"] == pytest.approx(d12["objective_error"])

    data = json.loads((out / "results.json").read_text())
    assert data["meta"]["versions"]["casadi"] and data["meta"]["versions"]["numpy"]
    assert data["meta"]["versions"]["python"] == ".".join(map(str, sys.version_info[:3]))
    assert data["meta"]["machine"]["cpu_count"] >= 1
    assert data["meta"]["options"]["timeout_s"] == 6.0
    assert len(data["cases"]) == 10
    rows = list(csv.DictReader(open(out / "results.csv")))
    assert len(rows) == 10
    lq = next(r for r in rows if r["id"] == "bench-lq/lg/ipopt/n12xk1")
    assert float(lq["objective"]) == pytest.approx(TANH, rel=1e-8)
    md = (out / "report.md").read_text()
    assert "## bench-lq" in md and "| lg | ipopt | 12 x 1 | optimal |" in md
    assert "casadi 3" in md and "CPUs" in md
    for fig in ("error_vs_nodes.png", "wall_time_vs_nodes.png"):
        assert (out / fig).stat().st_size > 1000
        assert f"]({fig})" in md


def test_hanging_case_is_ended_by_the_timeout_and_the_batch_goes_on(sequential):
    res, _ = sequential
    cases = _by_id(res)
    for n in (6, 12):
        c = cases[f"bench-sleep/lg/ipopt/n{n}xk1[seconds=300.0]"]
        assert c["status"] == "timeout" and c["success"] is False
        assert c["process_time_s"] >= 6.0        # killed at the limit, not before it (how long after:
        assert "6 s" in c["message"]             # benchmarks/time_limits.py)
    # the cases after the hanging ones ran
    assert cases["bench-double-integrator/lg/ipopt/n12xk1"]["success"]
    assert "timeout" in (_md := (Path(res["files"]["markdown"]).read_text())) and "crashed" in _md


def test_crashing_and_raising_cases_are_recorded(sequential):
    res, _ = sequential
    cases = _by_id(res)
    c = cases["bench-crash/lg/ipopt/n6xk1"]
    assert c["status"] == "crashed" and c["returncode"] == 3
    assert "exit status 3" in c["message"]
    e = cases["bench-raise/lg/ipopt/n6xk1"]
    assert e["status"] == "error"
    assert "deliberate failure in dynamics" in e["message"]


GOOD = Selection(problems=["bench-lq", "bench-double-integrator"], transcriptions=["lg"],
                 solvers=["ipopt"], nodes=[6, 12])


def _objectives(results):
    return {c["id"]: (c["status"], c.get("objective"), c.get("iterations")) for c in results}


def test_parallel_jobs_give_the_same_results(sequential):
    res, _ = sequential
    cases, _, _ = build_cases(GOOD)
    par = run_cases(cases, timeout=60.0, jobs=2, progress=False)
    assert [c["id"] for c in par] == [c["id"] for c in cases]   # order of the cases, not of completion
    seq = {k: v for k, v in _objectives(res["cases"]).items() if k in {c["id"] for c in cases}}
    assert _objectives(par) == seq


def test_dask_local_cluster_gives_the_same_results(sequential):
    import distributed
    res, _ = sequential
    cases, _, _ = build_cases(GOOD)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            viaclient = run_cases(cases, timeout=60.0, scheduler=client, progress=False)
        viaaddress = run_cases(cases[:1], timeout=60.0, scheduler=cluster.scheduler_address,
                               progress=False)
    seq = {k: v for k, v in _objectives(res["cases"]).items() if k in {c["id"] for c in cases}}
    assert _objectives(viaclient) == seq
    assert _objectives(viaaddress) == {cases[0]["id"]: seq[cases[0]["id"]]}


def test_compare_flags_slower_and_less_accurate_cases(sequential, tmp_path, capsys):
    res, out = sequential
    new = json.loads((out / "results.json").read_text())
    old = json.loads((out / "results.json").read_text())
    lq = next(c for c in new["cases"] if c["id"] == "bench-lq/lg/ipopt/n12xk1")
    di = next(c for c in new["cases"] if c["id"] == "bench-double-integrator/lg/ipopt/n12xk1")
    lq["wall_time_s"] = 3.0 * max(lq["wall_time_s"], 0.1)            # got 3x slower
    di["objective_error"] = 100.0 * di["objective_error"]            # got 100x less accurate
    findings = compare(old["cases"], new["cases"], slower=1.5, accuracy=10.0)
    kinds = {(f.id, f.kind) for f in findings}
    assert ("bench-lq/lg/ipopt/n12xk1", "slower") in kinds
    assert ("bench-double-integrator/lg/ipopt/n12xk1", "less accurate") in kinds
    assert len(kinds) == 2
    assert compare(old["cases"], old["cases"]) == []
    (tmp_path / "new.json").write_text(json.dumps(new))
    rc = cli_main(["bench", "--compare", str(out / "results.json"), "--against",
                   str(tmp_path / "new.json"), "--fail-on-regression"])
    text = capsys.readouterr().out
    assert rc == 1
    assert "slower" in text and "bench-lq/lg/ipopt/n12xk1" in text and "less accurate" in text


class PickyLG(registry.get("transcriptions", "lg")):
    name = "picky-lg"
    min_nodes = 8

    @classmethod
    def supports(cls, problem_cls):
        return problem_cls.name != "bench-double-integrator"


def test_case_selection_profiles_and_skips():
    sel = selection_from_profile("quick")
    cases, skipped, notes = build_cases(sel)
    names = {c["problem"] for c in cases}
    assert names == set(PROFILES["quick"].problems) & set(registry.available("problems"))
    assert "quadrotor" in names
    assert {c["transcription"] for c in cases} == set(registry.available("transcriptions"))
    missing = set(PROFILES["quick"].problems) - set(registry.available("problems"))
    assert len(notes) == len(missing)          # a missing problem is a note, not an error
    assert {c["nodes"] for c in cases if not c["default_method"]} <= {10, 20, 40}
    dm = registry.get("problems", "quadrotor")().default_method
    n_def = dm.nodes if dm else registry.get("transcriptions", "lg").default_nodes
    k_def = dm.intervals if dm else 1
    q = {(c["nodes"], c["intervals"]) for c in cases if c["problem"] == "quadrotor"
         and c["transcription"] == "lg"}
    assert q == {(n_def, k_def)} | {(n, k_def) for n in (10, 20, 40)}
    # 'default' resolves to the problem's recommended method (or the transcription's default)
    c, _, _ = build_cases(Selection(problems=["bench-lq"], transcriptions=["lg"], nodes=[None]))
    assert c[0]["nodes"] == registry.get("transcriptions", "lg").default_nodes
    # a problem's own recommended method (set per instance) is used for 'default'
    c, _, _ = build_cases(Selection(problems=["bench-lq-default"], transcriptions=["lg"], nodes=[None]))
    assert (c[0]["nodes"], c[0]["intervals"], c[0]["default_method"]) == (8, 2, True)
    # a combination an entry cannot do is skipped with the reason (PickyLG: module level, so that
    # a worker could import it; a class defined in a function is skipped as unimportable)
    registry.register("transcriptions", "picky-lg", PickyLG)
    try:
        cases, skipped, _ = build_cases(Selection(problems=["bench-lq", "bench-double-integrator"],
                                                  transcriptions=["picky-lg"], solvers=["ipopt"],
                                                  nodes=[4, 10]))
        assert [c["id"] for c in cases] == ["bench-lq/picky-lg/ipopt/n10xk1"]
        reasons = {s["case"]["id"]: s["reason"] for s in skipped}
        assert "needs nodes >= 8" in reasons["bench-lq/picky-lg/ipopt/n4xk1"]
        assert "does not support" in reasons["bench-double-integrator/picky-lg/ipopt/n10xk1"]
    finally:
        registry.entries("transcriptions").pop("picky-lg", None)
    assert incompatibility(bp.BenchLQ, PickyLG, type("QP", (), {"name": "qp", "problem_classes": ("qp",)}),
                           10).startswith("solver 'qp' solves only qp")
    with pytest.raises(MethodOptionError, match="whole numbers"):
        parse_int_list("10,x", "nodes")
    with pytest.raises(UnknownNameError, match="available"):
        build_cases(Selection(problems=["no-such-problem"], strict=True))


def test_cli_bench_list_and_usage_errors(capsys):
    assert cli_main(["bench", "--problems", "bench-lq", "--transcriptions", "lg",
                     "--solvers", "ipopt", "--nodes", "4,8", "--list"]) == 0
    out = capsys.readouterr().out
    assert "bench-lq/lg/ipopt/n4xk1" in out and "2 cases, 0 skipped" in out
    assert cli_main(["bench", "--problems", "nope", "--list"]) == 2
    assert "unknown problem 'nope'" in capsys.readouterr().err
    assert cli_main(["bench", "--nodes", "0", "--list"]) == 2


def test_cli_bench_runs_and_writes_its_report(tmp_path, capsys):
    out = tmp_path / "b"
    rc = cli_main(["bench", "--problems", "bench-lq", "--transcriptions", "lg", "--solvers", "ipopt",
                   "--nodes", "4", "--jobs", "2", "--quiet",
                   "--no-figures", "--option", "tol=1e-10", "--param", "bench-lq.weight=4",
                   "--out", str(out)])
    assert rc == 0
    data = json.loads((out / "results.json").read_text())
    (c,) = data["cases"]
    assert c["params"] == {"weight": 4} and c["options"] == {"tol": 1e-10}
    # weight w = 4: J* = sqrt(w) tanh(sqrt(w)) / 2 = tanh(2)
    assert c["published_optimum"] == pytest.approx(math.tanh(2.0), rel=1e-14)
    assert c["objective"] == pytest.approx(math.tanh(2.0), rel=1e-5)
    assert (out / "report.md").exists() and (out / "results.csv").exists()
    # `--nodes default` runs the problem's whole recommended method (here its option tol=1e-12);
    # the folder holds a finished run: replacing it takes --force
    rc = cli_main(["bench", "--problems", "bench-lq-default", "--transcriptions", "lg", "--solvers",
                   "ipopt", "--nodes", "default", "--quiet",
                   "--no-figures", "--out", str(out), "--force"])
    (c,) = json.loads((out / "results.json").read_text())["cases"]
    assert rc == 0 and c["default_method"] and (c["nodes"], c["intervals"]) == (8, 2)
    assert c["objective"] == pytest.approx(TANH, rel=1e-12)
    assert "8 x 2 (default)" in (out / "report.md").read_text()
