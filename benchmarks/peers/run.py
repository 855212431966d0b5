"""Side-by-side comparison of ocpkit with rockit, pycollo and Dymos at matched accuracy.

Usage::

    python benchmarks/peers/run.py [--problems brachistochrone,quadrotor,double-integrator]
                                   [--libraries ocpkit,rockit,pycollo,dymos] [--repeat 3]
                                   [--out bench-out/peers]

(or ``make peers``).  For every problem and library, in its own subprocess
(one BLAS thread, the same for every library): import the library (timed
separately, excluded), then walk that library's mesh ladder (coarse to fine,
``LADDERS`` in its ``<library>_impl.py``) until the final time is within the
problem's tolerance of the converged optimum (``common.TOLERANCE``,
``common.REFERENCE``).  That first mesh is the library's *matched-accuracy*
method; its solve (setup + solve) is repeated and the fastest repeat is the
reported wall time.  Ratios are library / ocpkit, measured in this one run.
Writes ``peers.json`` and ``peers.md`` into ``--out``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import platform
import subprocess
import sys
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path[:0] = [str(HERE), str(ROOT)]

from common import PROBLEMS, REFERENCE, REFERENCE_NOTE, TOLERANCE, relative_error  # noqa: E402

LIBRARIES = ("ocpkit", "rockit", "pycollo", "dymos")


# ------------------------------------------------------------------ child: one library, one problem
def child(library: str, problem: str, repeat: int, max_repeat_s: float, partial: str | None = None) -> dict:
    out: dict = {"library": library, "problem": problem, "rungs": []}

    def save(**extra) -> None:   # progress for the parent, in case this process is killed at the limit
        if partial:
            Path(partial).write_text(json.dumps(dict(out, **extra), default=str))
    t0 = time.perf_counter()
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            import warnings

            warnings.simplefilter("ignore")
            mod = __import__(f"{library}_impl")
        out["import_time_s"] = time.perf_counter() - t0
        out["version"] = mod.version()
    except Exception as exc:  # noqa: BLE001 - recorded exactly
        out["status"] = "import failed"
        out["error"] = f"{type(exc).__name__}: {exc}"
        out["traceback"] = traceback.format_exc(limit=6)
        return out
    ref, tol = REFERENCE[problem], TOLERANCE[problem]
    matched = None
    for mesh in mod.LADDERS[problem]:
        save(running=list(mesh), running_since=time.time())
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                r = mod.solve(problem, tuple(mesh))
        except Exception as exc:  # noqa: BLE001
            out["rungs"].append({"mesh": list(mesh), "error": f"{type(exc).__name__}: {exc}"})
            continue
        r["mesh"] = list(mesh)
        r["tf_error"] = relative_error(r["tf"], ref)
        out["rungs"].append(r)
        if r["status"] == "optimal" and r["tf_error"] <= tol:
            matched = r
            break
    if matched is None:
        out["status"] = "tolerance not reached"
        ok = [r for r in out["rungs"] if "tf" in r]
        if ok:
            out["best"] = min(ok, key=lambda r: r["tf_error"])
        return out
    times = [matched["wall_time_s"]]
    spent = matched["wall_time_s"]
    while len(times) < repeat and spent < max_repeat_s:
        with contextlib.redirect_stdout(io.StringIO()):
            r = mod.solve(problem, tuple(matched["mesh"]))
        times.append(r["wall_time_s"])
        spent += r["wall_time_s"]
    out["status"] = "ok"
    out["matched"] = dict(matched, wall_time_s=min(times), wall_times_s=times)
    return out


# ------------------------------------------------------------------ parent
def _run_child(library: str, problem: str, args) -> dict:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1",
               PYTHONPATH=os.pathsep.join([str(ROOT), str(HERE)]))
    partial = Path(args.out) / f".partial-{library}-{problem}.json"
    partial.parent.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-W", "ignore", str(Path(__file__)), "--child", library, problem,
           "--repeat", str(args.repeat), "--max-repeat-s", str(args.max_repeat_s),
           "--partial", str(partial)]
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=args.timeout, env=env)
    except subprocess.TimeoutExpired:
        res = json.loads(partial.read_text()) if partial.exists() else {}
        running = res.get("running")
        since = res.get("running_since")
        res.update({"library": library, "problem": problem, "status": "timeout",
                    "error": f"no result within the {args.timeout:g} s limit"
                    + (f"; mesh {running} still solving after {time.time() - since:.0f} s"
                       if running and since else "")})
        partial.unlink(missing_ok=True)
        return res
    partial.unlink(missing_ok=True)
    line = next((ln for ln in reversed(p.stdout.splitlines()) if ln.startswith("{")), None)
    if p.returncode != 0 or line is None:
        return {"library": library, "problem": problem, "status": "crashed",
                "error": f"exit status {p.returncode}: {p.stderr[-1500:]}"}
    res = json.loads(line)
    res["process_time_s"] = time.perf_counter() - t0
    return res


def _ratio(a, b):
    return None if a is None or b in (None, 0) else a / b


def _fmt(v, f=".3g"):
    return "–" if v is None else format(v, f)


def report(results: list[dict], meta: dict) -> str:
    lines = ["# Peer comparison (one run)", "",
             f"- {meta['started']} UTC; machine: {meta['machine']}; {meta['cpus']} CPUs "
             f"(load average at start {meta['load']}); one BLAS thread per process",
             "- versions: " + ", ".join(f"{k} {v}" for k, v in meta["versions"].items()),
             "- rule: the first mesh of each library's ladder whose final time is within the tolerance of "
             "the converged optimum; wall time = setup + solve of that mesh (imports excluded), fastest of "
             f"up to {meta['repeat']} repeats; ratios are library / ocpkit.", ""]
    for prob in meta["problems"]:
        rows = [r for r in results if r["problem"] == prob]
        base = next((r.get("matched") for r in rows if r["library"] == "ocpkit"), None)
        lines += [f"## {prob}", "",
                  f"converged optimum tf* = {REFERENCE[prob]!r} ({REFERENCE_NOTE[prob]}); "
                  f"tolerance |tf - tf*| / tf* <= {TOLERANCE[prob]:g}", "",
                  "| library | method at matched accuracy | tf | rel. error | wall s | wall / ocpkit "
                  "| iterations (/ ocpkit) | NLP vars (/ ocpkit) | NLP cons (/ ocpkit) |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for r in rows:
            m = r.get("matched")
            lib = f"{r['library']} {r.get('version', '')}".strip()
            if m is None:
                best = r.get("best")
                why = r.get("error") or (
                    f"best rel. error {best['tf_error']:.2e} ({best['method']}, {best['wall_time_s']:.2f} s)"
                    if best else "")
                lines.append(f"| {lib} | **{r['status']}**: {why} | | | | | | | |")
                continue
            b = base or {}
            lines.append(
                f"| {lib} | {m['method']} | {m['tf']:.8f} | {m['tf_error']:.1e} | {m['wall_time_s']:.3f} | "
                f"{_fmt(_ratio(m['wall_time_s'], b.get('wall_time_s')), '.2f')} | "
                f"{m['iterations']} ({_fmt(_ratio(m['iterations'], b.get('iterations')), '.2f')}) | "
                f"{m['n_variables']} ({_fmt(_ratio(m['n_variables'], b.get('n_variables')), '.2f')}) | "
                f"{m['n_constraints']} ({_fmt(_ratio(m['n_constraints'], b.get('n_constraints')), '.2f')}) |")
        peers = [r["matched"]["wall_time_s"] for r in rows if r["library"] != "ocpkit" and r.get("matched")]
        if base and peers:
            fastest = min(peers)
            who = next(r["library"] for r in rows if r.get("matched") and r["library"] != "ocpkit"
                       and r["matched"]["wall_time_s"] == fastest)
            sp = fastest / base["wall_time_s"]
            verdict = ("meets" if sp >= 3 else "misses") + " the 3x goal"
            if sp < 1:
                verdict += f"; {who} wins"
            lines += ["", f"Fastest peer: {who}, {fastest:.3f} s; ocpkit {base['wall_time_s']:.3f} s: "
                          f"ocpkit is **{sp:.2f}x** faster ({verdict})."]
        lines.append("")
        lines.append("<details><summary>every mesh tried</summary>\n")
        for r in rows:
            for g in r.get("rungs", []):
                if "tf" in g:
                    lines.append(f"- {r['library']} {g['method']}: tf {g['tf']:.8f}, rel. error "
                                 f"{g['tf_error']:.1e}, {g['wall_time_s']:.3f} s, {g['iterations']} it, "
                                 f"{g['status']}")
                else:
                    lines.append(f"- {r['library']} mesh {g['mesh']}: {g['error']}")
        lines += ["", "</details>", ""]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", default=",".join(PROBLEMS))
    ap.add_argument("--libraries", default=",".join(LIBRARIES))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--max-repeat-s", type=float, default=30.0,
                    help="stop repeating once the repeats took this long")
    ap.add_argument("--timeout", type=float, default=1200.0, help="per library and problem (s)")
    ap.add_argument("--out", default=str(ROOT / "bench-out" / "peers"))
    ap.add_argument("--child", nargs=2, metavar=("LIBRARY", "PROBLEM"), help=argparse.SUPPRESS)
    ap.add_argument("--partial", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.child[0], args.child[1], args.repeat, args.max_repeat_s,
                               args.partial), default=str))
        return 0
    problems = [p for p in args.problems.split(",") if p]
    libraries = [lib for lib in args.libraries.split(",") if lib]
    if "ocpkit" not in libraries:
        libraries.insert(0, "ocpkit")
    started = time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime())
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    results = []
    for prob in problems:
        for lib in libraries:
            t = time.perf_counter()
            r = _run_child(lib, prob, args)
            results.append(r)
            m = r.get("matched")
            print(f"{prob:18s} {lib:8s} {r['status']:22s} "
                  + (f"{m['method']}: tf {m['tf']:.8f} (err {m['tf_error']:.1e}) {m['wall_time_s']:.3f} s"
                     if m else r.get("error", "")[:200]) + f"   [{time.perf_counter() - t:.0f} s]",
                  flush=True)
    versions = {"python": platform.python_version()}
    for r in results:
        if r.get("version"):
            versions[r["library"]] = r["version"]
    import casadi
    import numpy

    versions.update({"casadi": casadi.__version__, "numpy": numpy.__version__})
    meta = {"started": started, "machine": platform.platform(), "cpus": os.cpu_count(),
            "load": None if load is None else round(load, 1), "versions": versions,
            "repeat": args.repeat, "problems": problems, "libraries": libraries,
            "tolerance": TOLERANCE, "reference": REFERENCE}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "peers.json").write_text(json.dumps({"meta": meta, "results": results}, indent=1, default=str))
    md = report(results, meta)
    (out / "peers.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
