"""Benchmark output: ``results.json``, ``results.csv``, ``report.md`` and figures.

The JSON holds ``meta`` (versions, machine, options: what makes a run
reproducible), ``cases`` (one result per case) and ``skipped`` (combinations
an entry cannot do, with the reason).  The markdown report has one table per
problem and the figures ``error_vs_nodes.png`` and ``wall_time_vs_nodes.png``.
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
    path.write_text(json.dumps(data, indent=1, default=str) + "\n")


def load_json(path: str | os.PathLike) -> dict:
    from ..errors import SolutionFileError

    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise SolutionFileError(f"cannot read bench results {str(path)!r}: {exc}") from exc
    if not isinstance(data, dict) or "cases" not in data:
        raise SolutionFileError(f"{str(path)!r} is not an `ocp bench` results.json (no 'cases')")
    return data


def write_csv(path: Path, cases: Sequence[dict]) -> None:
    cols = list(CASE_FIELDS) + list(RESULT_FIELDS) + list(EXTRA_FIELDS)
    with open(path, "w", newline="") as fh:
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


def write_markdown(path: Path, meta: dict, cases: Sequence[dict], skipped: Sequence[dict],
                   figures: Sequence[str]) -> None:
    v, m, o = meta["versions"], meta["machine"], meta["options"]
    statuses: dict[str, int] = {}
    for c in cases:
        statuses[str(c.get("status"))] = statuses.get(str(c.get("status")), 0) + 1
    lines = [
        "# ocp bench report", "",
        f"- started {meta['started']} UTC, {meta['duration_s']:.1f} s, {len(cases)} cases "
        f"({', '.join(f'{k}: {n}' for k, n in sorted(statuses.items()))}), {len(skipped)} skipped",
        f"- command: `{meta['command']}`",
        f"- options: `{json.dumps(o, sort_keys=True, default=str)}`",
        "- versions: " + ", ".join(f"{k} {val}" for k, val in v.items() if val is not None),
        f"- machine: {m['platform']}, {m['cpu']}, {m['cpu_count']} CPUs", "",
        "Objective error is relative, |J - J*| / |J*|, against the problem's published optimum J* "
        "(in the problem's own sense); *tier ok* says whether it is within the problem's tolerance. "
        "Terminal error: largest violation of the boundary conditions; path violation: largest "
        "violation of path constraints and bounds at the nodes (relative to max(1, |bound|)); "
        "propagation error: the dynamics integrated under the control interpolant (DOP853) against "
        "the transcribed final state. Wall time is `sol.stats['wall_time_s']` (build + solve, "
        "imports excluded).", "",
    ]
    for fig in figures:
        lines += [f"![{Path(fig).stem}]({Path(fig).name})", ""]
    by_problem: dict[str, list[dict]] = {}
    for c in cases:
        by_problem.setdefault(c["problem"], []).append(c)
    for pname, rows in by_problem.items():
        ref = next((r.get("published_optimum") for r in rows if r.get("published_optimum") is not None), None)
        tol = next((r.get("tolerance") for r in rows if r.get("tolerance") is not None), None)
        lines += [f"## {pname}", "",
                  f"published optimum J* = {_f(ref, '.12g')}, tolerance tier {_f(tol, '.0e')}"
                  + (f", settings {rows[0]['params']}" if rows[0].get("params") else ""), ""]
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
    path.write_text("\n".join(lines) + "\n")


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
            fig.savefig(p, dpi=110)
            files.append(str(p))
        plt.close(fig)
    return files


def write_all(out: str | os.PathLike, meta: dict, cases: Sequence[dict], skipped: Sequence[dict],
              figures: bool = True) -> dict[str, str]:
    """Write every output into ``out``; returns name -> path."""
    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    paths = {"json": d / "results.json", "csv": d / "results.csv", "markdown": d / "report.md"}
    write_json(paths["json"], meta, cases, skipped)
    write_csv(paths["csv"], cases)
    figs = write_figures(d, cases) if figures else []
    write_markdown(paths["markdown"], meta, cases, skipped, figs)
    res = {k: str(v) for k, v in paths.items()}
    for f in figs:
        res[Path(f).stem] = f
    return res
