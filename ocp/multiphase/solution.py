"""The solution of a multi-phase problem.

A :class:`MultiPhaseSolution` holds one :class:`ocp.Solution` per phase (on
physical time, each with its own states, controls, costates, verification and
plots), the mission's status, objective and statistics, the values of the
shared parameters, and the mission-level checks: link and event errors next to
the phases' own a-posteriori figures.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..files import encode, with_checksum, write_text_atomic
from ..nlp import SUCCESS_STATUSES
from ..solution import Solution, summary_record

#: The file format of a multi-phase solution: the mission's fields and one single-phase record per phase.
MISSION_FORMAT = "ocpkit-multiphase-solution"
#: 2: with a checksum of the content, as the single-phase format
MISSION_FORMAT_VERSION = 2
MISSION_FIELDS = ("problem_name", "transcription", "solver", "status", "message", "objective_min",
                  "sense", "parameter_names", "parameter_values", "links", "stats", "log", "extras",
                  "verification", "transforms")


@dataclass
class MultiPhaseSolution:
    """Result of :func:`ocp.solve` for an :class:`ocp.MultiPhaseProblem`.

    Attributes
    ----------
    phases : dict name -> Solution
        One solution per phase, in mission order.
    objective : float
        The mission's objective in its own sense (the phases' objectives plus
        the mission-level term).
    final_time, initial_time : float
        The last phase's ``tf``, the first phase's ``t0``.
    status, message, success, stats
        As for :class:`ocp.Solution` (one NLP: one status).
    parameters : dict
        The shared static parameters.
    """

    problem_name: str
    transcription: str
    solver: str
    status: str
    message: str
    objective_min: float
    sense: str
    phases: dict[str, Solution]
    parameter_names: list[str] = field(default_factory=list)
    parameter_values: np.ndarray = field(default_factory=lambda: np.zeros(0))
    links: list[dict[str, Any]] = field(default_factory=list)
    stats: dict[str, Any] = field(default_factory=dict)
    log: str = ""
    extras: dict[str, Any] = field(default_factory=dict)
    verification: dict[str, Any] | None = None
    transforms: list[dict] = field(default_factory=list)
    #: read from a file: the verification figures the file holds, as stored (see ``Solution``)
    stored_verification: dict[str, Any] | None = None

    def __post_init__(self):
        self._model = None

    # -- contract fields ------------------------------------------------------------
    @property
    def objective(self) -> float:
        return -self.objective_min if self.sense == "max" else self.objective_min

    @property
    def phase_names(self) -> list[str]:
        return list(self.phases)

    @property
    def final_time(self) -> float:
        return self.phases[self.phase_names[-1]].tf

    @property
    def initial_time(self) -> float:
        return self.phases[self.phase_names[0]].t0

    @property
    def t0(self) -> float:
        return self.initial_time

    @property
    def tf(self) -> float:
        return self.final_time

    @property
    def success(self) -> bool:
        return self.status in SUCCESS_STATUSES

    @property
    def parameters(self) -> dict[str, float]:
        return {n: float(self.parameter_values[i]) for i, n in enumerate(self.parameter_names)}

    @property
    def mesh_history(self) -> list[dict] | None:
        """One dict per mesh iteration (None without refinement); ``"phases"`` holds each phase's entry."""
        return self.extras.get("mesh_history")

    def trajectory(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """``(t, values)`` of a state or control over every phase that has it (physical time).

        The phases' node values are concatenated in mission order; a value at a
        shared phase boundary appears once per phase (a jump shows as two values
        at one time).
        """
        ts, vs = [], []
        for s in self.phases.values():
            if name in s.state_names:
                ts.append(s.t); vs.append(s.states[name])
            elif name in s.control_names:
                ts.append(s.t); vs.append(s.controls[name])
        if not ts:
            from ..errors import UnknownNameError

            names = sorted({n for s in self.phases.values() for n in s.state_names + s.control_names})
            raise UnknownNameError(f"{name!r} is no state or control of any phase; they are: {', '.join(names)}")
        return np.concatenate(ts), np.concatenate(vs)

    # -- model link --------------------------------------------------------------------
    def attach(self, model) -> "MultiPhaseSolution":
        """Link the compiled mission (:func:`ocp.multiphase.compile_mission`) and each phase's model."""
        self._model = model
        for n, s in self.phases.items():
            if s.model is None:
                s.attach(model.models[n])
        return self

    @property
    def model(self):
        return self._model

    # -- checks ---------------------------------------------------------------------------
    def verify(self, rtol: float = 1e-9, atol: float = 1e-9, refresh: bool = False) -> dict[str, Any]:
        """Every phase's a-posteriori check plus the links and events (cached).

        ``terminal_error`` is the largest boundary error of any phase, link or
        event; ``max_path_violation`` and ``propagation_error`` the largest of
        the phases'.  ``phases`` holds each phase's own verification dict,
        ``link_errors`` ``{"a->b:state": error, "a->b:time": error}`` and
        ``event_errors`` ``{label: violation}``.
        """
        if self.verification is not None and not refresh:
            return self.verification
        if self._model is None:
            from ..errors import NotAttachedError

            raise NotAttachedError(
                "this solution is not linked to its problem (loaded from a file?); "
                "pass the problem to ocp.load_solution(path, problem) (the file's own figures, as "
                "stored: sol.stored_verification)")
        from .verify import verify_mission

        self.verification = verify_mission(self, self._model, rtol=rtol, atol=atol, refresh=refresh)
        return self.verification

    def sensitivity(self, name: str | None = None, *, initial: str | None = None, final: str | None = None,
                    direction: Any = None):
        """Not supported for a multi-phase solution: raises :class:`ocp.SensitivityError` (the
        phases are parts of one NLP, whose KKT system the phases' solutions do not carry)."""
        from ..errors import SensitivityError

        raise SensitivityError(
            f"multi-phase solution of {self.problem_name!r}: sensitivities are not supported for multi-phase "
            "problems (its phases are parts of one composed NLP); solve a single-phase problem for them")

    # -- output ---------------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        """The single-phase summary's keys (``nodes``, ``intervals``, ``mesh`` by phase name) and ``phases``."""
        return {**summary_record(self), "phases": list(self.phases)}

    def plot(self, directory=None):
        """The figures of the whole mission on physical time (states, controls, 3-D where
        declared), as :class:`ocp.plotting.Figures`; with ``directory`` also written there."""
        from .plotting import plot_mission

        return plot_mission(self, directory)

    def to_dict(self) -> dict:
        """A JSON-ready dictionary of every field and every phase (the file format :data:`MISSION_FORMAT`)."""
        d = {"format": MISSION_FORMAT, "format_version": MISSION_FORMAT_VERSION}
        for k in MISSION_FIELDS:
            d[k] = encode(getattr(self, k))
        if self.verification is None:        # a loaded solution not verified again keeps the file's figures
            d["verification"] = encode(self.stored_verification)
        d["phases"] = {n: s.to_dict() for n, s in self.phases.items()}
        return d

    def save(self, path) -> None:
        """Write the mission's solution (every phase) to ``path`` (JSON, versioned, with a checksum,
        atomic)."""
        import json

        write_text_atomic(path, json.dumps(with_checksum(self.to_dict()), allow_nan=True))

    def __repr__(self) -> str:
        return (f"MultiPhaseSolution(problem={self.problem_name!r}, phases={self.phase_names}, "
                f"solver={self.solver!r}, status={self.status!r}, objective={self.objective:.10g}, "
                f"final_time={self.final_time:.10g})")


def mission_solution(mission, composed, result, phases: dict[str, Solution], built: Any, backend: Any,
                     wall: float) -> MultiPhaseSolution:
    """The :class:`MultiPhaseSolution` of a composed NLP's result: the phases' solutions
    (``phases``, already split and inverted), the mission's status, objective and statistics,
    the shared parameters, the link and event multipliers, and the mission model attached.
    ``built`` holds the phases' ``transcriptions`` and ``transcribed`` problems."""
    nlp = composed.nlp
    transcribed = built.transcribed
    names = mission.phase_names
    stats = {
        "iterations": int(result.iterations), "solve_time_s": float(result.solve_time),
        "build_time_s": float(sum(tp.build_time for tp in transcribed.values()) + composed.build_time),
        "wall_time_s": float(wall), "n_variables": nlp.n, "n_constraints": nlp.m,
        "nodes": {n: phases[n].stats.get("nodes") for n in names},
        "intervals": {n: phases[n].stats.get("intervals") for n in names},
        "mesh": {n: phases[n].stats.get("mesh") for n in names},
        "native_status": str(result.native_status),
        "max_nlp_violation": float(nlp.violation(result.x, result.g))
        if result.g is not None and len(result.g) == nlp.m else float("nan"),
        "transcription_options": str({n: built.transcriptions[n].describe() for n in names}),
        "solver_options": str(backend.describe()),
        **{k: v for k, v in result.stats.items() if isinstance(v, (int, float, str, bool))},
    }
    sol = MultiPhaseSolution(
        problem_name=mission.name,
        transcription="+".join(dict.fromkeys(s.transcription for s in phases.values())),
        solver=result.backend, status=result.status, message=result.message,
        objective_min=float(result.f) * nlp.f_scale, sense=mission.problem.sense, phases=phases,
        parameter_names=[v.name for v in mission.shared], parameter_values=composed.shared_values(result),
        links=[{"a": lk.a, "b": lk.b, "states": list(lk.states), "jump": dict(lk.jump), "time": lk.time}
               for lk in mission.links],
        stats=stats, log=result.log,
    )
    sol.extras["ends"] = composed.ends(result)
    if result.lam_g is not None:
        lam_g, _ = nlp.unscale_multipliers(result.lam_g, None)
        sol.extras["lam_links"] = {lab: {k: float(lam_g[r]) for k, r in rows.items()}
                                   for lab, rows in composed.link_rows.items()}
        sol.extras["lam_events"] = lam_g[composed.event_rows].copy()
    return sol.attach(mission)
