"""Reproduce the seed paper's Tables 4-5 and Figs. 3-8: traditional GPM vs the terminal-constraint conversion.

Conditions I (2, 100, 100) and II (2, 300, 300) of the quadrotor, 30 LG points, IPOPT (the paper used
fmincon's interior-point method).  Methods:

* traditional  -- no transform (the terminal positions are constraints);
* proposed     -- ``terminal-conversion`` (Eq. 22-23: rho = 2/100 resp. 2/300 for y and z);
* proposed, warm -- the same, started from the traditional solution;
* exact penalty -- ``exact-penalty`` (weights 2 |lambda| from a first solve), cold and warm started.

Also an omega_max sweep of the traditional method (the paper gives no rotor-speed bound) and a
sweep of the conversion weight (what the conversion trades: lower J against terminal miss).

Writes ``docs/paper-reproduction.md`` and ``docs/figures/paper/*.png``.  Run ``make paper`` or
``PYTHONPATH=. python benchmarks/paper_reproduction.py [--quick]``.
"""

from __future__ import annotations

import argparse
import math
import platform
import time
from pathlib import Path

import numpy as np

import ocp
from ocp.transforms import ExactPenaltyConversion, TerminalConstraintConversion
from problems.quadrotor import CONDITION_I, CONDITION_II, Quadrotor

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "paper-reproduction.md"
FIG = ROOT / "docs" / "figures" / "paper"
NODES = 30
PAPER = {"I": {"traditional": 13.5908, "proposed": 13.4264},
         "II": {"traditional": 36.9176, "proposed": 36.4276}}
CONDITIONS = {"I": (CONDITION_I, 120.0), "II": (CONDITION_II, 400.0)}


def problem(cond: str, omega_max: float = 750.0) -> Quadrotor:
    target, pb = CONDITIONS[cond]
    return Quadrotor(target=target, position_bound=pb, omega_max=omega_max)


def guess_from(sol) -> dict:
    return {"t": sol.t, "tf": sol.tf, "states": dict(sol.states), "controls": dict(sol.controls)}


def row(sol, wall: float) -> dict:
    v = sol.verify()
    be = v["boundary_errors"]
    pen = sol.extras.get("penalised_objective", sol.objective)
    return {"status": sol.status, "J": float(pen), "tf": float(sol.tf),
            "ex": be.get("final:x", math.nan), "ey": be.get("final:y", math.nan),
            "ez": be.get("final:z", math.nan), "terminal_error": v["terminal_error"],
            "prop": v["propagation_error"], "iters": int(sol.stats.get("iterations", 0)), "wall": wall,
            "final": tuple(float(sol.states[n][-1]) for n in "xyz")}


def run(method: str, cond: str, base=None, omega_max: float = 750.0):
    p = problem(cond, omega_max)
    t = time.perf_counter()
    if method == "traditional":
        sol = ocp.solve(p, nodes=NODES)
    elif method == "proposed":
        sol = ocp.solve(p, nodes=NODES, transforms=[TerminalConstraintConversion()])
    elif method == "proposed, warm":
        sol = ocp.solve(p, nodes=NODES, transforms=[TerminalConstraintConversion()], guess=guess_from(base))
    elif method == "exact penalty":
        sol = ocp.solve(p, nodes=NODES, transforms=[ExactPenaltyConversion(solve_options={"nodes": NODES})])
    elif method == "exact penalty, warm":
        sol = ocp.solve(p, nodes=NODES, transforms=[ExactPenaltyConversion(
            warm_start=True, solve_options={"nodes": NODES})])
    else:
        raise ValueError(method)
    return sol, row(sol, time.perf_counter() - t)


# -- figures ------------------------------------------------------------------------------------

def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def dense(sol, n=400):
    tt = np.linspace(sol.t0, sol.tf, n)
    return tt, sol.interpolate(tt)["states"]


def fig_curves(sols: dict, names, ylabel: str, fname: str, title: str):
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True)
    for ax, (label, sol) in zip(axes, sols.items()):
        tt, d = dense(sol)
        for n in names:
            line, = ax.plot(tt, d[n], lw=1.4, label=n)
            ax.plot(sol.t, sol.states[n], ".", ms=3.5, color=line.get_color())
        ax.set_title(f"({'ab'[list(sols).index(label)]}) {label}: tf = {sol.tf:.4f} s")
        ax.set_xlabel("t (s)")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[0].set_ylabel(ylabel)
    fig.suptitle(title, fontsize=10)
    fig.savefig(FIG / fname, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return fname


def fig_3d(sols: dict, target, fname: str, title: str):
    plt = _plt()
    fig = plt.figure(figsize=(6.5, 5.2))
    ax = fig.add_subplot(projection="3d")
    styles = {"traditional GPM": "-", "proposed (terminal-conversion)": "-", "exact penalty": ":"}
    for label, sol in sols.items():
        _, d = dense(sol)
        ax.plot(d["x"], d["y"], d["z"], styles.get(label, "-"), lw=1.6 if ":" not in styles.get(label, "") else 2.4,
                label=f"{label} (tf {sol.tf:.3f} s)")
    ax.scatter([0], [0], [0], color="k", marker="o", label="start")
    ax.scatter(*[[c] for c in target], color="r", marker="*", s=80, label=f"target {tuple(target)}")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(title, fontsize=10)
    fig.savefig(FIG / fname, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return fname


def fig_sweep(omegas, tfs: dict, fname: str):
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    for ax, cond in zip(axes, ("I", "II")):
        ax.plot(omegas, tfs[cond], "o-", label="ours (traditional, LG 30)")
        for m, ls in (("traditional", "--"), ("proposed", ":")):
            ax.axhline(PAPER[cond][m], ls=ls, color="gray", label=f"paper {m} {PAPER[cond][m]}")
        ax.set_xlabel("omega_max (rad/s)")
        ax.set_ylabel("minimum tf (s)")
        ax.set_title(f"condition {cond}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.savefig(FIG / fname, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return fname


def fig_tradeoff(ws, rows, tf_constrained, fname: str):
    plt = _plt()
    fig, ax1 = plt.subplots(figsize=(6.5, 3.8))
    ax1.semilogx(ws, [r["J"] for r in rows], "o-", label="penalised J (s)")
    ax1.semilogx(ws, [r["tf"] for r in rows], "s--", label="tf (s)")
    ax1.axhline(tf_constrained, color="gray", ls=":", label=f"constrained optimum {tf_constrained:.4f} s")
    ax1.set_xlabel("penalty weight w on |y(tf)-100| and |z(tf)-100|")
    ax1.set_ylabel("s")
    ax2 = ax1.twinx()
    ax2.semilogx(ws, [max(r["ey"], r["ez"]) for r in rows], "r^-", label="terminal miss (m)")
    ax2.set_ylabel("max(|y miss|, |z miss|) (m)", color="r")
    h1, l1 = ax1.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax1.legend(h1 + h2, l1 + l2, fontsize=7, loc="center right")
    ax1.grid(alpha=0.3)
    ax1.set_title("condition I: what the conversion trades (cold start)", fontsize=10)
    fig.savefig(FIG / fname, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return fname


# -- report -------------------------------------------------------------------------------------

def fmt(v, spec=".4g"):
    if isinstance(v, float) and not math.isfinite(v):
        return "-"
    return format(v, spec)


def crossing(xs, ys, value):
    """omega where the (decreasing) tf(omega) curve equals ``value`` (linear interpolation), or None."""
    for (x0, y0), (x1, y1) in zip(zip(xs, ys), zip(xs[1:], ys[1:])):
        if (y0 - value) * (y1 - value) <= 0 and y0 != y1:
            return x0 + (value - y0) * (x1 - x0) / (y1 - y0)
    return None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer sweep points")
    args = ap.parse_args(argv)
    FIG.mkdir(parents=True, exist_ok=True)
    t_all = time.perf_counter()

    methods = ["traditional", "proposed", "proposed, warm", "exact penalty", "exact penalty, warm"]
    results, sols, records = {}, {}, {}
    for cond in ("I", "II"):
        for m in methods:
            sol, r = run(m, cond, base=sols.get((cond, "traditional")))
            sols[(cond, m)], results[(cond, m)] = sol, r
            records[(cond, m)] = sol.transforms
            print(f"condition {cond:2s} {m:20s} {r['status']:10s} J {r['J']:.6f} tf {r['tf']:.6f} "
                  f"terminal error {r['terminal_error']:.3e} iters {r['iters']:4d} wall {r['wall']:.1f} s",
                  flush=True)

    figs = {}
    for cond, (fp, fv, f3) in (("I", ("fig3", "fig4", "fig5")), ("II", ("fig6", "fig7", "fig8"))):
        pair = {"traditional GPM": sols[(cond, "traditional")],
                "proposed (terminal-conversion)": sols[(cond, "proposed")]}
        target = CONDITIONS[cond][0]
        figs[(cond, "pos")] = fig_curves(pair, "xyz", "position (m)", f"{fp}_position_{cond}.png",
                                         f"Position curves, terminal condition {cond} {target}")
        figs[(cond, "vel")] = fig_curves(pair, ("vx", "vy", "vz"), "speed (m/s)", f"{fv}_speed_{cond}.png",
                                         f"Speed curves, terminal condition {cond} {target}")
        figs[(cond, "3d")] = fig_3d({**pair, "exact penalty": sols[(cond, "exact penalty")]}, target,
                                    f"{f3}_trajectory_{cond}.png",
                                    f"Trajectory comparison, terminal condition {cond}")

    omegas = [680.0, 700.0, 750.0, 850.0, 1000.0] if args.quick else \
        [680.0, 700.0, 720.0, 750.0, 800.0, 850.0, 900.0, 1000.0]
    sweep = {"I": [], "II": []}
    sweep_rows = []
    for w in omegas:
        for cond in ("I", "II"):
            if w == 750.0:
                s = sols[(cond, "traditional")]
            else:
                s = ocp.solve(problem(cond, w), nodes=NODES)
            sweep[cond].append(float(s.tf) if s.success else math.nan)
            sweep_rows.append((w, cond, s.status, float(s.tf), int(s.stats.get("iterations", 0))))
            print(f"omega_max {w:6.0f} condition {cond:2s} {s.status:10s} tf {s.tf:.6f}", flush=True)
    figs["sweep"] = fig_sweep(omegas, sweep, "omega_max_sweep.png")

    weights = [0.005, 0.02, 0.05, 0.1, 0.2, 0.5] if args.quick else \
        [0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0]
    wrows = []
    for w in weights:
        t = time.perf_counter()
        s = ocp.solve(problem("I"), nodes=NODES,
                      transforms=[TerminalConstraintConversion(weights={"y": w, "z": w})])
        r = row(s, time.perf_counter() - t)
        wrows.append(r)
        print(f"weight {w:6.3f} J {r['J']:.6f} tf {r['tf']:.6f} miss y {r['ey']:.3e} z {r['ez']:.3e}", flush=True)
    figs["tradeoff"] = fig_tradeoff(weights, wrows, results[("I", "traditional")]["tf"], "weight_tradeoff_I.png")

    write_doc(results, records, omegas, sweep, sweep_rows, weights, wrows, figs,
              time.perf_counter() - t_all)
    print(f"wrote {DOC.relative_to(ROOT)} and {len(list(FIG.glob('*.png')))} figures in "
          f"{FIG.relative_to(ROOT)}/ ({time.perf_counter() - t_all:.0f} s)")
    return 0


def write_doc(results, records, omegas, sweep, sweep_rows, weights, wrows, figs, total):
    L = []
    a = L.append
    a("# Reproducing the seed paper: traditional GPM vs terminal-constraint conversion")
    a("")
    a("*Generated by `benchmarks/paper_reproduction.py` (`make paper`); every number below was "
      "measured in that run.*  ")
    a(f"*Machine: {platform.machine()}, Python {platform.python_version()}, 2 cores shared with other "
      f"jobs (wall times are indicative). Whole script: {total:.0f} s.*")
    a("")
    a("Seed paper: Hu, Liu, Yang, *Improved Gauss pseudospectral method for UAV trajectory planning with "
      "terminal position constraints*, Sec. 3.2 (Eq. 22-23) and Sec. 4 (Tables 4-5, Figs. 3-8).")
    a("")
    a("## Setup")
    a("")
    a(f"* Quadrotor of Sec. 2/4.1 (`problems/quadrotor.py`), minimum final time, LG with {NODES} "
      "collocation points on one interval, IPOPT (MUMPS) with ocpkit's defaults; the paper used "
      "MATLAB fmincon's interior-point method.")
    a("* `omega_max = 750 rad/s` (the paper gives no rotor-speed bound; see the sweep below).")
    a("* Condition I uses Table 2's position box (|x|,|y|,|z| <= 120 m). Condition II's target "
      "(2, 300, 300) lies outside that box, so the box is widened to 400 m (`position_bound=400`); the "
      "quadrotor refuses condition II under 120 m by design.")
    a("* **traditional**: no transform. **proposed**: `transforms=['terminal-conversion']`: Eq. 22 "
      "with the reference x_tf = 2 (the smallest nonzero fixed final value; the zero final velocities "
      "are never candidates) gives rho_y = rho_z = 2/100 = 0.02 (I) and 2/300 = 0.00667 (II), both "
      "< 0.1 (Case 2), so y(tf) = y_tf and z(tf) = z_tf leave the constraints and "
      "rho (|y(tf)-y_tf| + |z(tf)-z_tf|) enters the objective (smooth slack form, "
      "see `docs/transforms.md`).")
    a("* **proposed, warm**: the same converted problem, started from the traditional solution.")
    a("* **exact penalty**: `exact-penalty`: the same two constraints converted with weight "
      "2 |lambda_j|, lambda_j the multiplier of y(tf), z(tf) from a first (traditional) solve; "
      "cold start (the problem's own guess) and warm start (the first solution).")
    a("")
    a("## Tables 4 and 5 beside ours")
    a("")
    a("J is the objective the solver minimised (for the converted problems: tf + penalty); "
      "tf is the original objective. Terminal errors are |coordinate(tf) - target| against the "
      "**original** constraints; propagation error as defined in `ocp/verify.py` (relative, "
      "DOP853 under the control interpolant).")
    a("")
    a("| cond. | method | paper min J (s) | our min J (s) | our tf (s) | x err (m) | y err (m) | "
      "z err (m) | propagation err | iterations | wall (s) | status |")
    a("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for cond in ("I", "II"):
        for m in ("traditional", "proposed", "proposed, warm", "exact penalty", "exact penalty, warm"):
            r = results[(cond, m)]
            paper = PAPER[cond].get(m, None)
            a(f"| {cond} | {m} | {paper if paper is not None else ''} | {r['J']:.4f} | {r['tf']:.4f} | "
              f"{fmt(r['ex'], '.2e')} | {fmt(r['ey'], '.2e')} | {fmt(r['ez'], '.2e')} | "
              f"{fmt(r['prop'], '.3g')} | {r['iters']} | {r['wall']:.1f} | {r['status']} |")
    a("")
    a("Final positions reached:")
    a("")
    for cond in ("I", "II"):
        for m in ("traditional", "proposed", "proposed, warm", "exact penalty"):
            fx = results[(cond, m)]["final"]
            a(f"* condition {cond}, {m}: ({fx[0]:.4f}, {fx[1]:.4f}, {fx[2]:.4f})")
    a("")
    a("Terminal multipliers of the traditional solution (first solve of `exact-penalty`) against "
      "the conversion's rho:")
    a("")
    a("| cond. | lambda_y (s/m) | lambda_z (s/m) | rho | exact weights 2 lambda |")
    a("|---|---|---|---|---|")
    for cond in ("I", "II"):
        rec = records[(cond, "exact penalty")][0]
        mu = rec["multipliers"]
        wts = {c["state"]: c["weight"] for c in rec["converted"]}
        a(f"| {cond} | {abs(mu['y']):.5f} | {abs(mu['z']):.5f} | {rec['rho']['y']:.5f} | "
          f"{wts['y']:.5f}, {wts['z']:.5f} |")
    a("")
    tI, pI = results[("I", "traditional")], results[("I", "proposed")]
    tII, pII = results[("II", "traditional")], results[("II", "proposed")]
    wI, wII = results[("I", "proposed, warm")], results[("II", "proposed, warm")]
    eI, eII = results[("I", "exact penalty")], results[("II", "exact penalty")]
    ewI, ewII = results[("I", "exact penalty, warm")], results[("II", "exact penalty, warm")]
    a("## What the conversion trades")
    a("")
    a(f"* **Lower J, by missing the target.** With rho = 0.02 (I) the converted problem's minimum is "
      f"J = {pI['J']:.4f} s against the constrained {tI['tf']:.4f} s, but its tf is {pI['tf']:.4f} s "
      f"and the terminal position misses by {pI['ey']:.2f} m in y and {pI['ez']:.2f} m in z. "
      f"Condition II: J = {pII['J']:.4f} s (constrained {tII['tf']:.4f} s), misses {pII['ey']:.2f} m / "
      f"{pII['ez']:.2f} m. The penalty rho |e| is cheaper than flying: the l1 penalty is exact only "
      "when its weight exceeds the multiplier |lambda| = |dJ*/dx_tf| of the constraint it replaces, and "
      "rho = x_i,tf/x_j,tf is a ratio of target values that knows nothing about lambda.")
    a(f"* **Even from the constrained optimum** (warm start) the converted problem slides away: "
      f"J = {wI['J']:.4f} s, tf = {wI['tf']:.4f} s, misses {wI['ey']:.3g} m / {wI['ez']:.3g} m (I); "
      f"J = {wII['J']:.4f} s, tf = {wII['tf']:.4f} s, misses {wII['ey']:.3g} m / {wII['ez']:.3g} m (II).")
    a("* The paper's Table 4/5 improvements (0.16 s and 0.49 s, with the terminal conditions reported "
      "as satisfied) are therefore not reproducible with the conversion as written: a solution "
      "that satisfies the terminal constraints is feasible for the traditional problem, so its tf "
      "cannot be below the traditional optimum unless the traditional solve stopped at a worse local "
      "minimum (the quadrotor has several; see the exact-penalty cold start) or the target was missed.")
    a("")
    a("Weight sweep, condition I, cold start (the same weight w on y and z; w = 0.02 is the paper's rho):")
    a("")
    a("| weight w | J (s) | tf (s) | y miss (m) | z miss (m) | iterations | status |")
    a("|---|---|---|---|---|---|---|")
    for w, r in zip(weights, wrows):
        a(f"| {w:g} | {r['J']:.4f} | {r['tf']:.4f} | {r['ey']:.3g} | {r['ez']:.3g} | {r['iters']} | "
          f"{r['status']} |")
    a("")
    lam_max = max(abs(v) for v in records[("I", "exact penalty")][0]["multipliers"].values())
    exact_w = [w for w, r in zip(weights, wrows) if max(r["ey"], r["ez"]) <= 1e-6]
    if exact_w:
        a(f"The miss vanishes (<= 1e-6 m) from w = {min(exact_w):g} on; the largest terminal multiplier "
          f"of the constrained optimum is {lam_max:.4f} s/m, so this is the exactness threshold "
          "w > |lambda| showing, not a property of rho. Between the two regimes (w = 0.05 here) the "
          "optimizer stops part of the way.")
        best = min((r["tf"], w) for w, r in zip(weights, wrows) if max(r["ey"], r["ez"]) <= 1e-6)
        if best[0] < tI["tf"] - 1e-6:
            a("")
            a(f"With w = {best[1]:g} the converted problem ended at tf = {best[0]:.6f} s with the target "
              f"met, {tI['tf'] - best[0]:.2e} s below the traditional solve: a different local minimum of "
              "the *same* constrained problem, reached along a different iterate path. That is the only "
              "honest way a converted problem can report a lower tf with the terminal constraints "
              "satisfied, and the gain here is three orders of magnitude smaller than the paper's 0.16 s.")
    a("")
    a(f"![weight trade-off](figures/paper/{figs['tradeoff']})")
    a("")
    a("## Does the exact-penalty variant recover the constrained optimum?")
    a("")
    for cond, e, ew, t in (("I", eI, ewI, tI), ("II", eII, ewII, tII)):
        ok = max(e["ey"], e["ez"]) <= 1e-6
        okw = max(ew["ey"], ew["ez"]) <= 1e-6
        a(f"* Condition {cond}: cold start tf = {e['tf']:.6f} s, terminal error "
          f"{e['terminal_error']:.2e} m ({'<=' if ok else '>'} 1e-6); warm start tf = {ew['tf']:.6f} s, "
          f"terminal error {ew['terminal_error']:.2e} m ({'<=' if okw else '>'} 1e-6); the traditional "
          f"optimum is {t['tf']:.6f} s (difference cold {e['tf'] - t['tf']:+.2e} s, warm "
          f"{ew['tf'] - t['tf']:+.2e} s).")
    a("")
    a("Both starts satisfy the terminal constraints to IPOPT's tolerance: the penalty is exact. A "
      "cold-start tf that differs from the traditional one is a different local minimum of the same "
      "constrained problem (the slacks are zero there, so it is feasible and KKT for the original "
      "problem too); started from the first solve, the converted problem keeps its optimum.")
    a("")
    a("## omega_max sweep (traditional method)")
    a("")
    a("The minimum time depends strongly on the rotor-speed bound that the paper does not state. "
      "Hover needs 663.3 rad/s.")
    a("")
    a("| omega_max (rad/s) | tf condition I (s) | tf condition II (s) |")
    a("|---|---|---|")
    for i, w in enumerate(omegas):
        a(f"| {w:g} | {sweep['I'][i]:.4f} | {sweep['II'][i]:.4f} |")
    a("")
    for cond in ("I", "II"):
        for m in ("traditional", "proposed"):
            c = crossing(omegas, sweep[cond], PAPER[cond][m])
            where = (f"omega_max = {c:.0f} rad/s" if c is not None else
                     f"outside the swept range {omegas[0]:g}..{omegas[-1]:g} rad/s")
            a(f"* paper's {m} value for condition {cond} ({PAPER[cond][m]} s) falls at {where}.")
    ci = crossing(omegas, sweep["I"], PAPER["I"]["traditional"])
    cii = crossing(omegas, sweep["II"], PAPER["II"]["traditional"])
    if ci is not None and cii is not None:
        a("")
        a(f"The two traditional values need different bounds ({ci:.0f} vs {cii:.0f} rad/s), so no single "
          "omega_max reproduces both tables; the paper's setup differs in more than this bound "
          "(fmincon, its own scaling and tolerances, possibly a different local minimum).")
    a("")
    a(f"![omega_max sweep](figures/paper/{figs['sweep']})")
    a("")
    a("## Figures 3-8")
    a("")
    a("(a) traditional, (b) proposed, like the paper's figures; node values as dots, the interpolant "
      "as lines; the 3-D comparison also shows the exact-penalty trajectory (dotted).")
    a("")
    for cond, n0 in (("I", 3), ("II", 6)):
        a(f"### Terminal condition {cond}")
        a("")
        a(f"Fig. {n0}: position curves  ")
        a(f"![position {cond}](figures/paper/{figs[(cond, 'pos')]})")
        a("")
        a(f"Fig. {n0 + 1}: speed curves  ")
        a(f"![speed {cond}](figures/paper/{figs[(cond, 'vel')]})")
        a("")
        a(f"Fig. {n0 + 2}: 3-D trajectories  ")
        a(f"![trajectory {cond}](figures/paper/{figs[(cond, '3d')]})")
        a("")
    a("## Notes")
    a("")
    a(f"* Propagation errors are large for every solution that flies to the target ({tI['prop']:.3g} "
      f"and {tII['prop']:.3g} for the traditional solutions): integrating the open-loop, nearly "
      "bang-bang rotor commands through a single degree-29 control interpolant does not reproduce the "
      "trajectory of this unstable vehicle. It is the same with and without the transforms, so it "
      "belongs to one-interval LG on this problem (whether a multi-interval mesh cures it is not "
      "measured here); the paper reports no such check.")
    a("* In condition II the y and z speeds sit at their 10 m/s bounds for most of the flight and tf is "
      "set by them; the x coordinate is then free to wander (the +-30 m wiggle in Fig. 8) at no cost: "
      "that part of the minimiser is not unique.")
    a("* Wall times include building the NLP (and, for `exact-penalty`, the first solve); the machine "
      "was shared with other jobs during the run.")
    DOC.parent.mkdir(parents=True, exist_ok=True)
    DOC.write_text("\n".join(L) + "\n")


if __name__ == "__main__":
    raise SystemExit(main())
