"""Figures of a multi-phase solution: the whole mission on physical time, one colour per phase."""

from __future__ import annotations

import numpy as np

from ..plotting import Figures, declared_units, figure_3d, figure_with_axes, figure_writer, not_a_solution


def _names(sol, kind: str) -> list[str]:
    out: list[str] = []
    for s in sol.phases.values():
        for n in (s.state_names if kind == "states" else s.control_names):
            if n not in out:
                out.append(n)
    return out


def _title(sol) -> str:
    head = f"{sol.problem_name} - {sol.transcription}/{sol.solver}, J = {sol.objective:.6g}"
    return head if sol.success else f"{head} [{not_a_solution(sol)}]"


def plot_mission(sol, directory=None) -> Figures:
    """The figures of a mission: ``states``, ``controls`` (and ``trajectory_3d`` when every
    phase declares the same ``trajectory_3d`` states); with ``directory`` also written there.

    Each phase is drawn in its own colour on physical time, its nodes as dots,
    the phase boundaries as dashed lines; in 3-D the phase boundaries are
    marked (waypoints).  Axes show the declared units.

    Returns
    -------
    Figures
        name -> ``matplotlib.figure.Figure`` (``.paths``: the files written).
    """
    figures = Figures()
    save = figure_writer(directory, figures)
    units: dict[str, str] = {}
    for s in sol.phases.values():
        units.update(declared_units(s))
    title = _title(sol)
    dense = {n: (np.linspace(s.t0, s.tf, 200), None) for n, s in sol.phases.items()}
    dense = {n: (tt, sol.phases[n].interpolate(tt)) for n, (tt, _) in dense.items()}
    for kind in ("states", "controls"):
        fig = _time_figure(sol, kind, dense, units, title)
        if fig is not None:
            save(fig, f"{kind}.png")
    fig = _trajectory_figure(sol, dense, units, title)
    if fig is not None:
        save(fig, "trajectory_3d.png")
    return figures


def _colours():
    from matplotlib import colormaps

    return colormaps["tab10"]


def _time_figure(sol, kind: str, dense: dict, units: dict[str, str], title: str):
    """One panel per state (``kind="states"``) or control of any phase, over physical time;
    None when no phase has any."""
    names = _names(sol, kind)
    if not names:
        return None
    colours = _colours()
    bounds = sorted({float(s.t0) for s in sol.phases.values()} | {float(s.tf) for s in sol.phases.values()})
    cols = min(3, len(names))
    rows = int(np.ceil(len(names) / cols))
    fig, axes = figure_with_axes(rows, cols, figsize=(4.2 * cols, 2.8 * rows), squeeze=False)
    for i, name in enumerate(names):
        ax = axes[i // cols][i % cols]
        for k, (ph, s) in enumerate(sol.phases.items()):
            tt, d = dense[ph]
            if name not in d[kind]:
                continue
            ax.plot(tt, d[kind][name], "-", lw=1.2, color=colours(k % 10), label=ph)
            if kind == "states":
                ax.plot(s.t, s.states[name], ".", ms=3, color=colours(k % 10))
            else:
                ax.plot(s.t_controls, s.control_values_colloc[:, s.control_names.index(name)], ".",
                        ms=3, color=colours(k % 10))
        for b in bounds[1:-1]:
            ax.axvline(b, color="0.6", ls="--", lw=0.8)
        ax.set_title(name)
        ax.set_xlabel("t")
        if units.get(name):
            ax.set_ylabel(f"[{units[name]}]")
        ax.grid(alpha=0.3)
        if i == 0:
            ax.legend(fontsize=7)
    for j in range(len(names), rows * cols):
        axes[j // cols][j % cols].axis("off")
    fig.suptitle(f"{kind}: {title}", fontsize=9)
    fig.tight_layout()
    return fig


def _trajectory_figure(sol, dense: dict, units: dict[str, str], title: str):
    """The 3-D path with the phase ends marked, when every phase declares the same
    ``trajectory_3d`` states; else None."""
    tri = {tuple(getattr(getattr(s.model, "problem", None), "trajectory_3d", None) or ()) for s in sol.phases.values()}
    tri_names = next(iter(tri)) if len(tri) == 1 else ()
    if not (tri_names and all(all(n in s.state_names for n in tri_names) for s in sol.phases.values())):
        return None
    colours = _colours()
    fig = figure_3d(figsize=(6.5, 5.5))
    ax = fig.add_subplot(111, projection="3d")
    for k, (ph, s) in enumerate(sol.phases.items()):
        d = dense[ph][1]["states"]
        ax.plot(*(d[n] for n in tri_names), lw=1.5, color=colours(k % 10), label=ph)
    first = next(iter(sol.phases.values()))
    ax.scatter(*(first.states[n][:1] for n in tri_names), c="g", s=30, label="start")
    ends = list(sol.phases.values())
    for k, s in enumerate(ends[:-1]):
        ax.scatter(*(s.states[n][-1:] for n in tri_names), c="k", marker="^", s=40,
                   label="phase ends" if k == 0 else None)
    ax.scatter(*(ends[-1].states[n][-1:] for n in tri_names), c="r", s=30, label="end")
    lab = [f"{n} [{units[n]}]" if units.get(n) else n for n in tri_names]
    ax.set_xlabel(lab[0]); ax.set_ylabel(lab[1]); ax.set_zlabel(lab[2])
    ax.legend(fontsize=7)
    ax.set_title(f"3-D trajectory (phase ends marked) - {title}", fontsize=9)
    return fig
