"""Figures of a solution (matplotlib, non-interactive backend)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _groups(sol) -> dict[str, list[str]]:
    model = sol.model
    groups = dict(getattr(model.problem, "plot_groups", {}) or {}) if model is not None else {}
    return {k: [n for n in v if n in sol.state_names] for k, v in groups.items()}


def plot_solution(sol, directory) -> list[str]:
    """Write PNG figures of ``sol`` into ``directory`` and return their paths.

    Always: ``states.png`` and ``controls.png`` (nodes and interpolant).  When
    the problem declares ``plot_groups`` (e.g. ``{"position": [...], "speed":
    [...]}``) one figure per group (``position.png``, ``speed.png``, ...), and
    with ``trajectory_3d`` a 3-D trajectory (``trajectory_3d.png``).  After
    mesh refinement, ``mesh_history.png`` (error per interval over time for
    each mesh iteration).
    """
    plt = _plt()
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    written: list[str] = []
    tt = np.linspace(sol.t0, sol.tf, 400)
    dense = sol.interpolate(tt)
    title = f"{sol.problem_name} - {sol.transcription}/{sol.solver}, J = {sol.objective:.6g}"

    def save(fig, name):
        p = out / name
        fig.savefig(p, dpi=110, bbox_inches="tight")
        plt.close(fig)
        written.append(str(p))

    def panel(names, values_nodes, values_dense, fname, heading, t_nodes):
        n = len(names)
        if n == 0:
            return
        cols = min(3, n)
        rows = int(np.ceil(n / cols))
        fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 2.8 * rows), squeeze=False)
        for i, name in enumerate(names):
            ax = axes[i // cols][i % cols]
            ax.plot(tt, values_dense[name], "-", lw=1.2, label="interpolant")
            ax.plot(t_nodes, values_nodes[name], ".", ms=4, label="nodes")
            ax.set_title(name)
            ax.set_xlabel("t")
            ax.grid(alpha=0.3)
        for j in range(n, rows * cols):
            axes[j // cols][j % cols].axis("off")
        fig.suptitle(f"{heading}: {title}", fontsize=9)
        fig.tight_layout()
        save(fig, fname)

    panel(sol.state_names, sol.states, dense["states"], "states.png", "states", sol.t)
    cv = {n: sol.control_values_colloc[:, i] for i, n in enumerate(sol.control_names)}
    panel(sol.control_names, cv, dense["controls"], "controls.png", "controls", sol.t_controls)

    for gname, names in _groups(sol).items():
        if not names:
            continue
        fig, ax = plt.subplots(figsize=(6, 3.8))
        for n in names:
            ax.plot(tt, dense["states"][n], label=n)
        ax.set_xlabel("t [s]")
        ax.set_title(f"{gname} curves - {title}", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend()
        save(fig, f"{gname}.png")

    tri = getattr(sol.model.problem, "trajectory_3d", None) if sol.model is not None else None
    if tri and all(n in sol.state_names for n in tri):
        fig = plt.figure(figsize=(6, 5))
        ax = fig.add_subplot(111, projection="3d")
        ax.plot(*(dense["states"][n] for n in tri), lw=1.5)
        ax.scatter(*(sol.states[n][[0, -1]] for n in tri), c=["g", "r"])
        ax.set_xlabel(tri[0]); ax.set_ylabel(tri[1]); ax.set_zlabel(tri[2])
        ax.set_title(f"3-D trajectory - {title}", fontsize=9)
        save(fig, "trajectory_3d.png")

    if getattr(sol, "mesh_history", None):
        save(mesh_history_figure(sol.mesh_history, title), "mesh_history.png")
    return written


def mesh_history_figure(history, title: str = ""):
    """Error per interval over the time axis, one step curve per mesh iteration."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    cmap = plt.get_cmap("viridis")
    n = len(history)
    for i, h in enumerate(history):
        tb = np.asarray(h["time_boundaries"], float)
        e = np.asarray(h["errors"], float)
        if e.size == 0 or not np.isfinite(e).any():
            continue
        e = np.maximum(e, 1e-17)
        ax.step(tb, np.r_[e, e[-1]], where="post", color=cmap(i / max(n - 1, 1)),
                label=f"it {h['iteration']}: {h['intervals']} intervals, {h['nodes']} nodes")
    tol = history[-1].get("tolerance")
    if tol is not None:
        ax.axhline(tol, color="r", ls="--", lw=1, label="tolerance")
    ax.set_yscale("log")
    ax.set_xlabel("t")
    ax.set_ylabel("relative interval error")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    ax.set_title(f"mesh history - {title}", fontsize=9)
    fig.tight_layout()
    return fig
