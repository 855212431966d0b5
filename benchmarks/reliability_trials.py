"""Every trial of the reliability review, run against this checkout, with what the user gets.

Run from the repository root::

    PYTHONPATH=. python benchmarks/reliability_trials.py [--quick] [--json OUT.json]

Each trial does what a new user or a fault injector did (a problem that IPOPT calls acceptable far
from a KKT point, Ctrl-C and SIGTERM during refinement and benchmarks, kill -9, a full disk and a
read-only mount -- real tmpfs mounts when the process may mount, injected errors otherwise --,
edited files, threads, bad arguments) and prints one markdown row: the trial, what happened
(measured now: exit codes, statuses, messages, seconds) and whether the property held.
``--quick`` leaves out the three long quadrotor refinements (about 3 minutes of the total).
docs/reliability.md holds the table of one run.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
import warnings
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TESTS = REPO / "tests"
sys.path[:0] = [str(REPO), str(TESTS)]
warnings.simplefilter("ignore")

import ocp  # noqa: E402

ROWS: list[dict] = []
#: the system temp folder of the processes started here (their TMPDIR): what is left there is theirs
BENCH_TMP = Path(tempfile.mkdtemp(prefix="ocpkit-trials-"))


def env(**extra) -> dict:
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), str(TESTS)]), "TMPDIR": str(BENCH_TMP), **extra}


def cli(*args, cwd=None, timeout=600, **kw) -> subprocess.CompletedProcess:
    """``ocp ARGS`` of this checkout (``-P``: the current folder is not on the path, as for the ``ocp``
    command itself)."""
    return subprocess.run([sys.executable, "-P", "-m", "ocp.cli", *args], cwd=cwd or REPO, env=kw.pop("env", env()),
                          capture_output=True, text=True, timeout=timeout, **kw)


def short(text: str, n: int = 150) -> str:
    text = " ".join(text.split())
    return text if len(text) <= n else text[: n - 3] + "..."


def one_line(r: subprocess.CompletedProcess) -> bool:
    return len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def row(trial: str, got: str, held: bool) -> None:
    ROWS.append({"trial": trial, "after": got, "outcome": "held" if held else "defect"})
    print(f"| {trial} | {got.replace('|', '/')} | {'held' if held else 'DEFECT'} |", flush=True)


# --------------------------------------------------------------------------------------
# success that is not
# --------------------------------------------------------------------------------------
def trial_acceptable() -> None:
    from _fault_problems import CartesianPendulum

    for n in (5, 6, 10):
        s = ocp.solve(CartesianPendulum(), transcription="lg", nodes=n, intervals=10, verify=False)
        native = s.stats["native_status"]
        held = native != "Solved_To_Acceptable_Level" or (s.success == (s.stats.get("kkt_dual", 1e99) <= 1e-6))
        row(f"Cartesian pendulum, four fixed final states, LG {n} x 10",
            f"IPOPT {native}; status {s.status}, success {s.success}, J = {s.objective:.6g}, final scaled dual "
            f"infeasibility {s.stats.get('kkt_dual', float('nan')):.3g}", held)


def trial_refinement_signals() -> None:
    for sig in (signal.SIGINT, signal.SIGTERM):
        with tempfile.TemporaryDirectory() as tmp:
            out, saved = Path(tmp) / "out.json", Path(tmp) / "s.json"
            proc = subprocess.Popen([sys.executable, "-m", "ocp.cli", "solve", "quadrotor", "--mesh-tol", "1e-6",
                                     "--json", str(out), "--save", str(saved)], cwd=REPO, env=env(),
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            time.sleep(12.0)
            proc.send_signal(sig)
            _, err = proc.communicate(timeout=300)
            data = json.loads(out.read_text()) if out.exists() else {}
            back = ocp.load_solution(saved) if saved.exists() else None
            held = proc.returncode == 1 and data.get("status") == "interrupted" and back is not None
            row(f"{signal.Signals(sig).name} 12 s into `ocp solve quadrotor --mesh-tol 1e-6 --json out.json --save s.json`",
                f"exit {proc.returncode}, --json status {data.get('status')!r}, success {data.get('success')}, "
                f"{len(data.get('mesh_history') or [])} mesh iterations listed; --save loads: "
                f"{back is not None} (tf {getattr(back, 'tf', float('nan')):.8g})", held)


def trial_mesh_cap() -> None:
    t0 = time.time()
    r = cli("solve", "quadrotor", "--mesh-tol", "1e-6", "--json", "-")
    data = json.loads(r.stdout) if r.stdout.strip().startswith("{") else {}
    worst = max((h["max_error"] for h in data.get("mesh_history") or []), default=float("nan"))
    last = (data.get("mesh_history") or [{}])[-1].get("max_error", float("nan"))
    row("`ocp solve quadrotor --mesh-tol 1e-6` (stops at the mesh-iteration cap)",
        f"exit {r.returncode}, status {data.get('status')!r}, success {data.get('success')}, last max interval "
        f"error {last:.3g} (worst {worst:.3g}), {time.time() - t0:.0f} s", r.returncode == 1
        and data.get("status") == "mesh_not_converged")


def trial_failed_objective() -> None:
    from _fault_problems import NaNAtStart

    s = ocp.solve(NaNAtStart(), nodes=10, verify=False)
    row("a failed solve (NaN derivative at the start; objective tf, guess 3)",
        f"status {s.status}, objective {s.objective:g}, tf {s.tf:g}", s.objective == s.tf)


# --------------------------------------------------------------------------------------
# checked files
# --------------------------------------------------------------------------------------
def trial_files() -> None:
    import dataclasses

    from ocp.files import with_checksum
    from problems.bryson_denham import BrysonDenham

    sol = ocp.solve(BrysonDenham())
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "s.json"
        sol.save(path)
        tight = BrysonDenham()
        x = tight.states[0]
        tight.states = [dataclasses.replace(x, upper=0.5 * x.upper), *tight.states[1:]]
        back = ocp.load_solution(path, problem=tight)
        stored, again = back.stored_verification["max_bound_violation"], back.verify()["max_bound_violation"]
        row("`load_solution(path, problem)` with a bound tightened (x <= l/2), then `verify()`",
            f"verify() recomputes: max_bound_violation {again:.3g} (stored in the file, as stored: {stored:.3g})",
            again > 100 * stored)
        try:
            ocp.load_solution(path, problem=ocp.registry.get("problems", "brachistochrone")())
            got, held = "loaded", False
        except ocp.OcpError as exc:
            got, held = short(str(exc).replace(tmp, "<dir>")), True
        row("`load_solution(path, problem=<another problem>)`", got, held)
        base = json.loads(path.read_text())
        edits = {"tf = NaN": lambda d: d.update(tf=float("nan")),
                 "a reversed time grid": lambda d: d["t"].update(__array__=d["t"]["__array__"][::-1]),
                 "status 'bogus'": lambda d: d.update(status="bogus"), "stats null": lambda d: d.update(stats=None)}
        for label, edit in edits.items():
            d = {k: v for k, v in json.loads(json.dumps(base)).items() if k != "checksum"}
            edit(d)
            path.write_text(json.dumps(with_checksum(d), allow_nan=True))       # checksum made to match
            try:
                ocp.load_solution(path)
                got, held = "loaded", False
            except ocp.OcpError as exc:
                got, held = short(str(exc).replace(tmp, "<dir>")), True
            row(f"a solution file with {label}", got, held)
        text = json.dumps(base, allow_nan=True)
        path.write_text(text.replace(repr(base["objective_min"]), repr(base["objective_min"] + 1e-12), 1))
        try:
            ocp.load_solution(path)
            got, held = "loaded", False
        except ocp.OcpError as exc:
            got, held = short(str(exc).replace(tmp, "<dir>")), True
        row("a solution file with one digit changed", got, held)


# --------------------------------------------------------------------------------------
# links, names (built before this work; checked here)
# --------------------------------------------------------------------------------------
def trial_links() -> None:
    import casadi as ca

    class Stage(ocp.OptimalControlProblem):
        def __init__(self, name, mass):
            self.name = name
            self.states = [ocp.Variable("h", 0, 1e5), ocp.Variable("v", -1e4, 1e4), ocp.Variable(mass, 100, 2e4)]
            self.controls = [ocp.Variable("T", 0, 1e5)]
            self.tf = ocp.FreeTime(1, 200, 50)
            self.t0 = ocp.FreeTime(0, 200, 0) if name == "stage2" else 0.0
            self.initial = {"h": 0, "v": 0, mass: 10000} if name == "stage1" else {}

        def dynamics(self, x, u, t, p):
            return ca.vertcat(x[1], u[0] / x[2] - 9.81, -u[0] / 3000)

    stages = {"stage1": Stage("stage1", "m"), "stage2": Stage("stage2", "M")}
    for label, link in (("a link of phases whose mass is `m` in one, `M` in the other", {}),
                        ("`jump={'mass': -2000}` on a state called `m` (mapped to `M`)",
                         {"states": {"m": "M"}, "jump": {"mass": -2000.0}}),
                        ("`jump=-2000.0` (mapped)", {"states": {"m": "M"}, "jump": -2000.0})):
        try:
            mission = ocp.MultiPhaseProblem(phases=stages, links=[ocp.Link("stage1", "stage2", **link)])
            ocp.solve(mission, nodes=4, solver=__import__("bad_inputs").Tripwire())
            got, held = "accepted", False
        except ocp.OcpError as exc:
            got, held = f"{type(exc).__name__}: {short(str(exc), 120)}", True
        except Exception as exc:  # noqa: BLE001
            got, held = f"{type(exc).__name__}: {short(str(exc), 120)}", False
        row(label, got, held)


def trial_names() -> None:
    import casadi as ca

    class Hot(ocp.OptimalControlProblem):
        name = "hot"
        states = [ocp.Variable("T", 0, 1000), ocp.Variable("θ", -10, 10)]
        controls = [ocp.Variable("u", -1, 1)]
        initial = {"T": 300.0, "θ": 0.0}
        tf = 1.0

        def dynamics(self, x, u, t, p):
            return ca.vertcat(u[0], x.θ)

        def running_cost(self, x, u, t, p):
            return ca.sumsqr(x.T - 250)

    model = ocp.compile_problem(Hot())
    value = float(model.running_cost([1.0, 100.0], [0.0], 0.0, []))
    row("a state named `T` read as `x.T`, a state named `θ`",
        f"compiled; running cost at T = 1, θ = 100: {value:g} (the state T alone: (1 - 250)^2 = 62001)", value == 62001.0)


# --------------------------------------------------------------------------------------
# refinement with a backend instance; free mesh points at their bounds
# --------------------------------------------------------------------------------------
def trial_instance_refinement() -> None:
    from solvers.ipopt import Ipopt

    for label, kw in (("`ocp.solve(quadrotor, solver=Ipopt(), mesh_tolerance=1e-6)`",
                       {"solver": Ipopt(), "mesh_tolerance": 1e-6}),
                      ("quadrotor LG, mesh_tolerance=1e-4, mesh_options regularization 1e-4",
                       {"mesh_tolerance": 1e-4, "mesh_options": {"regularization": 1e-4}})):
        t0 = time.time()
        try:
            s = ocp.solve("quadrotor", transcription="lg", verify=False, **kw)
            got = (f"status {s.status}, {s.stats['mesh_iterations']} mesh iterations, tf {s.tf:.10g}, "
                   f"{time.time() - t0:.0f} s ({s.stats['mesh_stop_reason']})")
            held = True
        except Exception as exc:  # noqa: BLE001
            got, held = f"{type(exc).__name__}: {short(str(exc), 100)} after {time.time() - t0:.0f} s", False
        row(label, got, held)


# --------------------------------------------------------------------------------------
# benchmarks: journal, resume, lock, kills, temp folders, --param
# --------------------------------------------------------------------------------------
BENCH = textwrap.dedent("""
    import sys
    sys.path[:0] = [{repo!r}, {tests!r}]
    import _bench_problems
    _bench_problems.register_all()
    from ocp.cli import main
    sys.exit(main(sys.argv[1:]))
""").format(repo=str(REPO), tests=str(TESTS))


def bench_cmd(out, *extra, problems="bench-lq,bench-double-integrator,bench-sleep"):
    return [sys.executable, "-c", BENCH, "bench", "--problems", problems, "--transcriptions", "lg", "--solvers",
            "ipopt", "--nodes", "6", "--no-figures", "--quiet", "--timeout", "120", "--out", str(out), *extra]


def journal(out: Path) -> list[dict]:
    p = out / "journal.jsonl"
    return [json.loads(x) for x in p.read_text().splitlines()] if p.exists() else []


def wait(cond, timeout=120):
    t = time.time()
    while not cond():
        if time.time() - t > timeout:
            raise TimeoutError
        time.sleep(0.05)


def ocpbench_dirs() -> int:
    return len(list(BENCH_TMP.glob("ocpbench-*")))


def trial_bench() -> None:
    tmp_before = ocpbench_dirs()
    for how in ("SIGINT", "SIGTERM", "SIGKILL"):
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "b"
            proc = subprocess.Popen(bench_cmd(out), env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            wait(lambda: len(journal(out)) == 3)
            time.sleep(1.0)                     # the third (sleeping) case runs
            proc.send_signal(getattr(signal, how))
            _, err = proc.communicate(timeout=60)
            kept = len(journal(out)) - 1
            again = subprocess.run(bench_cmd(out), env=env(), capture_output=True, text=True, timeout=60)
            resumed = subprocess.run(bench_cmd(out, "--resume", "--param", "bench-sleep.seconds=0.01"), env=env(),
                                     capture_output=True, text=True, timeout=120)
            data = json.loads((out / "results.json").read_text()) if (out / "results.json").exists() else {}
            held = kept == 2 and again.returncode == 2 and resumed.returncode == 0 and \
                data.get("meta", {}).get("resumed_cases") == 2 and not (out / ".tmp").exists()
            row(f"{how} of `ocp bench` after 2 of 3 cases",
                f"exit {proc.returncode}; journal keeps {kept} finished cases; the same command again: exit "
                f"{again.returncode} ({short(again.stderr, 70)}); --resume: exit {resumed.returncode}, "
                f"{data.get('meta', {}).get('resumed_cases')} cases from the journal, {len(data.get('cases', []))} in "
                "results.json", held)
    row("temporary folders `ocpbench-*` in the system's temp folder after these runs",
        f"{ocpbench_dirs() - tmp_before} new (a run's case folders live in --out/.tmp, removed on every exit; "
        "after kill -9 the next run into the folder removes them)", ocpbench_dirs() == tmp_before)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "b"
        first = subprocess.Popen(bench_cmd(out, problems="bench-lq,bench-sleep"), env=env(),
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait(lambda: len(journal(out)) == 2)
        t0 = time.time()
        second = subprocess.run(bench_cmd(out, problems="bench-lq"), env=env(), capture_output=True, text=True)
        took = time.time() - t0
        first.send_signal(signal.SIGINT)
        first.communicate(timeout=60)
        row("a second `ocp bench` into the `--out` of a running one",
            f"exit {second.returncode} after {took:.1f} s: {short(second.stderr, 110)}",
            second.returncode == 2 and one_line(second))
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "b"
        subprocess.run(bench_cmd(out, problems="bench-lq"), env=env(), capture_output=True, timeout=120)
        again = subprocess.run(bench_cmd(out, problems="bench-lq"), env=env(), capture_output=True, text=True)
        forced = subprocess.run(bench_cmd(out, "--force", problems="bench-double-integrator"), env=env(),
                                capture_output=True, text=True, timeout=120)
        cases = json.loads((out / "results.json").read_text())["cases"]
        row("a re-run into a finished `--out`; then with --force",
            f"exit {again.returncode} ({short(again.stderr, 80)}); --force: exit {forced.returncode}, results.json "
            f"holds {[c['problem'] for c in cases]} only (old outputs removed first, results.json written last)",
            again.returncode == 2 and forced.returncode == 0 and [c["problem"] for c in cases] == ["bench-double-integrator"])
    r = cli("bench", "--problems", "brachistochrone", "--param", "nosuch.x=1", "--list")
    row("`ocp bench --param nosuch.x=1`", f"exit {r.returncode}: {short(r.stderr)}", r.returncode == 2 and one_line(r))


# --------------------------------------------------------------------------------------
# full disk, read-only mount, targets, /dev/full
# --------------------------------------------------------------------------------------
def mount(kind: str, where: Path) -> bool:
    opts = "ro,size=1m" if kind == "ro" else "size=64k"
    where.mkdir(parents=True, exist_ok=True)
    return subprocess.run(["mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(where)], capture_output=True).returncode == 0


def trial_disks() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        full = Path(tmp) / "full"
        if mount("full", full):
            try:
                r0 = cli("solve", "brachistochrone", "--json", str(full / "good.json"), "-q")
                subprocess.run(["dd", "if=/dev/zero", f"of={full / 'fill'}", "bs=1k", "count=200"], capture_output=True)
                r = cli("solve", "brachistochrone", "-n", "40", "--json", str(full / "good.json"), "--save",
                        str(full / "s.json"), "-q")
                ok = json.loads((full / "good.json").read_text())["status"] == "optimal"
                row("a full disk (64 kB tmpfs) under an earlier good `--json` file, `--json` and `--save` again",
                    f"exit {r0.returncode} then {r.returncode}: {short(r.stderr, 120)}; the earlier file is valid JSON: {ok}",
                    r.returncode == 2 and ok and len(r.stderr.strip().splitlines()) == 2)
            finally:
                subprocess.run(["umount", str(full)])
        else:
            row("a full disk", "not mounted here (no privilege): tests/test_fault_injection.py injects ENOSPC", True)
        ro = Path(tmp) / "ro"
        if mount("ro", ro):
            try:
                t0 = time.time()
                r = cli("solve", "quadrotor", "--json", str(ro / "out.json"))
                row("`--json` onto a read-only mount (quadrotor)",
                    f"exit {r.returncode} after {time.time() - t0:.1f} s, before the solve: {short(r.stderr, 120)}",
                    r.returncode == 2 and one_line(r))
            finally:
                subprocess.run(["umount", str(ro)])
        (Path(tmp) / "file").write_text("x")
        for label, args in (("`--json` to a directory", ["--json", tmp]), ("`--save` to a directory", ["--save", tmp]),
                            ("`--plot` onto a file", ["--plot", str(Path(tmp) / "file")]),
                            ("`--json /dev/full`", ["--json", "/dev/full"]),
                            ("`--save` under a file", ["--save", str(Path(tmp) / "file" / "s.json")])):
            r = cli("solve", "brachistochrone", "-q", *args)
            row(label, f"exit {r.returncode}: {short(r.stderr.replace(tmp, '<dir>'), 120)}", r.returncode == 2 and one_line(r))
        r = cli("bench", "--problems", "brachistochrone", "--nodes", "4", "-q", "--out", str(Path(tmp) / "file"))
        row("`ocp bench --out` onto a file", f"exit {r.returncode}: {short(r.stderr.replace(tmp, '<dir>'), 120)}",
            r.returncode == 2 and one_line(r))


def trial_threads() -> None:
    import threading

    names = ["brachistochrone", "bryson-denham", "double-integrator", "hypersensitive", "goddard"]
    expected = {n: ocp.solve(n, verify=False).objective for n in names}
    before, got = sys.stdout, {}
    threads = [threading.Thread(target=lambda n=n: got.__setitem__(n, ocp.solve(n, verify=False))) for n in names]
    [t.start() for t in threads]
    [t.join() for t in threads]
    same = all(got[n].objective == expected[n] for n in names)
    row("5 `ocp.solve` calls in threads at once",
        f"sys.stdout unchanged: {sys.stdout is before}; objectives as solved one by one: {same}; each log its own "
        f"solve: {all(got[n].log.count('EXIT:') == 1 for n in names)}", sys.stdout is before and same)


# --------------------------------------------------------------------------------------
# one line, exit 2
# --------------------------------------------------------------------------------------
def trial_one_liners() -> None:
    r = cli("solve", "brachistochrone", "--option", "tol=abc")
    row("`--option tol=abc`", f"exit {r.returncode}: {short(r.stderr)}", r.returncode == 2 and one_line(r))
    for address in ("bogus", "tcp://127.0.0.1:1", "tcp://10.255.255.1:8786"):
        t0 = time.time()
        r = cli("bench", "--problems", "brachistochrone", "--nodes", "4", "-q", "--scheduler", address, "--out",
                tempfile.mkdtemp())
        row(f"`--scheduler {address}`", f"exit {r.returncode} after {time.time() - t0:.1f} s: {short(r.stderr, 120)}",
            r.returncode == 2 and one_line(r) and time.time() - t0 < 15)
    with tempfile.TemporaryDirectory() as tmp:
        for label, text in (("a malformed `bench --compare` file", '{"cases": [{"id": 1}]}'),
                            ("a 100,000-deep JSON as `--compare`", "[" * 100_000 + "]" * 100_000)):
            p = Path(tmp) / "c.json"
            p.write_text(text)
            r = cli("bench", "--compare", str(p), "--against", str(p))
            row(label, f"exit {r.returncode}: {short(r.stderr.replace(tmp, '<dir>'))}", r.returncode == 2 and one_line(r))
        p.write_text("[" * 100_000 + "]" * 100_000)
        try:
            ocp.load_solution(p)
            got, held = "loaded", False
        except ocp.OcpError as exc:
            got, held = short(str(exc).replace(tmp, "<dir>")), True
        except RecursionError:
            got, held = "RecursionError", False
        row("`ocp.load_solution` of a 100,000-deep JSON", got, held)
    r = cli("solve", "quadrotor-waypoints", "-p", "speed_bound=0")
    row("a parameter `speed_bound=0`", f"exit {r.returncode}: {short(r.stderr)}", r.returncode == 2 and one_line(r))
    script = textwrap.dedent("""
        import casadi as ca, ocp, sys
        class Drag(ca.Callback):
            def __init__(self):
                ca.Callback.__init__(self); self.construct("drag", {"enable_fd": True})
            def get_n_in(self): return 1
            def get_n_out(self): return 1
            def eval(self, arg): raise ValueError("drag table lookup out of range")
        drag = Drag()
        class P(ocp.OptimalControlProblem):
            name = "cb-problem"
            states = [ocp.Variable("x", -10, 10), ocp.Variable("v", -10, 10)]
            controls = [ocp.Variable("u", -1, 1)]
            initial = {"x": 0.0, "v": 0.0}
            final = {"x": 1.0, "v": 0.0}
            tf = ocp.FreeTime(lower=0.5, upper=10.0, guess=3.0)
            def dynamics(self, x, u, t, p): return ca.vertcat(x[1], u[0] - drag(x[1]))
            def terminal_cost(self, t0, x0, tf, xf, p): return tf
    """)
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "cbp.py").write_text(script)
        r = cli("solve", "cbp.py:P", "-q", cwd=tmp, env=env())
        row("a `casadi.Callback` that raises (in the dynamics)", f"exit {r.returncode}: {short(r.stderr.splitlines()[-1] if r.stderr else '')}",
            r.returncode == 2 and "drag table lookup out of range" in r.stderr and "cb-problem" in r.stderr)
        (Path(tmp) / "t6.py").write_text((REPO / "tests" / "_fault_problems.py").read_text())
        plain = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
        plain["PYTHONPATH"] = str(REPO)
        r = cli("solve", "t6:NaNAtStart", "-q", cwd=tmp, env=plain)
        row("`ocp solve t6:Problem` without PYTHONPATH=.", f"exit {r.returncode}: {short(r.stderr, 200)}",
            r.returncode == 2 and "t6.py" in r.stderr)
        r = cli("solve", "./t6.py:CartesianPendulum", "-n", "6", "-k", "4", "-q", "--json", "-", cwd=tmp, env=plain)
        status = json.loads(r.stdout)["status"] if r.stdout.strip() else None
        row("`ocp solve ./t6.py:Problem` (a file path)", f"exit {r.returncode}, status {status}", status is not None)
    r = cli("solve", "--help")
    row("`ocp solve --help` names the forms", short(" ".join(line.strip() for line in r.stdout.splitlines()
                                                         if "module:Class" in line or "file.py" in line), 160),
        "module:Class" in r.stdout and "file.py:Class" in r.stdout)
    for label, args in (("10^6 LG intervals", ["-n", "10", "-k", "1000000"]),
                        ("10^6 trapezoidal nodes", ["-t", "trapezoidal", "-n", "1000000"])):
        t0 = time.time()
        r = cli("solve", "quadrotor", "-q", *args)
        row(label, f"exit {r.returncode} after {time.time() - t0:.1f} s: {short(r.stderr, 200)}",
            r.returncode == 2 and one_line(r))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="leave out the long quadrotor refinements")
    ap.add_argument("--json", help="write the rows as JSON")
    a = ap.parse_args()
    print("| trial | after (measured) | outcome |\n|---|---|---|")
    for trial in (trial_acceptable, trial_failed_objective, trial_files, trial_links, trial_names, trial_threads,
                  trial_one_liners, trial_disks, trial_bench) + (() if a.quick else
                                                                 (trial_refinement_signals, trial_mesh_cap,
                                                                  trial_instance_refinement)):
        try:
            trial()
        except Exception as exc:  # noqa: BLE001 - a trial that breaks is a row too
            row(trial.__name__, f"the trial raised {type(exc).__name__}: {short(str(exc))}", False)
    shutil.rmtree(BENCH_TMP, ignore_errors=True)
    if a.json:
        from ocp.files import write_json_atomic

        write_json_atomic(a.json, ROWS, indent=1)
    print(f"\n{sum(r['outcome'] == 'held' for r in ROWS)} held, {sum(r['outcome'] != 'held' for r in ROWS)} defects")


if __name__ == "__main__":
    main()
