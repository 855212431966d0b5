"""Benchmark output: ``results.json``, ``results.csv``, ``report.md`` and figures.

The JSON holds ``meta`` (versions, machine, options: what makes a run
reproducible), ``cases`` (one result per case) and ``skipped`` (combinations
an entry cannot do, with the reason).  The markdown report counts the solver
statuses and, beside them, the cases that met or missed their accuracy tier; it
has a summary table (each problem's default method and its node sweep), the
performance profiles of the methods compared (:mod:`ocp.bench.profiles`), one
table per problem with the provenance of its reference optimum, and the figures
``error_vs_nodes.png``, ``wall_time_vs_nodes.png`` and ``performance_profiles.png``.
"""

from __future__ import annotations

import csv
import datetime as _dt
import json
import math
import os
import platform
import subprocess
import sys
from pathlib import Path
from typing import Any, Sequence

from ..files import atomic_path, write_json_atomic, write_text_atomic
from .worker import RESULT_FIELDS

CASE_FIELDS = ("id", "problem", "transcription", "solver", "nodes", "intervals", "default_method", "mesh",
               "params", "options")
EXTRA_FIELDS = ("process_time_s", "worker_time_s")
SCHEMA = "ocpkit-bench/1"


def _version(mod: str) -> str | None:
    try:
        m = __import__(mod)
    except Exception:  # noqa: BLE001
        return None
    return str(getattr(m, "__version__", "unknown"))


def _git_commit() -> str | None:
    here = Path(__file__).resolve().parents[2]
    try:
        r = subprocess.run(["git", "-C", str(here), "rev-parse", "--short", "HEAD"],
                           capture_output=True, text=True, timeout=5)
        dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    if r.returncode != 0:
        return None
    return r.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def machine_info() -> dict[str, Any]:
    """Platform, processor and CPU count of this machine."""
    cpu = platform.processor() or ""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {"platform": platform.platform(), "machine": platform.machine(), "cpu": cpu,
            "cpu_count": os.cpu_count(), "python_implementation": platform.python_implementation()}


def versions() -> dict[str, Any]:
    """Versions of Python and the numerical stack (ocpkit with its git commit)."""
    import ocp

    out = {"python": platform.python_version(), "ocpkit": ocp.__version__, "ocpkit_commit": _git_commit()}
    for mod in ("casadi", "numpy", "scipy", "matplotlib", "dask", "distributed"):
        out[mod] = _version(mod)
    return out


def make_meta(options: dict[str, Any], started: float, finished: float) -> dict[str, Any]:
    return {
        "schema": SCHEMA,
        "started": _dt.datetime.fromtimestamp(started, _dt.timezone.utc).isoformat(timespec="seconds"),
        "duration_s": round(finished - started, 3),
        "command": " ".join([os.path.basename(sys.argv[0])] + sys.argv[1:]),
        "options": options, "versions": versions(), "machine": machine_info(),
    }


def write_json(path: Path, meta: dict, cases: Sequence[dict], skipped: Sequence[dict]) -> None:
    data = {"meta": meta, "cases": list(cases),
            "skipped": [{"id": s["case"]["id"], "reason": s["reason"]} for s in skipped]}
    write_json_atomic(path, data, indent=1, default=str)


#: the fields a case of a results.json must have (they identify it across runs)
CASE_KEY_FIELDS = ("problem", "transcription", "solver", "nodes", "intervals")


def load_json(path: str | os.PathLike) -> dict:
    """A bench run's ``results.json``, checked: a mapping with a list ``cases`` of cases that have
    the fields that identify them (:data:`CASE_KEY_FIELDS`); else :class:`ocp.SolutionFileError`."""
    from ..errors import SolutionFileError
    from ..files import read_json

    data = read_json(path, "bench results file")
    if not isinstance(data, dict) or not isinstance(data.get("cases"), list):
        raise SolutionFileError(f"{str(path)!r} is not an `ocp bench` results.json (no list 'cases')")
    for k, case in enumerate(data["cases"]):
        missing = [f for f in CASE_KEY_FIELDS if not isinstance(case, dict) or f not in case]
        if missing:
            raise SolutionFileError(f"{str(path)!r}: case {k} is not a bench case (no {', '.join(missing)})")
    return data


def write_csv(path: Path, cases: Sequence[dict]) -> None:
    cols = list(CASE_FIELDS) + list(RESULT_FIELDS) + list(EXTRA_FIELDS)
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for c in cases:
            row = []
            for k in cols:
                v = c.get(k)
                if isinstance(v, (dict, list)):
                    v = json.dumps(v, sort_keys=True) if v else ""
                row.append("" if v is None else v)
            w.writerow(row)


def _f(v: Any, fmt: str = ".3g") -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if not math.isfinite(v):
            return str(v)
        return format(v, fmt)
    return str(v)


def _table(rows: Sequence[dict]) -> list[str]:
    head = ("transcription", "solver", "nodes x intervals", "status", "objective", "rel. error",
            "tier ok", "t_f", "terminal err", "path viol.", "propagation err", "iter", "wall s",
            "NLP vars x cons")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        size = (f"{r.get('n_variables')} x {r.get('n_constraints')}"
                if r.get("n_variables") else "–")
        lines.append("| " + " | ".join([
            r["transcription"], r["solver"],
            f"{r.get('nodes')} x {r.get('intervals')}" + (" (default)" if r.get("default_method") else ""),
            str(r.get("status")), _f(r.get("objective"), ".10g"), _f(r.get("objective_error"), ".2e"),
            _f(r.get("within_tolerance")), _f(r.get("final_time"), ".8g"),
            _f(r.get("terminal_error"), ".1e"), _f(r.get("max_path_violation"), ".1e"),
            _f(r.get("propagation_error"), ".1e"), _f(r.get("iterations")),
            _f(r.get("wall_time_s"), ".3f"), size]) + " |")
    return lines


def tier_counts(cases: Sequence[dict]) -> dict[str, int]:
    """How many cases met their accuracy tier (``met``), succeeded but missed it (``missed``),
    did not succeed (``failed``), or have no reference to measure against (``no reference``)."""
    out = {"met": 0, "missed": 0, "failed": 0, "no reference": 0}
    for c in cases:
        if not c.get("success"):
            out["failed"] += 1
        elif c.get("within_tolerance") is None:
            out["no reference"] += 1
        else:
            out["met" if c["within_tolerance"] else "missed"] += 1
    return out


def _count_line(cases: Sequence[dict], skipped: Sequence[dict]) -> str:
    statuses: dict[str, int] = {}
    for c in cases:
        statuses[str(c.get("status"))] = statuses.get(str(c.get("status")), 0) + 1
    tiers = tier_counts(cases)
    return (f"{len(cases)} cases (status: {', '.join(f'{k} {n}' for k, n in sorted(statuses.items()))}; "
            f"accuracy tier: {tiers['met']} met, {tiers['missed']} missed"
            + (f", {tiers['no reference']} without a reference" if tiers["no reference"] else "")
            + (f", {tiers['failed']} not solved" if tiers["failed"] else "") + f"), {len(skipped)} skipped")


def _reference_line(rows: Sequence[dict]) -> str:
    r = next((r for r in rows if r.get("published_optimum") is not None), None)
    tol = next((r.get("tolerance") for r in rows if r.get("tolerance") is not None), None)
    if r is None:
        return f"no reference optimum, tolerance tier {_f(tol, '.0e')}"
    kind = r.get("reference_kind") or "unstated"
    return (f"reference J* = {_f(r['published_optimum'], '.12g')} ({kind}: {r.get('reference_source') or '–'}), "
            f"tolerance tier {_f(tol, '.0e')}")


def summary_table(cases: Sequence[dict]) -> list[str]:
    """Markdown: per problem (and settings) and method, the default method's nodes x intervals,
    relative error, tier and wall time, and the relative errors of the node sweep."""
    groups: dict[tuple, list[dict]] = {}
    for c in cases:
        key = (c["problem"], json.dumps(c.get("params") or {}, sort_keys=True), c["transcription"], c["solver"])
        groups.setdefault(key, []).append(c)
    nodes = sorted({c.get("nodes") for c in cases if not c.get("default_method") and c.get("nodes") is not None})
    head = ["problem", "method", "J*", "default method: nodes x intervals, rel. error, tier, wall s",
            "sweep: rel. error at " + " / ".join(str(n) for n in nodes) + " nodes per interval (intervals)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for (pname, params, tname, sname), rows in groups.items():
        label = pname + ("" if params == "{}" else f" {params}")
        ref = next((r.get("published_optimum") for r in rows if r.get("published_optimum") is not None), None)
        d = next((r for r in rows if r.get("default_method")), None)
        default = "–" if d is None else (
            f"{d.get('nodes')} x {d.get('intervals')}: {_err(d)}, {_f(d.get('within_tolerance'))}, "
            f"{_f(d.get('wall_time_s'), '.2f')}")
        k = next((r.get("intervals") for r in rows if not r.get("default_method")), None)
        by_n = {r.get("nodes"): r for r in rows if not r.get("default_method")}
        if d is not None and not d.get("mesh") and d.get("intervals") == k:
            by_n.setdefault(d.get("nodes"), d)        # the sweep ran it once, as the default method
        sweep = " / ".join(_err(by_n[n]) if n in by_n else "–" for n in nodes)
        lines.append(f"| {label} | {tname}/{sname} | {_f(ref, '.10g')} | {default} | {sweep} ({_f(k)}) |")
    return lines


def _err(case: dict) -> str:
    if not case.get("success"):
        return str(case.get("status"))
    return _f(case.get("objective_error"), ".1e")


def write_markdown(path: Path, meta: dict, cases: Sequence[dict], skipped: Sequence[dict],
                   figures: Sequence[str]) -> None:
    from .profiles import profile_table

    v, m, o = meta["versions"], meta["machine"], meta["options"]
    lines = [
        "# ocp bench report", "",
        f"- started {meta['started']} UTC, {meta['duration_s']:.1f} s, {_count_line(cases, skipped)}",
        f"- command: `{meta['command']}`",
        f"- options: `{json.dumps(o, sort_keys=True, default=str)}`",
        "- versions: " + ", ".join(f"{k} {val}" for k, val in v.items() if val is not None),
        f"- machine: {m['platform']}, {m['cpu']}, {m['cpu_count']} CPUs", "",
        "Objective error is relative, |J - J*| / |J*|, against the problem's reference optimum J* "
        "(in the problem's own sense; its kind -- published, analytic or recomputed -- and source head "
        "each problem's table); *tier ok* says whether it is within the problem's tolerance, its "
        "accuracy tier. "
        "Terminal error: largest violation of the boundary conditions; path violation: largest "
        "violation of path constraints and bounds at the nodes (relative to max(1, |bound|)); "
        "propagation error: the dynamics integrated under the control interpolant (DOP853) against "
        "the transcribed final state. Wall time is `sol.stats['wall_time_s']` (build + solve, "
        "imports excluded).", "",
        "## summary", "",
        *summary_table(cases), "",
    ]
    profiles = profile_table(cases)
    if profiles:
        lines += ["## performance profiles", "",
                  "Dolan-More profiles of the methods compared: rho(tau) is the fraction of the grid's "
                  "instances (problem, settings, nodes, intervals) a method solves within a factor tau "
                  "of the best method's wall time or iterations; a case that fails or misses its "
                  "accuracy tier counts as not solved (ocp/bench/profiles.py).", "", *profiles]
    for fig in figures:
        lines += [f"![{Path(fig).stem}]({Path(fig).name})", ""]
    by_problem: dict[str, list[dict]] = {}
    for c in cases:
        by_problem.setdefault(c["problem"], []).append(c)
    for pname, rows in by_problem.items():
        lines += [f"## {pname}", "",
                  _reference_line(rows) + (f", settings {rows[0]['params']}" if rows[0].get("params") else ""), ""]
        lines += _table(sorted(rows, key=lambda r: (r["transcription"], r["solver"],
                                                    r.get("nodes") or 0, r.get("intervals") or 0)))
        bad = [r for r in rows if r.get("status") in ("error", "timeout", "crashed")]
        for r in bad:
            lines.append(f"\n- `{r['id']}`: **{r['status']}**: {r.get('message', '')}")
        lines.append("")
    if skipped:
        lines += ["## skipped combinations", ""]
        lines += [f"- `{s['case']['id']}`: {s['reason']}" for s in skipped]
        lines.append("")
    write_text_atomic(path, "\n".join(lines) + "\n")


def write_figures(out: Path, cases: Sequence[dict]) -> list[str]:
    """Objective error and wall time against the total node count, per problem, one line per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [c for c in cases if c.get("success")]
    files = []
    for metric, fname, ylabel in (("objective_error", "error_vs_nodes.png", "relative objective error"),
                                  ("wall_time_s", "wall_time_vs_nodes.png", "wall time [s]")):
        problems = list(dict.fromkeys(c["problem"] for c in ok if c.get(metric) is not None))
        if not problems:
            continue
        n = len(problems)
        cols = min(3, n)
        rows = math.ceil(n / cols)
        fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.4 * rows), squeeze=False)
        drew = False
        for ax, pname in zip(axes.flat, problems):
            series: dict[str, list[tuple[int, float]]] = {}
            for c in ok:
                if c["problem"] != pname or c.get(metric) is None:
                    continue
                total = (c.get("nodes") or 0) * (c.get("intervals") or 1)
                if c.get("default_method"):
                    label = f"{c['transcription']}/{c['solver']} default method"
                else:
                    label = f"{c['transcription']}/{c['solver']}" + (
                        f" K={c['intervals']}" if len({x.get('intervals') for x in ok if x['problem'] == pname
                                                        and not x.get("default_method")}) > 1 else "")
                val = max(float(c[metric]), 1e-16)
                series.setdefault(label, []).append((total, val))
                if c.get("default_method") and not c.get("mesh"):   # also a point of the uniform sweep
                    series.setdefault(f"{c['transcription']}/{c['solver']}", []).append((total, val))
            for label, pts in sorted(series.items()):
                pts.sort()
                style = "*" if label.endswith("default method") else "o-"
                ax.plot([p[0] for p in pts], [p[1] for p in pts], style, label=label,
                        markersize=11 if style == "*" else 6)
                drew = True
            xs = [c.get("nodes") or 0 for c in ok if c["problem"] == pname]
            if xs and min(xs) > 0 and max(xs) / min(xs) >= 4:
                from matplotlib.ticker import NullFormatter, ScalarFormatter

                ax.set_xscale("log")
                ax.xaxis.set_major_formatter(ScalarFormatter())
                ax.xaxis.set_minor_formatter(NullFormatter())
                ax.set_xticks(sorted({(c.get("nodes") or 0) * (c.get("intervals") or 1)
                                      for c in ok if c["problem"] == pname}))
            ax.set_title(pname)
            ax.set_xlabel("collocation nodes (nodes x intervals)")
            ax.set_ylabel(ylabel)
            ax.set_yscale("log")
            ax.grid(True, which="both", alpha=0.3)
            if series:
                ax.legend(fontsize=7)
        for ax in list(axes.flat)[n:]:
            ax.set_visible(False)
        fig.tight_layout()
        if drew:
            p = out / fname
            with atomic_path(p) as tmp:
                fig.savefig(tmp, dpi=110, format="png")
            files.append(str(p))
        plt.close(fig)
    return files


def write_all(out: str | os.PathLike, meta: dict, cases: Sequence[dict], skipped: Sequence[dict],
              figures: bool = True) -> dict[str, str]:
    """Write every output into ``out``, each atomically, ``results.json`` last (it marks the run
    finished, :mod:`ocp.bench.journal`); returns name -> path."""
    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    paths = {"json": d / "results.json", "csv": d / "results.csv", "markdown": d / "report.md"}
    write_csv(paths["csv"], cases)
    figs = write_figures(d, cases) if figures else []
    if figures:
        from .profiles import draw_profiles

        drawn = draw_profiles(cases, str(d / "performance_profiles.png"))
        figs += [drawn] if drawn else []
    write_markdown(paths["markdown"], meta, cases, skipped, figs)
    write_json(paths["json"], meta, cases, skipped)       # last: a folder with results.json holds a finished run
    res = {k: str(v) for k, v in paths.items()}
    for f in figs:
        res[Path(f).stem] = f
    return res
