"""Figures of a solution (matplotlib).

:func:`plot_solution` (``sol.plot()``) and :func:`plot_compare` (``ocp.plot_compare``) return
a :class:`Figures` mapping (figure name -> ``matplotlib.figure.Figure``) and write PNG files
too when given a folder.  The figures are made with ``matplotlib.figure.Figure`` directly, not
through ``pyplot``: no global state, no backend switch, nothing to close (they are freed with
the last reference); a notebook shows them, ``fig.savefig`` writes them.  Axes carry the
declared units (``Variable.unit``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


class Figures(dict):
    """Figure name (``"states"``, ``"controls"``, ``"position"``, ``"trajectory_2d"``, ...) ->
    ``matplotlib.figure.Figure``; ``paths`` lists the files written (empty without a folder)."""

    def __init__(self, *args: Any, **kw: Any):
        super().__init__(*args, **kw)
        self.paths: list[str] = []


def figure_with_axes(rows: int = 1, cols: int = 1, figsize=(6, 4), squeeze: bool = True, **kw):
    """``plt.subplots`` without pyplot: a ``Figure`` and its axes."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    return fig, fig.subplots(rows, cols, squeeze=squeeze, **kw)


def figure_3d(figsize=(6, 5)):
    """A ``Figure`` on which ``add_subplot(projection="3d")`` works (without pyplot)."""
    from matplotlib.figure import Figure

    import mpl_toolkits.mplot3d  # noqa: F401 - registers the "3d" projection

    return Figure(figsize=figsize)


def declared_units(sol) -> dict[str, str]:
    """name -> declared unit of every state and control (from the attached problem)."""
    model = sol.model
    if model is None:
        return {}
    prob = model.problem
    return {v.name: v.unit for v in list(prob.states) + list(prob.controls) + list(getattr(prob, "algebraics", []) or [])
            if getattr(v, "unit", "")}


def _label(name: str, units: dict[str, str]) -> str:
    return f"{name} [{units[name]}]" if units.get(name) else name


def figure_writer(directory, figures: Figures):
    """``save(fig, "states.png")``: keep the figure, and write it when there is a folder."""
    out = None
    if directory is not None:
        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)

    def save(fig, name: str) -> None:
        figures[name[:-4] if name.endswith(".png") else name] = fig
        if out is not None:
            from .files import atomic_path

            p = out / name
            with atomic_path(p) as tmp:
                fig.savefig(tmp, dpi=110, bbox_inches="tight", format=p.suffix[1:] or "png")
            figures.paths.append(str(p))

    return save


def _groups(sol) -> dict[str, list[str]]:
    model = sol.model
    groups = dict(getattr(model.problem, "plot_groups", {}) or {}) if model is not None else {}
    return {k: [n for n in v if n in sol.state_names] for k, v in groups.items()}


def solution_title(sol) -> str:
    """Problem, method and objective; a solve that did not succeed says so, with its status."""
    title = f"{sol.problem_name} - {sol.transcription}/{sol.solver}, J = {sol.objective:.6g}"
    if not sol.success:
        title += f" - {not_a_solution(sol)}"
    return title


def not_a_solution(sol) -> str:
    """What a figure says of a solution that is not a success: a refined one whose last mesh was
    solved is a solution on a mesh that did not meet the tolerance."""
    if sol.stats.get("mesh_nlp_status") in ("optimal", "acceptable"):
        return f"mesh NOT converged: status {sol.status}"
    return f"NOT SOLVED: status {sol.status}"


def plot_solution(sol, directory=None) -> Figures:
    """The figures of ``sol``; with ``directory`` also written there as PNG files.

    Always: ``states`` and ``controls`` (nodes and interpolant); ``algebraics`` for a problem
    with algebraic states (at the collocation points and their polynomial).  When the problem
    declares ``plot_groups`` (e.g. ``{"position": [...], "speed": [...]}``) one figure
    per group (``position``, ``speed``, ...); with ``trajectory_2d`` (two state names)
    the x-y path (``trajectory_2d``), with ``trajectory_3d`` the 3-D path
    (``trajectory_3d``).  After mesh refinement, ``mesh_history`` (error per interval
    over time for each mesh iteration).  Axes show the declared units.

    Returns
    -------
    Figures
        name -> ``matplotlib.figure.Figure`` (``.paths``: the files written).
    """
    figures = Figures()
    save = figure_writer(directory, figures)
    units = declared_units(sol)
    tt = np.linspace(sol.t0, sol.tf, 400)
    dense = sol.interpolate(tt)
    title = solution_title(sol)

    def panel(names, values_nodes, values_dense, fname, heading, t_nodes):
        n = len(names)
        if n == 0:
            return
        cols = min(3, n)
        rows = int(np.ceil(n / cols))
        fig, axes = figure_with_axes(rows, cols, figsize=(4.2 * cols, 2.8 * rows), squeeze=False)
        for i, name in enumerate(names):
            ax = axes[i // cols][i % cols]
            ax.plot(tt, values_dense[name], "-", lw=1.2, label="interpolant")
            ax.plot(t_nodes, values_nodes[name], ".", ms=4, label="nodes")
            ax.set_title(name)
            ax.set_xlabel("t")
            if units.get(name):
                ax.set_ylabel(f"[{units[name]}]")
            ax.grid(alpha=0.3)
        for j in range(n, rows * cols):
            axes[j // cols][j % cols].axis("off")
        fig.suptitle(f"{heading}: {title}", fontsize=9)
        fig.tight_layout()
        save(fig, fname)

    panel(sol.state_names, sol.states, dense["states"], "states.png", "states", sol.t)
    cv = {n: sol.control_values_colloc[:, i] for i, n in enumerate(sol.control_names)}
    panel(sol.control_names, cv, dense["controls"], "controls.png", "controls", sol.t_controls)
    if getattr(sol, "algebraic_names", None):
        zv = {n: sol.algebraic_values_colloc[:, i] for i, n in enumerate(sol.algebraic_names)}
        panel(sol.algebraic_names, zv, dense["algebraics"], "algebraics.png", "algebraic states", sol.t_controls)

    for gname, names in _groups(sol).items():
        if not names:
            continue
        fig, ax = figure_with_axes(figsize=(6, 3.8))
        for n in names:
            ax.plot(tt, dense["states"][n], label=n)
        ax.set_xlabel("t [s]")
        shared = {units.get(n, "") for n in names}
        if len(shared) == 1 and "" not in shared:
            ax.set_ylabel(f"[{shared.pop()}]")
        ax.set_title(f"{gname} curves - {title}", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend()
        save(fig, f"{gname}.png")

    prob = sol.model.problem if sol.model is not None else None
    duo = getattr(prob, "trajectory_2d", None)
    if duo and all(n in sol.state_names for n in duo):
        save(plot_path([sol], *duo, title=f"path - {title}"), "trajectory_2d.png")
    tri = getattr(prob, "trajectory_3d", None)
    if tri and all(n in sol.state_names for n in tri):
        save(plot_path([sol], *tri, title=f"3-D trajectory - {title}"), "trajectory_3d.png")

    if getattr(sol, "mesh_history", None):
        save(mesh_history_figure(sol.mesh_history, title), "mesh_history.png")
    return figures


def plot_path(solutions: Sequence[Any], x: str, y: str, z: str | None = None,
              labels: Sequence[str] | None = None, title: str = ""):
    """The path of states ``x``, ``y`` (and ``z``: 3-D) of one or more solutions, one figure.

    Each solution's interpolant is drawn (its start as a green, its end as a red marker);
    the axes carry the states' units and, in 2-D when ``x`` and ``y`` share a unit, an
    equal aspect ratio.

    Returns
    -------
    matplotlib.figure.Figure
    """
    solutions = list(solutions)
    labels = _labels(solutions, labels)
    units = declared_units(solutions[0])
    names = [n for n in (x, y, z) if n is not None]
    for s in solutions:
        missing = [n for n in names if n not in s.state_names]
        if missing:
            from .errors import MethodOptionError

            raise MethodOptionError(
                f"plot_path: {', '.join(map(repr, missing))} not among the states of {s.problem_name!r} "
                f"({', '.join(s.state_names)})")
    if z is None:
        fig, ax = figure_with_axes(figsize=(6, 4.5))
    else:
        fig = figure_3d(figsize=(6, 5))
        ax = fig.add_subplot(111, projection="3d")
    for k, (s, lab) in enumerate(zip(solutions, labels)):
        d = s.interpolate(np.linspace(s.t0, s.tf, 400))["states"]
        ax.plot(*(d[n] for n in names), lw=1.5, label=lab, color=f"C{k}")
        ends = [s.states[n][[0, -1]] for n in names]
        ax.scatter(*ends, c=["g", "r"], s=18, zorder=3)
    ax.set_xlabel(_label(x, units))
    ax.set_ylabel(_label(y, units))
    if z is not None:
        ax.set_zlabel(_label(z, units))
    elif units.get(x) and units.get(x) == units.get(y):
        ax.set_aspect("equal", adjustable="datalim")
    if len(solutions) > 1:
        ax.legend(fontsize=8)
    ax.set_title(title or f"{' - '.join(names)} path", fontsize=9)
    if z is None:
        ax.grid(alpha=0.3)
    return fig


def _labels(solutions, labels):
    if labels is None:
        return [f"{s.transcription}/{s.solver}" for s in solutions]
    labels = list(labels)
    if len(labels) != len(solutions):
        from .errors import MethodOptionError

        raise MethodOptionError(f"plot_compare: {len(labels)} labels for {len(solutions)} solutions")
    return [str(v) for v in labels]


def plot_compare(solutions: Sequence[Any], labels: Sequence[str] | None = None, directory=None,
                 states: Sequence[str] | None = None, controls: Sequence[str] | None = None) -> Figures:
    """Overlay solutions: one line per solution in every panel.

    Parameters
    ----------
    solutions : sequence of Solution
        Solutions of the same problem (or of problems with common state/control names:
        every name any of them has gets a panel, each solution draws the ones it has).
    labels : sequence of str, optional
        Legend entries (default ``transcription/solver``).
    directory : str or Path, optional
        Also write the figures there (``compare_states.png``, ``compare_controls.png``,
        ``compare_trajectory_2d.png`` / ``compare_trajectory_3d.png`` where declared).
    states, controls : sequence of str, optional
        Only these names.

    Returns
    -------
    Figures
        ``"states"``, ``"controls"`` and, where the first solution's problem declares them,
        ``"trajectory_2d"`` / ``"trajectory_3d"``.
    """
    solutions = list(solutions)
    if not solutions:
        from .errors import MethodOptionError

        raise MethodOptionError("plot_compare needs at least one solution")
    labels = _labels(solutions, labels)
    figures = Figures()
    save = figure_writer(directory, figures)
    units: dict[str, str] = {}
    for s in solutions:
        units = {**declared_units(s), **units}

    def names_of(kind, only):
        out: list[str] = []
        for s in solutions:
            for n in (s.state_names if kind == "states" else s.control_names):
                if n not in out and (only is None or n in only):
                    out.append(n)
        return out

    for kind, only in (("states", states), ("controls", controls)):
        names = names_of(kind, only)
        if not names:
            continue
        cols = min(3, len(names))
        rows = int(np.ceil(len(names) / cols))
        fig, axes = figure_with_axes(rows, cols, figsize=(4.2 * cols, 2.8 * rows), squeeze=False)
        for k, (s, lab) in enumerate(zip(solutions, labels)):
            tt = np.linspace(s.t0, s.tf, 400)
            d = s.interpolate(tt)[kind]
            for i, n in enumerate(names):
                if n in d:
                    axes[i // cols][i % cols].plot(tt, d[n], lw=1.2, color=f"C{k}", label=lab)
        for i, n in enumerate(names):
            ax = axes[i // cols][i % cols]
            ax.set_title(n)
            ax.set_xlabel("t")
            if units.get(n):
                ax.set_ylabel(f"[{units[n]}]")
            ax.grid(alpha=0.3)
        axes[0][0].legend(fontsize=7)
        for j in range(len(names), rows * cols):
            axes[j // cols][j % cols].axis("off")
        fig.suptitle(f"{kind}: " + " vs ".join(labels), fontsize=9)
        fig.tight_layout()
        save(fig, f"compare_{kind}.png")
        figures[kind] = figures.pop(f"compare_{kind}")
    prob = solutions[0].model.problem if solutions[0].model is not None else None
    for attr in ("trajectory_2d", "trajectory_3d"):
        path = getattr(prob, attr, None)
        if path and all(n in s.state_names for s in solutions for n in path):
            save(plot_path(solutions, *path, labels=labels, title=f"path: {' vs '.join(labels)}"),
                 f"compare_{attr}.png")
            figures[attr] = figures.pop(f"compare_{attr}")
    return figures


def mesh_history_figure(history, title: str = ""):
    """Error per interval over the time axis, one step curve per mesh iteration."""
    import matplotlib

    fig, ax = figure_with_axes(figsize=(7, 4))
    cmap = matplotlib.colormaps["viridis"]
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
