"""Fault injection: signals, kills, full disks, unwritable targets, damaged files, concurrent runs.

Each test does to ocpkit what a user's machine or a fault injector does (a real SIGINT/SIGTERM
at a chosen point of a refined solve or of a bench run, ``kill -9`` of a worker and of the bench,
an ``OSError(ENOSPC)`` or ``EROFS`` where a file is written, edited files, two benches into one
folder, solves in threads) and asserts what the user gets -- the status, the exit code, the one
line on standard error -- and that nothing written or solved before is lost.  The signals are
sent by the process to itself from hooks at exact points (an IPOPT iteration of a given mesh
iteration, the end of a mesh iteration), so every run hits the same point.  docs/reliability.md
lists the trials and their outcomes.
"""

from __future__ import annotations

import errno
import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import ocp
from _fault_problems import CartesianPendulum, NaNAtStart
from ocp.cli import main as cli_main

REPO = Path(__file__).resolve().parents[1]
TESTS = REPO / "tests"

# a refined solve under a signal: the process signals itself in IPOPT's 3rd iteration of mesh
# iteration AT ("nlp") or right after mesh iteration AT is recorded ("between"), then runs `ocp ...`
SIGNALLED_CLI = textwrap.dedent("""
    import os, signal, sys
    sys.path[:0] = [{repo!r}, {tests!r}]
    import ocp.refinement as R, solvers.ipopt as I
    sig, where, at = getattr(signal, sys.argv[1]), sys.argv[2], int(sys.argv[3])
    signal.signal(signal.SIGINT, signal.default_int_handler)  # as in a terminal (a background job inherits SIGINT ignored)
    mesh = [0]
    logged = R.log_iteration
    def hooked(h):
        logged(h)
        mesh[0] = h["iteration"] + 1
        if where == "between" and h["iteration"] == at:
            os.kill(os.getpid(), sig)
    R.log_iteration = hooked
    evaluate = I.IterationCallback.eval
    def evaluated(self, arg):
        if where == "nlp" and mesh[0] == at and self._it == 2:
            os.kill(os.getpid(), sig)
        return evaluate(self, arg)
    I.IterationCallback.eval = evaluated
    from ocp.cli import main
    sys.exit(main(sys.argv[4:]))
""").format(repo=str(REPO), tests=str(TESTS))

# `ocp bench` with the bench test problems registered (bench-lq, bench-sleep, ...)
BENCH_CLI = textwrap.dedent("""
    import signal, sys
    signal.signal(signal.SIGINT, signal.default_int_handler)  # as in a terminal (a background job inherits SIGINT ignored)
    sys.path[:0] = [{repo!r}, {tests!r}]
    import _bench_problems
    _bench_problems.register_all()
    from ocp.cli import main
    sys.exit(main(sys.argv[1:]))
""").format(repo=str(REPO), tests=str(TESTS))


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), str(TESTS)])}


# --------------------------------------------------------------------------------------
# signals during a refined solve (the CLI): interrupted, exit 1, the best solution written
# --------------------------------------------------------------------------------------
SIGNAL_CASES = [("SIGINT", "nlp", 2, True), ("SIGTERM", "nlp", 2, True), ("SIGINT", "between", 2, True),
                ("SIGTERM", "between", 2, True), ("SIGINT", "nlp", 0, True), ("SIGTERM", "nlp", 0, False)]


def test_signals_during_a_refined_solve_keep_the_best_solution(tmp_path):
    """Bryson-Denham refined to 1e-7 (7 mesh iterations uninterrupted) stopped by SIGINT or SIGTERM
    inside IPOPT (mesh iteration 2 or the first one) or between mesh iterations; a plain solve
    (no refinement) under SIGTERM.  Every run exits 1 with status ``interrupted``; ``--json`` and
    ``--save`` are written; the saved solution is the last solved mesh's (the interrupted NLP's
    mesh is in the history, its solution is not returned) and verifies."""
    from problems.bryson_denham import BrysonDenham

    runs = []
    for sig, where, at, refined in SIGNAL_CASES:
        folder = tmp_path / f"{sig}-{where}-{at}-{refined}"
        args = ["solve", "bryson-denham", "--json", str(folder / "r.json"), "--save", str(folder / "s.json"), "-q"]
        args += ["--mesh-tol", "1e-7"] if refined else []
        runs.append((sig, where, at, refined, folder, subprocess.Popen(
            [sys.executable, "-c", SIGNALLED_CLI, sig, where, str(at), *args], env=_env(),
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)))
    for sig, where, at, refined, folder, proc in runs:
        out, err = proc.communicate(timeout=180)
        label = f"{sig} {where} {at}"
        assert proc.returncode == 1, (label, err)
        assert "Traceback" not in err and "status interrupted" in err, (label, err)
        data = json.loads((folder / "r.json").read_text())
        assert data["status"] == "interrupted" and data["success"] is False, label
        sol = ocp.load_solution(folder / "s.json", problem=BrysonDenham())
        assert sol.status == "interrupted" and np.all(np.isfinite(sol.state_values)), label
        if not refined:
            assert data.get("mesh_history") is None and sol.stats["iterations"] <= 3, label
            continue
        hist = sol.mesh_history
        assert len(hist) == at + 1 == len(data["mesh_history"]), label
        if where == "nlp":
            assert hist[at]["status"] == "interrupted", label
            kept = at - 1 if at > 0 else at          # the last solved mesh, or the first (interrupted) one
        else:
            assert hist[at]["status"] == "optimal", label   # solved, then interrupted: it is kept
            kept = at
        assert sol.objective == hist[kept]["objective"], label
        assert sol.stats["mesh_stop_reason"].endswith(f"mesh iteration {kept}") or kept == at, label
        if hist[kept]["status"] == "optimal":
            assert sol.verify(refresh=True)["terminal_error"] < 1e-6, label


# --------------------------------------------------------------------------------------
# bench runs: journal, resume, lock, kills
# --------------------------------------------------------------------------------------
def _bench(out: Path, *extra: str, problems: str = "bench-lq,bench-double-integrator,bench-sleep") -> list[str]:
    return [sys.executable, "-c", BENCH_CLI, "bench", "--problems", problems, "--transcriptions", "lg",
            "--solvers", "ipopt", "--nodes", "6", "--no-figures", "--quiet", "--timeout", "120",
            "--out", str(out), *extra]


def _journal(out: Path) -> list[dict]:
    path = out / "journal.jsonl"
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _wait_for(predicate, proc=None, timeout: float = 120.0) -> None:
    deadline = time.time() + timeout
    while not predicate():
        assert time.time() < deadline, "timed out waiting"
        assert proc is None or proc.poll() is None, proc.communicate()
        time.sleep(0.05)


def _workers_in(out: Path) -> list[int]:
    """Pids of the bench workers whose case file is under ``out``."""
    pids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                cmd = (entry / "cmdline").read_bytes().decode(errors="replace")
            except OSError:
                continue
            if "ocp.bench.worker" in cmd and str(out) in cmd:
                pids.append(int(entry.name))
    return pids


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state not in ("Z", "X")


def test_sigint_during_a_bench_keeps_the_finished_cases_and_resume_runs_the_rest(tmp_path):
    out = tmp_path / "b"
    proc = subprocess.Popen(_bench(out), env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for(lambda: len(_journal(out)) == 3 and _workers_in(out), proc)   # header + 2 cases; bench-sleep runs
    sleeper = _workers_in(out)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "--resume continues the run" in err, err
    assert "Traceback" not in err
    finished = _journal(out)[1:]
    assert [e["result"]["problem"] for e in finished] == ["bench-lq", "bench-double-integrator"]
    assert all(e["result"]["status"] == "optimal" for e in finished)
    assert not (out / "results.json").exists() and not (out / ".tmp").exists()
    assert not any(_alive(p) for p in sleeper), [Path(f"/proc/{p}/cmdline").read_bytes() for p in sleeper]
    # the same command again is refused (the folder holds an unfinished run) ...
    r = subprocess.run(_bench(out), env=_env(), capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "holds an unfinished run" in r.stderr and "2 finished case(s)" in r.stderr
    # ... --resume runs only the case the journal lacks (here the sleeping problem made quick)
    r = subprocess.run(_bench(out, "--resume", "--param", "bench-sleep.seconds=0.01"), env=_env(),
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    data = json.loads((out / "results.json").read_text())
    assert data["meta"]["resumed_cases"] == 2 and len(data["cases"]) == 3
    for old, new in zip(finished, data["cases"]):        # the journal's results, not new solves
        assert new["wall_time_s"] == old["result"]["wall_time_s"] and new["objective"] == old["result"]["objective"]
    assert data["cases"][2]["status"] == "optimal"


def test_sigterm_of_a_bench_and_a_second_bench_into_its_folder(tmp_path):
    out = tmp_path / "b"
    proc = subprocess.Popen(_bench(out, problems="bench-lq,bench-sleep"), env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for(lambda: len(_journal(out)) == 2 and _workers_in(out), proc)
    # a second run into the busy folder is refused at once (the first run still holds it: the
    # second did not wait for the lock)
    rc = cli_main(["bench", "--problems", "bench-lq", "--solvers", "ipopt", "--transcriptions", "lg",
                   "--nodes", "4", "--quiet", "--out", str(out)])
    assert rc == 2 and proc.poll() is None
    assert (out / "journal.jsonl").exists() and len(_journal(out)) == 2    # nothing of the first run touched
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143 and "ocp: terminated (SIGTERM)" in err and "Traceback" not in err, err
    assert [e["result"]["problem"] for e in _journal(out)[1:]] == ["bench-lq"]
    assert not _workers_in(out)


def test_second_bench_into_a_busy_folder_says_who_holds_it(tmp_path, capsys):
    from ocp.bench.journal import BenchFolder

    holder = BenchFolder(tmp_path / "b").open()
    try:
        rc = cli_main(["bench", "--problems", "brachistochrone", "--solvers", "ipopt", "--transcriptions", "lg",
                       "--nodes", "4", "--quiet", "--out", str(tmp_path / "b")])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and f"pid {os.getpid()}" in err[0] and "in use by another" in err[0]
    finally:
        holder.close()


def test_kill_9_of_the_bench_kills_its_worker_and_resume_continues(tmp_path):
    out = tmp_path / "b"
    proc = subprocess.Popen(_bench(out, problems="bench-lq,bench-sleep"), env=_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _wait_for(lambda: len(_journal(out)) == 2 and _workers_in(out), proc)
    sleeper = _workers_in(out)
    proc.kill()
    proc.wait(timeout=30)
    _wait_for(lambda: not any(_alive(p) for p in sleeper), timeout=10)     # the worker died with it
    assert list((out / ".tmp").iterdir())                                  # its temporary folder was left ...
    r = subprocess.run(_bench(out, "--resume", "--param", "bench-sleep.seconds=0.01", problems="bench-lq,bench-sleep"),
                       env=_env(), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert not (out / ".tmp").exists()                                     # ... and the next run removed it
    data = json.loads((out / "results.json").read_text())
    assert [c["status"] for c in data["cases"]] == ["optimal", "optimal"] and data["meta"]["resumed_cases"] == 1


def test_kill_9_of_a_worker_costs_one_case(tmp_path):
    from ocp.bench import Selection, run_bench

    out = tmp_path / "b"
    sel = Selection(problems=["_fault_problems:KilledWorker", "_bench_problems:BenchLQ"], transcriptions=["lg"],
                    solvers=["ipopt"], nodes=[4])
    res = run_bench(sel, out=str(out), timeout=60.0, figures=False)
    killed, good = res["cases"]
    assert killed["status"] == "crashed" and "signal SIGKILL" in killed["message"]
    assert good["status"] == "optimal"
    assert [e["result"]["status"] for e in _journal(out)[1:]] == ["crashed", "optimal"]
    # a finished folder is not overwritten without --force
    with pytest.raises(ocp.OcpError, match="holds a finished run"):
        run_bench(sel, out=str(out), figures=False)
    assert json.loads((out / "results.json").read_text())["cases"][1]["objective"] == good["objective"]


def test_journal_line_cut_by_a_kill_is_dropped(tmp_path):
    from ocp.bench.journal import read_journal

    path = tmp_path / "journal.jsonl"
    path.write_text('{"journal": "ocpkit-bench-journal/1"}\n{"case_key": "a", "result": {"status": "optimal"}}\n'
                    '{"case_key": "b", "resu')
    assert list(read_journal(path)) == ["a"]
    assert path.read_text().endswith('"optimal"}}\n')          # the next line starts on its own


# --------------------------------------------------------------------------------------
# full disks, unwritable targets (one line, exit 2, earlier files intact)
# --------------------------------------------------------------------------------------
def _no_space(*args, **kwargs):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_full_disk_leaves_every_earlier_file_intact(tmp_path, monkeypatch, capsys):
    good_json, good_sol = tmp_path / "r.json", tmp_path / "s.json"
    assert cli_main(["solve", "brachistochrone", "-n", "8", "--json", str(good_json), "--save", str(good_sol), "-q"]) == 0
    before = good_json.read_bytes(), good_sol.read_bytes()
    monkeypatch.setattr(os, "fsync", _no_space)                   # the disk fills while the files are written
    rc = cli_main(["solve", "brachistochrone", "-n", "12", "--json", str(good_json), "--save", str(good_sol), "-q"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 2 and all("No space left on device" in e and "unchanged" in e for e in err)
    assert (good_json.read_bytes(), good_sol.read_bytes()) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json", "s.json"]    # no temporary file left
    # bench outputs: an earlier results.json survives a failed rewrite
    from ocp.bench.report import make_meta, write_all

    monkeypatch.undo()
    write_all(tmp_path / "b", make_meta({}, time.time(), time.time()), [], [], figures=False)
    old = (tmp_path / "b" / "results.json").read_bytes()
    monkeypatch.setattr(os, "fsync", _no_space)
    with pytest.raises(OSError):
        write_all(tmp_path / "b", make_meta({"run": 2}, time.time(), time.time()), [], [], figures=False)
    assert (tmp_path / "b" / "results.json").read_bytes() == old
    assert not [p for p in (tmp_path / "b").iterdir() if p.name.startswith(".")]


def test_unwritable_targets_fail_before_the_solve(tmp_path, monkeypatch, capsys):
    (tmp_path / "file").write_text("x")
    calls = []
    monkeypatch.setattr("ocp.cli.solved", lambda *a: calls.append(a))     # the solve must not start
    cases = [(["--json", str(tmp_path)], "is a folder"), (["--save", str(tmp_path)], "is a folder"),
             (["--plot", str(tmp_path / "file")], "is a file, not a folder"),
             (["--json", str(tmp_path / "file" / "r.json")], "cannot write --json")]
    for flags, words in cases:
        assert cli_main(["solve", "brachistochrone", "-q", *flags]) == 2, flags
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], (flags, err)
    assert cli_main(["bench", "--problems", "brachistochrone", "--nodes", "4", "-q", "--out", str(tmp_path / "file")]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err
    import tempfile

    def read_only(*a, **k):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS))

    monkeypatch.setattr(tempfile, "mkstemp", read_only)          # a read-only mount
    assert cli_main(["solve", "brachistochrone", "-q", "--json", str(tmp_path / "new.json")]) == 2
    assert "Read-only file system" in capsys.readouterr().err
    assert not calls and not (tmp_path / "new.json").exists()


def test_a_device_that_fails_to_write_is_one_line(tmp_path, capsys):
    if not os.path.exists("/dev/full"):      # Linux; elsewhere the same path as a full disk (above)
        return
    assert cli_main(["solve", "brachistochrone", "-n", "6", "-q", "--json", "/dev/full"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["ocp: error: cannot write --json '/dev/full': No space left on device"]


# --------------------------------------------------------------------------------------
# damaged, edited and mismatched files
# --------------------------------------------------------------------------------------
def _edited(path: Path, tmp_path: Path, name: str, change, keep_checksum: bool = True) -> Path:
    """A copy of the solution file with ``change(d)`` applied (checksum recomputed when asked, so
    the field checks, not the checksum, must find it)."""
    from ocp.files import with_checksum

    d = json.loads(path.read_text())
    d.pop("checksum")
    change(d)
    out = tmp_path / name
    out.write_text(json.dumps(with_checksum(d) if keep_checksum else d, allow_nan=True))
    return out


def test_damaged_and_edited_solution_files_are_refused(tmp_path):
    from problems.bryson_denham import BrysonDenham

    sol = ocp.solve(BrysonDenham(), nodes=8)
    path = tmp_path / "s.json"
    sol.save(path)
    text = path.read_text()
    (tmp_path / "cut.json").write_text(text[: len(text) // 3])
    digit = text.replace(repr(float(sol.objective_min)), repr(float(sol.objective_min) * (1 + 1e-9)), 1)
    assert digit != text
    (tmp_path / "digit.json").write_text(digit)
    (tmp_path / "deep.json").write_text("[" * 100_000 + "]" * 100_000)

    def nan_tf(d):
        d["tf"] = float("nan")

    def reversed_t(d):
        d["t"]["__array__"] = d["t"]["__array__"][::-1]

    def bogus(d):
        d["status"] = "bogus"

    def no_stats(d):
        d["stats"] = None

    def shape(d):
        d["state_values"]["shape"] = [d["state_values"]["shape"][0] - 1, 2]
        d["state_values"]["__array__"] = d["state_values"]["__array__"][:-1]

    def nan_state(d):
        d["state_values"]["__array__"][3][0] = float("nan")

    cases = [(tmp_path / "cut.json", "truncated or corrupt"), (tmp_path / "digit.json", "does not match its checksum"),
             (tmp_path / "deep.json", "nested too deeply"),
             (_edited(path, tmp_path, "nochk.json", lambda d: None, keep_checksum=False), "has no checksum"),
             (_edited(path, tmp_path, "tf.json", nan_tf), "'tf' is nan, not a finite number"),
             (_edited(path, tmp_path, "t.json", reversed_t), "'t' is not an increasing grid"),
             (_edited(path, tmp_path, "status.json", bogus), "'status' is 'bogus', not one of optimal"),
             (_edited(path, tmp_path, "stats.json", no_stats), "'stats' is NoneType, not a mapping"),
             (_edited(path, tmp_path, "shape.json", shape), "'state_values' has shape"),
             (_edited(path, tmp_path, "nan.json", nan_state), "'state_values' holds NaN")]
    for p, words in cases:
        with pytest.raises(ocp.SolutionFileError, match=words.replace("(", r"\(")):
            ocp.load_solution(p)
    assert ocp.load_solution(path).objective == sol.objective                 # the original still reads


def test_loaded_solution_is_checked_against_the_problem_and_verified_again(tmp_path):
    from problems.bryson_denham import BrysonDenham

    sol = ocp.solve(BrysonDenham(), nodes=8, intervals=2)
    path = tmp_path / "s.json"
    sol.save(path)
    with pytest.raises(ocp.SolutionFileError, match="solution of problem 'bryson-denham', but the problem given"):
        ocp.load_solution(path, problem=ocp.registry.get("problems", "brachistochrone")())
    stored = sol.verification["max_bound_violation"]
    import dataclasses

    tight = BrysonDenham()
    x = tight.states[0]
    tight.states = [dataclasses.replace(x, upper=0.5 * x.upper), *tight.states[1:]]   # x <= l/2: the file's x reaches l
    back = ocp.load_solution(path, problem=tight)
    assert back.stored_verification["max_bound_violation"] == stored and stored < 1e-3
    again = back.verify()                                       # recomputed with the problem given
    assert again["max_bound_violation"] > 0.9 * 0.5 * x.upper > 100 * stored
    with pytest.raises(ocp.errors.NotAttachedError, match="stored_verification"):
        ocp.load_solution(path).verify()


# --------------------------------------------------------------------------------------
# claims: success that is not, objectives of failed solves, threads
# --------------------------------------------------------------------------------------
def test_acceptable_far_from_a_kkt_point_is_not_a_success():
    sol = ocp.solve(CartesianPendulum(), transcription="lg", nodes=10, intervals=10, verify=False)
    assert sol.stats["native_status"] == "Solved_To_Acceptable_Level"
    assert sol.status == "not_converged" and not sol.success
    # the barrier rule's switch continues this solve under the monotone rule; it still stops far
    # from a KKT point (dual infeasibility 2.35 where IPOPT's adaptive rule alone leaves 1e5)
    assert sol.stats["kkt_dual"] > 100 * 1e-8 and "dual infeasibility" in sol.message and "100 x tol" in sol.message


def test_failed_solve_reports_the_objective_at_its_last_iterate():
    sol = ocp.solve(NaNAtStart(), nodes=10, verify=False)
    assert sol.status == "numerical_error" and sol.stats["iterations"] == 0
    assert sol.objective == sol.tf == 3.0                      # the guess of tf, not IPOPT's 0.0


def test_mesh_refinement_stopped_at_its_cap_exits_1_and_keeps_the_solution(tmp_path, capsys):
    out = tmp_path / "r.json"
    rc = cli_main(["solve", "bryson-denham", "--mesh-tol", "1e-9", "--max-mesh-iter", "2", "--json", str(out),
                   "--save", str(tmp_path / "s.json"), "-q"])
    data = json.loads(out.read_text())
    assert rc == 1 and data["status"] == "mesh_not_converged" and data["success"] is False
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0].startswith("ocp: warning: mesh refinement of 'bryson-denham' stopped after 2 mesh iteration(s)")
    assert err[1].startswith("ocp: solve did not succeed: status mesh_not_converged")
    sol = ocp.load_solution(tmp_path / "s.json")
    assert sol.stats["mesh_nlp_status"] == "optimal" and math.isfinite(sol.objective)


def test_solves_in_threads_keep_standard_output_and_their_own_logs(capfd):
    names = ["brachistochrone", "bryson-denham", "double-integrator", "hypersensitive"]
    expected = {n: ocp.solve(n, verify=False).objective for n in names}
    before, got = sys.stdout, {}

    def run(name):
        s = ocp.solve(name, verify=False)
        got[name] = (s.objective, s.log)

    threads = [threading.Thread(target=run, args=(n,)) for n in names for _ in range(2)]
    [t.start() for t in threads]
    [t.join() for t in threads]
    assert sys.stdout is before
    print("still visible")
    assert "still visible" in capfd.readouterr().out
    for n in names:
        objective, log = got[n]
        assert objective == expected[n]
        assert log.count("EXIT:") == 1 and "Optimal Solution Found" in log      # one solve's log each
