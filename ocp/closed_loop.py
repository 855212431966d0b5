"""The record of a closed loop: a model predictive controller run against a plant.

:meth:`ocp.MPC.simulate` returns a :class:`ClosedLoop`: the sample times, the measured states
(``steps + 1``) and the applied controls (``steps``), what every step cost (``solve_times``, and
its two phases ``preparation_times`` and ``feedback_times``), the solver's ``iterations`` and
``statuses``, which steps fell back to the previous plan (``fallbacks``), and the closed-loop
cost.  :meth:`ClosedLoop.plot` draws the states, the controls and the time per step;
:meth:`ClosedLoop.save` writes it as versioned JSON (atomically, floats bit-exact, like a
:class:`ocp.Solution`) and :meth:`ClosedLoop.load` reads it back.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import SolutionFileError
from .files import decode, encode, read_json, write_text_atomic
from .nlp import SUCCESS_STATUSES

#: the file format of a closed loop (:meth:`ClosedLoop.save`)
FORMAT = "ocpkit-closed-loop"
FORMAT_VERSION = 1
#: the fields written, in order
FIELDS = ("problem_name", "mode", "sample_time", "t", "state_names", "control_names", "state_values",
          "control_values", "solve_times", "preparation_times", "feedback_times", "iterations", "statuses",
          "messages", "fallbacks", "stage_costs", "settings", "cpu_times")


class _Named(dict):
    """name -> array; a missing name says which exist."""

    def __missing__(self, key):
        raise KeyError(f"{key!r} is not one of {', '.join(self.keys()) or 'no names'}")


@dataclass
class ClosedLoop:
    """A closed loop of :meth:`ocp.MPC.simulate`.

    Attributes
    ----------
    t : ndarray (steps + 1,)
        The sample times.
    states : dict of name -> ndarray (steps + 1,)
        The plant's state at each sample time (the measurements the controller was given).
    controls : dict of name -> ndarray (steps,)
        The control applied over each sample (held constant over it).
    solve_times : ndarray (steps,)
        Wall time of each step [s] (``preparation_times + feedback_times``).
    preparation_times, feedback_times : ndarray (steps,)
        The two phases of each step: the shift of the previous plan and the new problem's data
        (and, in ``mode="rti"``, the linearisation and the factorised QP), then the solve from
        the measured state (``"rti"``: one QP) and the control read from it.
    iterations : ndarray of int (steps,)
    statuses : list of str
        The solver's status of each step (one of :data:`ocp.STATUSES`).
    fallbacks : ndarray of bool (steps,)
        Steps whose solve failed and which applied the previous plan's next control instead.
    cost : float
        The closed-loop cost: the sum of :attr:`stage_costs`.
    stage_costs : ndarray (steps,)
        The problem's running cost integrated over each sample along the closed loop (the
        trapezoidal rule on the sample's two ends, the sample's control held).
    settings : dict
        How the controller was configured (transcription, nodes, intervals, solver, mode, ...).
    cpu_times : ndarray (steps,)
        The CPU time of each step [s] (the process's; on a loaded machine the wall time also
        counts the waits for a core).
    """

    problem_name: str
    mode: str
    sample_time: float
    t: np.ndarray
    state_names: list[str]
    control_names: list[str]
    state_values: np.ndarray
    control_values: np.ndarray
    solve_times: np.ndarray
    preparation_times: np.ndarray
    feedback_times: np.ndarray
    iterations: np.ndarray
    statuses: list[str]
    messages: list[str] = field(default_factory=list)
    fallbacks: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    stage_costs: np.ndarray = field(default_factory=lambda: np.zeros(0))
    settings: dict[str, Any] = field(default_factory=dict)
    cpu_times: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def steps(self) -> int:
        return len(self.statuses)

    @property
    def states(self) -> dict[str, np.ndarray]:
        return _Named({n: self.state_values[:, i] for i, n in enumerate(self.state_names)})

    @property
    def controls(self) -> dict[str, np.ndarray]:
        return _Named({n: self.control_values[:, i] for i, n in enumerate(self.control_names)})

    @property
    def cost(self) -> float:
        return float(np.sum(self.stage_costs))

    @property
    def success(self) -> bool:
        """Whether every step's solve succeeded (no fallback)."""
        return not bool(np.any(self.fallbacks))

    def summary(self) -> dict[str, Any]:
        """The numbers of the loop (the CLI's ``--json`` record)."""
        def stat(a, f):
            return float(f(a)) if len(a) else None

        return {
            "problem": self.problem_name, "mode": self.mode, "steps": self.steps,
            "sample_time": self.sample_time, "cost": _finite(self.cost), "success": self.success,
            "failed_steps": int(np.sum(self.fallbacks)),
            "statuses": {s: self.statuses.count(s) for s in dict.fromkeys(self.statuses)},
            "median_step_time_s": stat(self.solve_times, np.median), "max_step_time_s": stat(self.solve_times, np.max),
            "median_step_cpu_time_s": stat(self.cpu_times, np.median),
            "median_preparation_time_s": stat(self.preparation_times, np.median),
            "median_feedback_time_s": stat(self.feedback_times, np.median),
            "max_feedback_time_s": stat(self.feedback_times, np.max),
            "mean_iterations": stat(self.iterations, np.mean),
            "final_state": {n: float(v[-1]) for n, v in self.states.items()},
            **{k: self.settings.get(k) for k in ("transcription", "nodes", "intervals", "solver")},
        }

    # -- files --------------------------------------------------------------------------
    def to_dict(self) -> dict:
        d = {"format": FORMAT, "format_version": FORMAT_VERSION}
        for k in FIELDS:
            d[k] = encode(getattr(self, k))
        return d

    @classmethod
    def from_dict(cls, d: dict, source: str = "<dict>") -> "ClosedLoop":
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            raise SolutionFileError(f"{source} is not an ocpkit closed-loop file (no 'format': {FORMAT!r})")
        ver = d.get("format_version")
        if not isinstance(ver, int) or not 1 <= ver <= FORMAT_VERSION:
            raise SolutionFileError(f"{source} has closed-loop format version {ver!r}; this ocpkit reads "
                                    f"versions 1..{FORMAT_VERSION} (upgrade ocpkit to read newer files)")
        try:
            return cls(**{k: decode(d[k]) for k in FIELDS})
        except (KeyError, TypeError, ValueError) as exc:
            raise SolutionFileError(f"{source} is missing or has a malformed field: {exc}") from exc

    def save(self, path) -> None:
        """Write the loop to ``path`` (JSON, versioned, atomic; :meth:`load` reads it)."""
        write_text_atomic(path, json.dumps(self.to_dict(), allow_nan=True))

    @classmethod
    def load(cls, path) -> "ClosedLoop":
        """Read a file written by :meth:`save`.

        Raises
        ------
        SolutionFileError
            A missing, truncated, corrupt or newer-version file, or one that holds no closed loop.
        """
        d = read_json(path, "closed-loop file")
        return cls.from_dict(d, repr(str(path)))

    # -- figures ------------------------------------------------------------------------
    def plot(self, directory=None, units: dict[str, str] | None = None):
        """The figures of the loop: ``states`` (each state over time), ``controls`` (the held
        controls, as steps) and ``times`` (the wall time of each step and of its phases, and
        the failed steps marked).

        Returns an :class:`ocp.plotting.Figures`; with ``directory`` the figures are written
        there too (``states.png``, ``controls.png``, ``times.png``; ``.paths``).
        """
        from .plotting import Figures, figure_with_axes, figure_writer

        figures = Figures()
        save = figure_writer(directory, figures)
        units = units or {}
        title = f"{self.problem_name}: closed loop ({self.mode}, dt = {self.sample_time:g})"
        for kind, names, values, t in (("states", self.state_names, self.state_values, self.t),
                                       ("controls", self.control_names, self.control_values, self.t)):
            if not names:
                continue
            fig, axes = figure_with_axes(len(names), 1, figsize=(7, 1.6 * len(names) + 1.0), squeeze=False,
                                         sharex=True)
            for ax, i in zip(axes[:, 0], range(len(names))):
                if kind == "controls":
                    ax.step(t[:-1], values[:, i], where="post", lw=1.4)
                else:
                    ax.plot(t, values[:, i], lw=1.4)
                name = names[i]
                ax.set_ylabel(f"{name} [{units[name]}]" if units.get(name) else name)
                ax.grid(alpha=0.3)
            axes[-1, 0].set_xlabel("t")
            axes[0, 0].set_title(title)
            save(fig, f"{kind}.png")
        save(self.times_figure(title), "times.png")
        return figures

    def times_figure(self, title: str = ""):
        """Wall time per step [ms]: the step, its preparation and feedback phases; failed steps
        marked."""
        from .plotting import figure_with_axes

        fig, ax = figure_with_axes(figsize=(7, 3.2))
        k = np.arange(self.steps)
        ax.plot(k, 1e3 * self.solve_times, "o-", ms=3, lw=1, label="step")
        ax.plot(k, 1e3 * self.preparation_times, ".", ms=4, label="preparation")
        ax.plot(k, 1e3 * self.feedback_times, ".", ms=4, label="feedback")
        bad = np.flatnonzero(self.fallbacks)
        if bad.size:
            ax.plot(bad, 1e3 * self.solve_times[bad], "x", color="red", ms=8, label="failed (fallback)")
        ax.set_xlabel("step")
        ax.set_ylabel("wall time [ms]")
        ax.set_yscale("log")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
        ax.set_title(title or f"{self.problem_name}: time per step")
        return fig

    def __repr__(self) -> str:
        med = 1e3 * float(np.median(self.solve_times)) if self.steps else math.nan
        ok = sum(s in SUCCESS_STATUSES for s in self.statuses)
        return (f"ClosedLoop({self.problem_name!r}, mode={self.mode!r}, steps={self.steps}, "
                f"cost={self.cost:.6g}, median step {med:.2f} ms, {ok}/{self.steps} converged)")


def _finite(v: float):
    return v if math.isfinite(v) else None
