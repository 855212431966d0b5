"""The solution of an optimal control problem.

A :class:`Solution` holds the transcribed trajectory at the nodes, a piecewise
polynomial representation for interpolation (one :class:`Segment` per mesh
interval), the normalised status, statistics, and (when the backend returns
multipliers) costate estimates.  :meth:`Solution.verify` checks it a
posteriori; :meth:`Solution.save` / :func:`ocp.load_solution` round-trip it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .files import encode, with_checksum, write_text_atomic
from .nlp import SUCCESS_STATUSES

#: The file format of a single-phase solution (``Solution.save``, :func:`ocp.load_solution`).
FORMAT = "ocpkit-solution"
#: 2: with a checksum of the content (``"checksum"``, :func:`ocp.files.content_checksum`); files of
#: version 1 have none and are read unchecked.
FORMAT_VERSION = 2
#: The fields written as they are (arrays, then scalars and small containers).
FILE_ARRAYS = ("t", "state_values", "control_values_colloc", "colloc_index", "parameter_values",
               "x_lo", "x_up", "u_lo", "u_up", "costate_values")
FILE_SCALARS = ("problem_name", "transcription", "solver", "status", "message", "objective_min",
                "sense", "state_names", "control_names", "parameter_names", "t0", "tf", "log",
                "verification", "transforms")
#: The fields of a solution with algebraic states (written only when it has some).
FILE_ALGEBRAIC = ("algebraic_names", "algebraic_values_colloc", "z_lo", "z_up")


@dataclass
class Segment:
    """One mesh interval: Lagrange interpolants of states and controls.

    ``state_times``/``state_values`` (n_s, nx) support the state polynomial,
    ``control_times``/``control_values`` (n_c, nu) the control polynomial;
    ``algebraic_values`` (n_c, nz), on the control points, the polynomial of the algebraic
    states (None: the problem has none).
    """

    t_start: float
    t_end: float
    state_times: np.ndarray
    state_values: np.ndarray
    control_times: np.ndarray
    control_values: np.ndarray
    algebraic_values: np.ndarray | None = None

    def fields(self) -> dict:
        """The fields as they are saved (``algebraic_values`` only when there are any)."""
        d = dict(self.__dict__)
        if d.get("algebraic_values") is None:
            d.pop("algebraic_values", None)
        return d

    def to_dict(self) -> dict:
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self.fields().items()}

    @classmethod
    def from_dict(cls, d: dict) -> "Segment":
        nc = len(d["control_times"])
        return cls(
            float(d["t_start"]), float(d["t_end"]),
            np.asarray(d["state_times"], float), np.asarray(d["state_values"], float).reshape(len(d["state_times"]), -1),
            np.asarray(d["control_times"], float), np.asarray(d["control_values"], float).reshape(nc, -1),
            None if d.get("algebraic_values") is None else np.asarray(d["algebraic_values"], float).reshape(nc, -1),
        )


class _NamedArrays(dict):
    """A dict name -> array that reports which names exist when a key is missing."""

    def __missing__(self, key):
        raise KeyError(f"{key!r} is not one of {', '.join(self.keys()) or 'no names'}")


@dataclass
class Solution:
    """Result of :func:`ocp.solve`.

    Attributes
    ----------
    objective : float
        The objective in the problem's own sense (a maximisation problem
        reports the maximised quantity).
    final_time, initial_time : float
    status : str
        One of :data:`ocp.nlp.STATUSES`.
    success : bool
    t : ndarray
        Times of the nodes (all state points, increasing).
    states, controls : dict of name -> ndarray
        Values at ``t`` (controls at nodes that are not collocation points come
        from the interval's control polynomial, clipped to the bounds).
    parameters : dict of name -> float
    algebraics : dict of name -> ndarray
        The algebraic states at ``t`` (problems with ``algebraics``; empty otherwise): the
        values at the collocation points, elsewhere the interval's polynomial through them
        (not clipped: their bounds are checked between the nodes like the states').
    costates : dict of name -> ndarray or None
        Costate estimates at ``t`` (when the backend returns multipliers and the
        transcription provides a mapping).
    stats : dict
        ``iterations``, ``wall_time_s``, ``solve_time_s``, ``build_time_s``,
        ``n_variables``, ``n_constraints``, ...
    multiplier_data : dict or None
        The solution's NLP multipliers in mesh-independent form (costates, path and bound
        multiplier densities, point multipliers: :func:`transcriptions.multipliers.multiplier_data`),
        which warm-start a solve on another mesh (``ocp.solve(problem, guess=sol,
        warm_start=True)``, mesh refinement, prepared re-solves); ``None`` when the backend
        returns no multipliers, after a transform's inversion, and for a solution loaded
        from a file (it is not saved).
    """

    problem_name: str
    transcription: str
    solver: str
    status: str
    message: str
    objective_min: float
    sense: str
    t: np.ndarray
    state_names: list[str]
    control_names: list[str]
    parameter_names: list[str]
    state_values: np.ndarray
    control_values_colloc: np.ndarray
    colloc_index: np.ndarray
    parameter_values: np.ndarray
    t0: float
    tf: float
    segments: list[Segment]
    x_lo: np.ndarray
    x_up: np.ndarray
    u_lo: np.ndarray
    u_up: np.ndarray
    costate_values: np.ndarray | None = None
    stats: dict[str, Any] = field(default_factory=dict)
    log: str = ""
    extras: dict[str, Any] = field(default_factory=dict)
    verification: dict[str, Any] | None = None
    transforms: list[dict] = field(default_factory=list)
    multiplier_data: dict[str, Any] | None = None
    #: the values of the parameters that are not optimised (:class:`ocp.Parameter`) this solve
    #: used: a static one in its shape, a varying one at ``t`` (``(len(t),) + shape``)
    input_values: dict[str, Any] = field(default_factory=dict)
    #: a solution read from a file (:func:`ocp.load_solution`): the verification figures the file
    #: holds, as stored; :meth:`verify` recomputes them with the attached problem
    stored_verification: dict[str, Any] | None = None
    #: a problem with measurements: the solved NLP and its residuals (:class:`ocp.estimation.LeastSquares`),
    #: what :meth:`estimate` works on; None otherwise, after a transform, for a phase of a mission
    #: and for a solution loaded from a file (it is not saved)
    estimation_data: Any = field(default=None, repr=False, compare=False)
    #: the solved NLP (:class:`ocp.sensitivity.KKTPoint`: the transcribed problem, the NLP with its
    #: parameter values, the result's point and multipliers), what :meth:`sensitivity` needs; None
    #: for a solution loaded from a file, a phase of a multi-phase solution or a transformed solve
    #: (never saved, nor pickled)
    kkt_point: Any = field(default=None, repr=False, compare=False)
    #: the algebraic states (:attr:`algebraics`): names, values at the collocation points
    #: (n_colloc, nz), bounds; empty / None without algebraics
    algebraic_names: list[str] = field(default_factory=list)
    algebraic_values_colloc: np.ndarray | None = None
    z_lo: np.ndarray | None = None
    z_up: np.ndarray | None = None

    def __post_init__(self):
        self._model = None

    # -- contract fields ------------------------------------------------------------
    @property
    def objective(self) -> float:
        return -self.objective_min if self.sense == "max" else self.objective_min

    @property
    def final_time(self) -> float:
        return self.tf

    @property
    def initial_time(self) -> float:
        return self.t0

    @property
    def success(self) -> bool:
        return self.status in SUCCESS_STATUSES

    @property
    def states(self) -> dict[str, np.ndarray]:
        return _NamedArrays({n: self.state_values[:, i] for i, n in enumerate(self.state_names)})

    @property
    def controls(self) -> dict[str, np.ndarray]:
        U = self.control_values_at_nodes()
        return _NamedArrays({n: U[:, i] for i, n in enumerate(self.control_names)})

    @property
    def algebraics(self) -> dict[str, np.ndarray]:
        Z = self.algebraic_values_at_nodes()
        return _NamedArrays({n: Z[:, i] for i, n in enumerate(self.algebraic_names)})

    @property
    def parameters(self) -> dict[str, Any]:
        """Every declared parameter's value: the decision parameters (optimised, floats) and the
        parameters that are not optimised (:attr:`input_values`)."""
        return {**self.decision_parameters, **self.input_values}

    @property
    def decision_parameters(self) -> dict[str, float]:
        """The optimised parameters' values (:class:`ocp.Variable` entries of ``parameters``)."""
        return {n: float(self.parameter_values[i]) for i, n in enumerate(self.parameter_names)}

    @property
    def costates(self) -> dict[str, np.ndarray] | None:
        if self.costate_values is None:
            return None
        return _NamedArrays({n: self.costate_values[:, i] for i, n in enumerate(self.state_names)})

    @property
    def mesh_history(self) -> list[dict] | None:
        """One dict per mesh-refinement iteration (None without refinement).

        Keys: ``iteration``, ``intervals``, ``degrees``, ``boundaries`` (tau),
        ``time_boundaries``, ``errors`` (per interval), ``max_error``, ``nodes``,
        ``n_variables``, ``n_constraints``, ``nlp_iterations``, ``build_time_s``,
        ``solve_time_s``, ``wall_time_s``, ``status``, ``objective``,
        ``final_time``, ``warm_start``, ``tolerance`` (see :mod:`ocp.mesh_refinement`).
        Stored in ``extras["mesh_history"]``, so :meth:`save` keeps it.
        """
        return self.extras.get("mesh_history")

    @property
    def t_controls(self) -> np.ndarray:
        """Times of the collocation points (where the control variables live)."""
        return self.t[self.colloc_index]

    # -- model link --------------------------------------------------------------------
    def attach(self, model) -> "Solution":
        """Link the compiled problem (needed by :meth:`verify` and the Hamiltonian)."""
        self._model = model
        return self

    @property
    def model(self):
        return self._model

    # -- values --------------------------------------------------------------------------
    def control_values_at_nodes(self) -> np.ndarray:
        nu = len(self.control_names)
        U = np.full((len(self.t), nu), np.nan)
        if nu == 0:
            return U
        U[self.colloc_index] = self.control_values_colloc
        missing = np.setdiff1d(np.arange(len(self.t)), self.colloc_index)
        if missing.size:
            U[missing] = self.interpolate(self.t[missing])["controls_array"]
        return U

    def algebraic_values_at_nodes(self) -> np.ndarray:
        """The algebraic states at ``t`` (n, nz): the collocation values, elsewhere the interval's
        polynomial."""
        nz = len(self.algebraic_names)
        Z = np.full((len(self.t), nz), np.nan)
        if nz == 0:
            return Z
        Z[self.colloc_index] = self.algebraic_values_colloc
        missing = np.setdiff1d(np.arange(len(self.t)), self.colloc_index)
        if missing.size:
            Z[missing] = self.interpolate(self.t[missing])["algebraics_array"]
        return Z

    def interpolate(self, t) -> dict[str, Any]:
        """States and controls at arbitrary times ``t`` (scalar or array).

        Returns a dict with ``"t"``, ``"states"`` and ``"controls"`` (name ->
        array) and the raw arrays ``"states_array"`` (n, nx) and
        ``"controls_array"`` (n, nu); with algebraic states also ``"algebraics"`` and
        ``"algebraics_array"`` (n, nz), their polynomials (not clipped).  Times outside
        [t0, tf] are clipped.
        """
        from transcriptions.nodes import interpolation_matrix

        tt = np.atleast_1d(np.asarray(t, float))
        tt = np.clip(tt, self.t0, self.tf)
        nx, nu, nz = len(self.state_names), len(self.control_names), len(self.algebraic_names)
        Xo = np.zeros((tt.size, nx))
        Uo = np.zeros((tt.size, nu))
        Zo = np.zeros((tt.size, nz))
        ends = np.array([s.t_end for s in self.segments])
        which = np.minimum(np.searchsorted(ends, tt, side="left"), len(self.segments) - 1)
        for k in np.unique(which):
            seg = self.segments[k]
            sel = which == k
            Xo[sel] = _interp(seg.state_times, seg.state_values, tt[sel], seg, interpolation_matrix)
            if nu and len(seg.control_times):
                Uo[sel] = _interp(seg.control_times, seg.control_values, tt[sel], seg, interpolation_matrix)
            if nz and len(seg.control_times):
                Zo[sel] = _interp(seg.control_times, seg.algebraic_values, tt[sel], seg, interpolation_matrix)
        if nu:
            Uo = np.clip(Uo, self.u_lo, self.u_up)
        out = {
            "t": tt,
            "states": {n: Xo[:, i] for i, n in enumerate(self.state_names)},
            "controls": {n: Uo[:, i] for i, n in enumerate(self.control_names)},
            "states_array": Xo, "controls_array": Uo,
        }
        if nz:
            out["algebraics"] = {n: Zo[:, i] for i, n in enumerate(self.algebraic_names)}
            out["algebraics_array"] = Zo
        return out

    def control_function(self):
        """u(t) as a fast callable for scalar ``t``, returning an array of shape (nu,).

        The interval's control polynomial (barycentric form), clipped to the bounds.
        """
        from transcriptions.nodes import barycentric_weights

        ends = np.array([s.t_end for s in self.segments])
        parts = []
        for seg in self.segments:
            a, b = seg.t_start, seg.t_end
            span = (b - a) if b > a else 1.0
            xs = 2.0 * (np.asarray(seg.control_times) - a) / span - 1.0
            w = barycentric_weights(xs) if len(xs) > 1 else np.ones(len(xs))
            parts.append((a, span, xs, w, np.asarray(seg.control_values)))
        lo, up = self.u_lo, self.u_up
        nu = len(self.control_names)

        def u(t: float) -> np.ndarray:
            if nu == 0:
                return np.zeros(0)
            k = min(int(np.searchsorted(ends, t, side="left")), len(parts) - 1)
            a, span, xs, w, vals = parts[k]
            if len(xs) == 1:
                return np.clip(vals[0], lo, up)
            y = 2.0 * (t - a) / span - 1.0
            d = y - xs
            hit = np.flatnonzero(d == 0.0)
            if hit.size:
                return np.clip(vals[hit[0]], lo, up)
            r = w / d
            return np.clip((r @ vals) / r.sum(), lo, up)
        return u

    # -- checks ---------------------------------------------------------------------------
    def verify(self, rtol: float = 1e-9, atol: float = 1e-9, refresh: bool = False) -> dict[str, Any]:
        """A-posteriori check (see :func:`ocp.verify.verify_solution`); cached.

        Path constraints and bounds are checked on a dense grid of the interpolants
        (``max_path_violation``, ``max_bound_violation``, with the time and label of
        the worst one); the node-only figures are ``max_path_violation_nodes``,
        ``max_bound_violation_nodes`` and ``max_node_violation``.  Its time is
        ``stats["verify_time_s"]`` (``verify_grid_time_s`` + ``verify_propagation_time_s`` and
        the boundary checks).
        """
        if self.verification is not None and not refresh:
            return self.verification
        if self._model is None:
            from .errors import NotAttachedError

            stored = " (the file's own figures, as stored: sol.stored_verification)" \
                if self.stored_verification is not None else ""
            raise NotAttachedError(
                "this solution is not linked to its problem (loaded from a file?); pass the problem to "
                f"ocp.load_solution(path, problem) or call sol.attach(ocp.compile_problem(problem)){stored}")
        import time

        from .verify import verify_solution

        t_start = time.perf_counter()
        timings: dict[str, float] = {}
        self.verification = verify_solution(self, self._model, rtol=rtol, atol=atol, timings=timings)
        self.stats["verify_time_s"] = time.perf_counter() - t_start
        self.stats["verify_grid_time_s"] = timings["grid_time_s"]
        self.stats["verify_propagation_time_s"] = timings["propagation_time_s"]
        return self.verification

    def estimate(self, noise: str = "given"):
        """The decision parameters of a fit to measurements, their standard errors, and the residuals.

        For a problem with ``measurements`` (:class:`ocp.Measurement`): each decision parameter's
        value and standard error from the Gauss-Newton covariance of the least-squares objective
        (the inverse of its reduced Hessian at the solution, :mod:`ocp.estimation`), and per
        measurement the weighted residuals ``(y(t_k) - values_k) / sigma_k``.

        Parameters
        ----------
        noise : {"given", "estimated"}
            ``"given"``: the sigmas are the measurements' standard deviations; ``"estimated"``: the
            covariance is scaled by ``chi2 / dof`` (data with an unknown common standard deviation).

        Returns
        -------
        ocp.estimation.Estimate
            ``est["k1"].value``, ``est["k1"].standard_error``, ``est.covariance``, ``est.residuals``,
            ``est.chi2``, ``est.dof``.
        """
        from .errors import OcpError
        from .estimation import estimate

        if self.estimation_data is None:
            why = self.stats.get("estimate", "the problem has no measurements, or the solution was loaded from "
                                             "a file")
            raise OcpError(f"solution of {self.problem_name!r}: estimate() needs the least-squares data of a "
                           f"solve with measurements ({why})")
        return estimate(self.estimation_data, noise)

    def hamiltonian(self) -> np.ndarray | None:
        """The Hamiltonian L + lambda^T f at the collocation points (None without costates).

        At :attr:`t_controls`.  For a time-invariant problem H is constant;
        with a free final time it equals ``-dPhi/dtf``: 0 for a Lagrange-form
        minimum-time problem (``J = int 1 dt``), -1 for ``terminal_cost = tf``.
        Path-constraint terms ``mu^T c`` vanish by complementarity
        (``extras["path_multipliers"]`` holds ``mu`` at the collocation points);
        integral constraints add ``nu^T q`` with their constant multipliers
        ``extras["lam_integral"]``.
        """
        if self.costate_values is None or self._model is None:
            return None
        from .model import hamiltonian_function

        H = hamiltonian_function(self._model, self.extras.get("lam_integral"))
        c = self.colloc_index
        n = len(c)
        P = np.tile(self.parameter_values[:, None], (1, n))
        z = (self.algebraic_values_colloc.T,) if self.algebraic_names else ()
        return np.asarray(H.map(n)(self.state_values[c].T, self.control_values_colloc.T,
                                   self.t[c][None, :], P, self.costate_values[c].T, *z)).reshape(-1)

    def sensitivity(self, name: str | None = None, *, initial: str | None = None, final: str | None = None,
                    direction: Any = None):
        """The first-order change of this solution per unit change of the :class:`ocp.Parameter`
        ``name``, of the fixed initial value of state ``initial`` or of the fixed final value of
        state ``final`` (give exactly one), from the KKT system at the solution: one
        factorisation, no re-solve (the equations and the active-set rule: :mod:`ocp.sensitivity`).

        Valid where the active set does not change with the perturbation.  ``direction``: for a
        parameter that is not a number, the change to differentiate along (an array of its shape;
        a varying parameter's also one per node); a varying number's unit change is 1 at every node.

        Returns
        -------
        ocp.sensitivity.Sensitivity
            A dict: ``"objective"`` (float, the problem's own sense), ``"final_time"`` (float, or
            None for a fixed final time), ``"states"`` and ``"controls"`` (name -> array over
            :attr:`t`; with a free final time the nodes move with it); attributes
            ``initial_time``, ``decision_parameters``, ``weakly_active``.

        Raises
        ------
        ocp.SensitivityError
            The solution has no KKT data (loaded from a file, a phase of a multi-phase solution, a
            transformed solve), the solve did not succeed, the name is unknown or the state not
            fixed there, or the KKT matrix is singular, ill-conditioned or of the wrong inertia.
        """
        if self.kkt_point is None:
            from .errors import SensitivityError

            raise SensitivityError(
                f"solution of problem {self.problem_name!r} carries no KKT data (sol.kkt_point is None): a solution "
                "loaded from a file, a phase of a multi-phase solution and a solve with transforms have none; "
                "solve the problem again (ocp.solve or plan.solve) for its sensitivities")
        return self.kkt_point.sensitivity(self, name, initial=initial, final=final, direction=direction)

    # -- output ---------------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        return summary_record(self)

    def as_guess(self, t=None, multipliers: bool = False) -> dict[str, Any]:
        """This solution as an initial guess dict (the format of :mod:`ocp.guess`).

        ``t``: the times to sample at (default: the nodes and the control support points of
        every interval together with a uniform grid of ``max(200, 4 * len(sol.t))`` points, so
        that the next transcription's linear interpolation between the samples stays far below
        the discretisation error).
        ``multipliers``: include :attr:`multiplier_data` (``"multipliers"``) when there is any.
        ``ocp.solve(problem, guess=sol)`` does this itself; with ``warm_start=True`` it also
        passes the multipliers.
        """
        if t is None:
            grid = np.linspace(self.t0, self.tf, max(200, 4 * len(self.t)))
            supports = [np.asarray(s.control_times, float) for s in self.segments]
            t = np.unique(np.concatenate([np.asarray(self.t, float), grid] + supports))
        t = np.asarray(t, float)
        v = self.interpolate(t)
        g: dict[str, Any] = {"t": t, "t0": float(self.t0), "tf": float(self.tf),
                             "states": {n: np.asarray(a) for n, a in v["states"].items()},
                             "controls": {n: np.asarray(a) for n, a in v["controls"].items()},
                             "parameters": dict(self.decision_parameters)}
        if self.algebraic_names:
            g["algebraics"] = {n: np.asarray(a) for n, a in v["algebraics"].items()}
        if multipliers and self.multiplier_data is not None:
            g["multipliers"] = self.multiplier_data
        return g

    def plot(self, directory=None):
        """The figures of this solution (:func:`ocp.plotting.plot_solution`): states, controls,
        the problem's ``plot_groups``, its x-y (``trajectory_2d``) and 3-D (``trajectory_3d``)
        paths; axes with the declared units.

        Returns a :class:`ocp.plotting.Figures` (name -> ``matplotlib.figure.Figure``); with
        ``directory`` the figures are also written there as PNG files (``.paths``).
        """
        from .plotting import plot_solution

        return plot_solution(self, directory)

    def to_dict(self) -> dict:
        """A JSON-ready dictionary of every field (the file format :data:`FORMAT`)."""
        d = {"format": FORMAT, "format_version": FORMAT_VERSION}
        for k in FILE_ARRAYS + FILE_SCALARS + (FILE_ALGEBRAIC if self.algebraic_names else ()):
            d[k] = encode(getattr(self, k))
        if self.verification is None:        # a loaded solution not verified again keeps the file's figures
            d["verification"] = encode(self.stored_verification)
        d["segments"] = [encode(s.fields()) for s in self.segments]
        d["stats"] = encode(self.stats)
        d["extras"] = encode(self.extras)
        d["input_values"] = encode(self.input_values)
        return d

    def save(self, path) -> None:
        """Write the solution to ``path`` (JSON, versioned, with a checksum of its content, atomic;
        :func:`ocp.load_solution` reads and checks it)."""
        import json

        write_text_atomic(path, json.dumps(with_checksum(self.to_dict()), allow_nan=True))

    def __repr__(self) -> str:
        return (f"Solution(problem={self.problem_name!r}, transcription={self.transcription!r}, "
                f"solver={self.solver!r}, status={self.status!r}, objective={self.objective:.10g}, "
                f"final_time={self.tf:.10g})")


def summary_record(sol) -> dict[str, Any]:
    """The summary of a solution (single- or multi-phase): the CLI's ``--json`` record."""
    v = sol.verification or getattr(sol, "stored_verification", None) or {}
    st = sol.stats
    return {
        "problem": sol.problem_name, "transcription": sol.transcription, "solver": sol.solver,
        "nodes": st.get("nodes"), "status": sol.status, "success": sol.success,
        "objective": _num(sol.objective), "final_time": _num(sol.final_time),
        "terminal_error": _num(v.get("terminal_error", math.nan)),
        "max_path_violation": _num(v.get("max_path_violation", math.nan)),
        "propagation_error": _num(v.get("propagation_error", math.nan)),
        "iterations": int(st.get("iterations", 0)),
        "wall_time_s": _num(st.get("wall_time_s", math.nan)),
        "solve_time_s": _num(st.get("solve_time_s", math.nan)),
        "n_variables": int(st.get("n_variables", 0)),
        "n_constraints": int(st.get("n_constraints", 0)),
        # the mesh, so that a run can be reproduced: ocp.solve(..., nodes=, mesh=)
        "intervals": st.get("intervals"),
        "mesh": st.get("mesh"),
        # the bounds between the nodes (dense grid) and the verification's share of wall_time_s
        "max_bound_violation": _num(v.get("max_bound_violation", math.nan)),
        "verify_time_s": _num(st.get("verify_time_s", math.nan)),
        # every declared parameter's value (decision and per-solve ones; arrays as lists)
        "parameters": {k: (np.asarray(x).tolist() if np.ndim(x) else _num(x)) for k, x in sol.parameters.items()},
        # a DAE's: the largest residual of the algebraic equations between the nodes
        **({"algebraic_residual": _num(v.get("algebraic_residual", math.nan))}
           if getattr(sol, "algebraic_names", None) else {}),
    }


def _num(v):
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _interp(times, values, tt, seg, interpolation_matrix):
    if len(times) == 1:
        return np.repeat(values[:1], len(tt), axis=0)
    a, b = seg.t_start, seg.t_end
    span = (b - a) if b > a else 1.0
    xs = 2.0 * (np.asarray(times) - a) / span - 1.0
    ys = 2.0 * (tt - a) / span - 1.0
    return interpolation_matrix(xs, ys) @ values
