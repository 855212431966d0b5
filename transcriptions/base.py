"""The shared assembly of every direct-collocation transcription.

A method module only says, for one interval in local time xi in [-1, 1]:

* which points the interval has (sorted, including -1 and +1; every point
  carries a state),
* at which of them the controls live and the dynamics are evaluated
  (the collocation points),
* the linear defect relation ``A @ X - (h/2) * B @ F = 0`` between the
  states ``X`` at the points and the dynamics ``F`` at the collocation points
  (``h`` the interval's physical length),
* quadrature weights for the running cost, and which points carry the state
  and control interpolants.

That is the :class:`Scheme`.  :class:`Transcription` does the rest, the same
for all methods, in stages that are functions of their own (in
:mod:`transcriptions.assembly` unless another module is named), run in this order
by :meth:`Transcription.transcribe`:

1. layout (:meth:`Transcription.layout`): the mesh's points (intervals share their
   end points) and where every variable sits in the decision vector; free mesh points
   join it at its end (:func:`transcriptions.timing.lay_out_free_boundaries`);
2. start: the initial guess on the points (:meth:`Transcription.initial_guess`,
   :class:`~transcriptions.assembly.StartPoint`), checked finite at the collocation
   points (:func:`~transcriptions.assembly.check_start_finite`);
3. variables and scaling: the variables' scales
   (:func:`~transcriptions.assembly.variable_scales`), and their bounds (fixed
   boundary values, fixed controls, the free mesh points' intervals), start and scale
   in the decision vector (:func:`~transcriptions.assembly.decision_vector`);
4. symbols: the scaled decision vector and the physical quantities as expressions of
   it, the problem's functions mapped over all collocation points at once
   (:func:`~transcriptions.assembly.symbols`);
5. defects: ``A X - (h/2) B F`` of every interval, the first rows of ``g``
   (:func:`~transcriptions.assembly.defect_matrices`,
   :func:`~transcriptions.assembly.add_defects`);
6. constraint rows, after the defects in this order: path constraints at the
   collocation points, boundary constraints, the time order ``tf - t0 > 0`` (both
   free), the order of neighbouring free mesh points, integral constraints
   (``add_path_rows``, ``add_boundary_rows``, ``add_time_order_row``,
   ``add_boundary_order_rows``, ``add_integral_rows``), each block scaled by its
   own size at the guess and recorded in :class:`~transcriptions.assembly.ConstraintRows`
   and the layout's ``*_rows``;
7. objective: ``Phi + (tf - t0)/2 sum_c w_c L_c``, the measurements' least-squares terms
   read from the polynomials at their times (:mod:`transcriptions.measurements`), and its
   scale (:func:`~transcriptions.assembly.objective`,
   :func:`~transcriptions.assembly.objective_scale_at`);
8. derivatives: on a fixed mesh the exact ones from the NLP's structure, built when a
   backend asks (:mod:`transcriptions.derivatives`); else the backend's AD of the graph;
9. the :class:`ocp.nlp.NLP` in a :class:`TranscribedProblem`, whose
   :meth:`TranscribedProblem.solution` makes the :class:`ocp.Solution` of a result
   (:mod:`transcriptions.extraction`).

Wherever the mesh's boundaries enter -- the points' ``tau``, the quadrature weights,
the interval lengths in the defects, the bounds and order of free mesh points, the
solved mesh -- a stage asks the layout's timing (:func:`transcriptions.timing.mesh_timing`:
:class:`~transcriptions.timing.FixedMesh`, or :class:`~transcriptions.timing.FreeMesh`
with free mesh points), the one place that knows whether mesh points are free.

Hooks a subclass provides, in the order the front end uses them:

1. ``scheme(n)`` -> :class:`Scheme` for an interval with ``n`` nodes;
2. (optional) ``default_nodes`` and ``min_nodes`` class attributes;
3. (optional) ``costates(layout, lam_defect, h)`` -> costate estimates at the
   points from the multipliers of the physical defects ``A X - (h/2) B F``
   (:func:`transcriptions.costates.collocation_costates` is the shared mapping).
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ocp.errors import MethodOptionError, unknown_option
from ocp.model import ProblemModel, split_parameters
from ocp.nlp import NLP
from ocp.parameters import bind_model, recorded_values

from .assembly import (ConstraintRows, StartPoint, add_algebraic_rows, add_boundary_order_rows, add_boundary_rows,
                       add_defects, add_integral_rows, add_path_rows, add_time_order_row, algebraic_start, along,
                       check_final_values, check_start_finite, check_start_index_one, decision_vector, defect_matrices, middle,
                       objective, objective_scale_at, parameter_vector, place_start, symbols, variable_scales)
from .derivatives import StructureData, has_structure, structured_functions
from .extraction import (algebraic_fields, estimate_costates, multiplier_extras, solution_segments,
                         solution_stats, warm_start_data)
from .measurements import least_squares_data, measurement_objective, measurement_sampling
from .mesh import as_degrees, mesh_boundaries
from .timing import check_free_boundaries, lay_out_free_boundaries, mesh_timing


@dataclass
class Scheme:
    """A collocation scheme on one interval, in local time xi in [-1, 1].

    Attributes
    ----------
    points : ndarray, shape (n_p,)
        Sorted local times of the interval's points; first -1, last +1.
    control : ndarray of bool, shape (n_p,)
        Which points are collocation points (carry controls, dynamics evaluated).
    A : ndarray, shape (n_d, n_p)
        Defect matrix on the states at the points.
    B : ndarray, shape (n_d, n_c)
        Defect matrix on the dynamics at the collocation points.
    weights : ndarray, shape (n_c,)
        Quadrature weights on the collocation points (sum 2).
    state_interp : ndarray of bool, shape (n_p,)
        Points that support the state interpolant (Lagrange polynomial).
    """

    points: np.ndarray
    control: np.ndarray
    A: np.ndarray
    B: np.ndarray
    weights: np.ndarray
    state_interp: np.ndarray

    def __post_init__(self):
        self.points = np.asarray(self.points, float)
        self.control = np.asarray(self.control, bool)
        self.state_interp = np.asarray(self.state_interp, bool)
        n_p, n_c = len(self.points), int(self.control.sum())
        assert self.points[0] == -1.0 and self.points[-1] == 1.0, "scheme points must span [-1, 1]"
        assert self.A.shape[1] == n_p and self.B.shape == (self.A.shape[0], n_c)
        assert self.weights.shape == (n_c,)

    def read_only(self) -> "Scheme":
        """This scheme with its arrays marked read-only, so that one instance can be shared (the
        schemes of a transcription are cached by degree: a mesh asks for each many times)."""
        for array in (self.points, self.control, self.A, self.B, self.weights, self.state_interp):
            array.setflags(write=False)
        return self


@dataclass
class Layout:
    """Where everything sits in the decision vector, and the mesh.

    ``tau`` are the normalised times of the global points (intervals share
    their end points); ``x_index[:, j]`` and ``u_index[:, c]`` index the states
    at point ``j`` and the controls at collocation point ``c`` (global point
    ``colloc[c]``); ``z_index[:, c]`` the algebraic states there (after the controls).
    """

    boundaries: np.ndarray
    degrees: list[int]
    schemes: list[Scheme]
    tau: np.ndarray
    interval_points: list[np.ndarray]   # global point ids of each interval
    interval_colloc: list[np.ndarray]   # positions in `colloc` of each interval's collocation points
    colloc: np.ndarray                  # global point ids that carry controls
    x_index: np.ndarray                 # (nx, n_points)
    u_index: np.ndarray                 # (nu, n_colloc)
    p_index: np.ndarray
    t0_index: int | None
    tf_index: int | None
    n: int
    defect_rows: np.ndarray = field(default_factory=lambda: np.zeros(0, int))  # (nx, n_defects) rows in g
    algebraic_rows: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), int))  # (nz, n_colloc)
    path_rows: np.ndarray = field(default_factory=lambda: np.zeros(0, int))    # (n_path, n_colloc)
    boundary_rows: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    integral_rows: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    defect_interval: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    # free mesh points: boundary ids (1..K-1) that are decision variables, their V indices and
    # tau bounds, and the linear maps tau = tau_map @ b, quadrature weights = quad_map @ b (b: all K+1 boundaries)
    free_boundaries: list = field(default_factory=list)
    b_index: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    b_lower: np.ndarray = field(default_factory=lambda: np.zeros(0))
    b_upper: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tau_map: Any = None
    quad_map: Any = None
    z_index: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), int))   # (nz, n_colloc)


class Transcription:
    """Base class of direct-collocation transcriptions (see the module docstring).

    Parameters
    ----------
    nodes : int or sequence of int, optional
        Nodes per interval (the meaning is the method's: collocation points for
        pseudospectral methods, segments for low-order methods).
    intervals : int
        Number of uniform mesh intervals.
    mesh : sequence of float, optional
        Relative interval lengths; overrides ``intervals``.
    """

    name: str = "base"
    default_nodes: int = 30
    min_nodes: int = 1
    #: options this transcription accepts (name -> default)
    #: ``structured``: build the NLP from its structure (exact derivatives at SX speed,
    #: :mod:`transcriptions.structure`; meshes without free mesh points); False: CasADi's AD
    #: of the MX expression graph; ``constant_controls``: one value of each control per mesh
    #: interval (a zero-order hold: every collocation point of the interval reads the same
    #: variables), for schemes whose collocation points belong to one interval (LG, LGR)
    option_defaults: dict[str, Any] = {"scale": True, "structured": True, "constant_controls": False}
    #: the shared assembly integrates ``integral_constraints`` (a capability the front end checks)
    supports_integral_constraints: bool = True
    #: the shared assembly fits ``measurements`` (:mod:`transcriptions.measurements`)
    supports_measurements: bool = True
    #: the shared assembly handles algebraic states (a problem's ``algebraics``: variables and
    #: equation rows at the collocation points); a subclass that builds its NLP otherwise sets
    #: this False until it does
    supports_algebraics: bool = True

    def __init__(self, nodes: int | Sequence[int] | None = None, intervals: int = 1,
                 mesh: Sequence[float] | None = None, **options: Any):
        free = options.pop("free_boundaries", None)
        #: {interval k: {control index: value}}: controls fixed on an interval (a known bang arc)
        self.fixed_controls = {int(k): {int(i): float(v) for i, v in d.items()}
                               for k, d in (options.pop("fixed_controls", None) or {}).items()}
        self.min_boundary_gap = float(options.pop("min_boundary_gap", 1e-6))
        self.nodes = self.default_nodes if nodes is None else nodes
        if isinstance(self.nodes, bool) or not isinstance(self.nodes, (int, np.integer, list, tuple, np.ndarray)):
            raise MethodOptionError(f"nodes must be a whole number >= {self.min_nodes}, got {nodes!r}")
        if isinstance(self.nodes, np.integer):        # numpy integers are whole numbers too
            self.nodes = int(self.nodes)
        elif isinstance(self.nodes, (list, tuple, np.ndarray)):
            self.nodes = [int(n) if isinstance(n, (int, np.integer)) and not isinstance(n, bool) else n
                          for n in np.asarray(self.nodes, dtype=object).reshape(-1)]
        self.boundaries = mesh_boundaries(intervals, mesh)
        self.degrees = as_degrees(self.nodes, len(self.boundaries) - 1, self.min_nodes)
        self.free_boundaries = check_free_boundaries(free, self.boundaries, self.min_boundary_gap)
        self.options = dict(self.option_defaults)
        for key, value in options.items():
            if key not in self.option_defaults:
                raise unknown_option(f"transcription {self.name!r}", key, self.option_defaults)
            self.options[key] = value

    # -- hooks ------------------------------------------------------------------------
    def scheme(self, n: int) -> Scheme:
        """The collocation scheme of one interval with ``n`` nodes."""
        raise NotImplementedError(f"transcription {self.name!r} must implement scheme(n)")

    def costates(self, layout: Layout, lam_defect: np.ndarray, h: np.ndarray) -> np.ndarray | None:
        """Costate estimates (nx, n_points) from the defect multipliers; None if unknown."""
        return None

    @property
    def intervals(self) -> int:
        return len(self.boundaries) - 1

    @classmethod
    def laid_out(cls, degrees: Sequence[int], boundaries: np.ndarray) -> tuple[np.ndarray, list[int]]:
        """The mesh ``(boundaries, degrees)`` in the intervals this transcription lays out.

        A mesh interval of degree ``d`` is one interval of the layout here; a segment
        transcription (:class:`transcriptions.segments.SegmentTranscription`) turns it into
        ``d`` one-step segments.  The result is the mesh that ``cls(nodes=degrees,
        mesh=np.diff(boundaries))`` lays out, so that a mesh kept in these intervals pairs
        each interval with its own error estimate.
        """
        return np.asarray(boundaries, float), [int(d) for d in degrees]

    def points(self) -> np.ndarray:
        """The normalised times tau in [-1, 1] of every point of this mesh, increasing: the
        points that carry a state, in the order of :meth:`layout` (intervals share their end
        points)."""
        schemes = {n: self.scheme(n) for n in dict.fromkeys(self.degrees)}
        b = self.boundaries
        tau = [b[k] + (schemes[n].points + 1.0) * 0.5 * (b[k + 1] - b[k]) for k, n in enumerate(self.degrees)]
        return np.unique(np.concatenate(tau))

    def size_estimate(self, model: ProblemModel) -> tuple[int, int]:
        """``(variables, constraints)`` of the NLP this mesh gives ``model``, counted from the
        schemes of its degrees without laying anything out (within a few entries: shared end
        points counted as :meth:`layout` shares them, each collocation point once): what the
        front end checks against the memory limit (:mod:`ocp.resources`) before building."""
        from collections import Counter

        per_degree = {n: self.scheme(n) for n in dict.fromkeys(self.degrees)}
        points, colloc = 1, 0
        for n, count in Counter(self.degrees).items():
            points += count * (len(per_degree[n].points) - 1)
            colloc += count * int(np.count_nonzero(per_degree[n].control))
        if all(sc.control[0] and sc.control[-1] for sc in per_degree.values()):
            colloc -= len(self.degrees) - 1          # adjacent intervals share a control point
        n_path = len(model.path_lo) if model.path is not None else 0
        variables = model.nx * points + model.nu * colloc + model.np_ + 2
        constraints = model.nx * (points - 1) + n_path * colloc + len(model.boundary_lo)
        return int(variables), int(constraints)

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "nodes": self.nodes, "intervals": self.intervals,
                "mesh": self.boundaries.tolist(), **self.options}

    # -- layout -----------------------------------------------------------------------
    def layout(self, model: ProblemModel) -> Layout:
        # one scheme per distinct degree (a scheme is a function of n only; computing it for every
        # interval was 85 % of robot-arm's transcription time at 100 intervals)
        by_degree = {n: self.scheme(n) for n in dict.fromkeys(self.degrees)}
        schemes = [by_degree[n] for n in self.degrees]
        b = self.boundaries
        tau, ipoints, is_ctrl = [], [], []
        for k, sc in enumerate(schemes):
            gl = b[k] + (sc.points + 1.0) * 0.5 * (b[k + 1] - b[k])
            ids = np.empty(len(sc.points), int)
            start = 0
            if k > 0:  # the first point is the previous interval's last one
                ids[0] = len(tau) - 1
                is_ctrl[-1] = is_ctrl[-1] or bool(sc.control[0])
                start = 1
            for j in range(start, len(sc.points)):
                ids[j] = len(tau)
                tau.append(gl[j] if j < len(sc.points) - 1 else b[k + 1])
                is_ctrl.append(bool(sc.control[j]))
            ipoints.append(ids)
        tau = np.asarray(tau)
        tau[0] = -1.0
        is_ctrl = np.asarray(is_ctrl, bool)
        colloc = np.flatnonzero(is_ctrl)
        pos = -np.ones(len(tau), int)
        pos[colloc] = np.arange(len(colloc))
        icolloc = [pos[ids[sc.control]] for ids, sc in zip(ipoints, schemes)]

        nx, nu, npar = model.nx, model.nu, model.np_
        n = 0
        p_index = np.arange(n, n + npar); n += npar
        t0_index = tf_index = None
        if model.t0.free:
            t0_index = n; n += 1
        if model.tf.free:
            tf_index = n; n += 1
        nz = model.nz
        x_index = np.zeros((nx, len(tau)), int)
        u_index = np.zeros((nu, len(colloc)), int)
        z_index = np.zeros((nz, len(colloc)), int)
        held = self.held_controls(schemes, icolloc, len(colloc))
        for j in range(len(tau)):
            x_index[:, j] = np.arange(n, n + nx); n += nx
            if is_ctrl[j]:
                c = pos[j]
                if held is None or held[c] == c:
                    u_index[:, c] = np.arange(n, n + nu); n += nu
                else:                         # the interval's first collocation point's variables
                    u_index[:, c] = u_index[:, held[c]]
                z_index[:, c] = np.arange(n, n + nz); n += nz
        lay = Layout(b, list(self.degrees), schemes, tau, ipoints, icolloc, colloc,
                     x_index, u_index, p_index, t0_index, tf_index, n, z_index=z_index)
        if self.free_boundaries:
            # free mesh points (Agamawi, Hager & Rao 2020): the boundaries listed are decision
            # variables; the points' tau and the interval lengths are linear in them
            lay_out_free_boundaries(lay, self.free_boundaries)
        return lay

    def held_controls(self, schemes: Sequence[Scheme], icolloc: Sequence[np.ndarray], n_colloc: int):
        """With the option ``constant_controls``: for each collocation point, the first collocation
        point of its interval (whose control variables it reads); None without the option.

        Raises
        ------
        MethodOptionError
            A scheme with collocation points at both ends of its interval (trapezoidal,
            Hermite-Simpson): there a shared end point would belong to two intervals.
        """
        if not self.options.get("constant_controls"):
            return None
        if any(sc.control[0] and sc.control[-1] for sc in schemes):
            raise MethodOptionError(
                f"transcription {self.name!r}: constant_controls needs collocation points that belong to one "
                "interval, but this scheme collocates at both ends of an interval (shared with the "
                "neighbours); use 'lg' or 'lgr'")
        held = np.arange(n_colloc)
        for cids in icolloc:
            if len(cids):
                held[cids] = cids[0]
        return held

    # -- guess ------------------------------------------------------------------------
    def initial_guess(self, model: ProblemModel, layout: Layout, guess: dict | None = None):
        """Physical guess: (t0, tf, p, X (nx, n_points), U (nu, n_colloc)) (:func:`layout_guess`)."""
        return layout_guess(model, layout, guess)

    # -- assembly ---------------------------------------------------------------------
    def transcribe(self, model: ProblemModel, guess: dict | None = None) -> "TranscribedProblem":
        """Build the scaled NLP of ``model`` on this transcription's mesh (the stages of the
        module docstring, :mod:`transcriptions.assembly`)."""
        t_start = time.perf_counter()
        lay = self.layout(model)
        timing = mesh_timing(lay)
        start = StartPoint(lay, *self.initial_guess(model, lay, guess))
        p_value = parameter_vector(model, start, f"problem {model.name!r}")
        start.Z = algebraic_start(model, start, guess)
        check_start_finite(model, start)
        check_final_values(model, start)
        use_scale = bool(self.options.get("scale", True))
        scales = variable_scales(model, start, use_scale)
        check_start_index_one(model, start, (scales.x, scales.u, scales.z))
        box = decision_vector(model, start, scales, self.fixed_controls, timing)
        sym = symbols(model, lay, box.x_scale, timing, p_value)
        quadrature = timing.quadrature()

        defects = defect_matrices(lay, timing)
        rows = ConstraintRows()
        lay.defect_rows = add_defects(rows, model, sym, defects, scales.x, timing)
        lay.algebraic_rows = add_algebraic_rows(rows, model, sym, start, use_scale)
        lay.path_rows = add_path_rows(rows, model, sym, start, use_scale)
        lay.boundary_rows = add_boundary_rows(rows, model, sym, start, use_scale)
        add_time_order_row(rows, sym, lay, scales.tf)
        add_boundary_order_rows(rows, sym, timing, self.min_boundary_gap)
        lay.integral_rows = add_integral_rows(rows, model, sym, start, quadrature, use_scale,
                                              f"transcription {self.name!r}")
        lay.defect_interval = defects.interval

        samplings = measurement_sampling(model, lay)
        fit, residuals = measurement_objective(model, sym, samplings)
        J = objective(model, sym, len(lay.colloc))
        if samplings:
            J = J + fit
        fs = objective_scale_at(model, sym, J, box.x0 / box.x_scale, use_scale)
        derivatives = None
        if timing.structured and has_structure(rows.rows) and bool(self.options.get("structured", True)):
            # f and g stay the expression graph (what every backend evaluates or differentiates
            # itself); a backend that asks for ``nlp.derivatives`` gets the structure's exact
            # ones, built then (the IPOPT backend does not ask below 100 variables)
            data = StructureData(model, lay, box.x_scale.copy(), np.array(scales.x), defects,
                                 np.array(quadrature), dict(rows.rows), rows.g_scale(), fs, scales.tf,
                                 samplings, np.array(scales.z))
            derivatives = functools.partial(structured_functions, sym.V, sym.inputs, data)
        lbg, ubg = rows.bounds()
        nlp = NLP(
            x=sym.V, f=J / fs, g=rows.g(),
            lbx=box.lbx / box.x_scale, ubx=box.ubx / box.x_scale, lbg=lbg, ubg=ubg,
            x0=box.x0 / box.x_scale, x_scale=box.x_scale, g_scale=rows.g_scale(), f_scale=fs,
            meta={"transcription": self.name, "problem": model.name, **measurement_meta(sym, samplings, residuals)},
            derivative_functions=derivatives, p=sym.inputs, p_value=sym.input_values,
        )
        return TranscribedProblem(self, model, lay, nlp, quadrature, time.perf_counter() - t_start)

    # -- extraction -------------------------------------------------------------------
    def unpack(self, model: ProblemModel, lay: Layout, xphys: np.ndarray):
        """Physical (t0, tf, p, X, U) from an unscaled decision vector (:func:`unpack_decision`)."""
        return unpack_decision(model, lay, xphys)


@dataclass
class TranscribedProblem:
    """A transcription's NLP with everything needed to map results back."""

    transcription: Transcription
    model: ProblemModel
    layout: Layout
    nlp: NLP
    quadrature: np.ndarray
    build_time: float

    def endpoints(self) -> dict[str, Any]:
        """Where the phase ends sit in the decision vector (for multi-phase composition).

        Returns
        -------
        dict
            ``"t0"``, ``"tf"``: an index into ``nlp.x`` or the fixed time (a float);
            ``"x0"``, ``"xf"`` (nx,) and ``"p"`` (np,): index arrays.  The physical
            value of an index ``i`` is ``x[i] * nlp.x_scale[i]``.
        """
        lay, model = self.layout, self.model
        return {
            "t0": lay.t0_index if lay.t0_index is not None else float(model.t0.fixed),
            "tf": lay.tf_index if lay.tf_index is not None else float(model.tf.fixed),
            "x0": np.asarray(lay.x_index[:, 0], int), "xf": np.asarray(lay.x_index[:, -1], int),
            "p": np.asarray(lay.p_index, int),
        }

    def retarget(self, model: ProblemModel, guess: dict | None = None) -> "TranscribedProblem":
        """This transcribed problem with ``model``'s fixed initial/final values and a new start.

        ``model`` is this problem's model with other ``initial_index/value`` and
        ``final_index/value`` (:func:`ocp.prepare`).  Fixed boundary values are bounds of
        the first and last state variables, so only ``lbx``, ``ubx`` and ``x0`` change:
        the NLP keeps its structure (:meth:`ocp.nlp.NLP.with_values`), its scaling and its
        derivative functions.  The start point is ``guess`` (or the problem's guess)
        through :meth:`Transcription.initial_guess`; the parameter values are ``model``'s
        ``input_values`` (:class:`ocp.Parameter`: values only, the NLP's input ``p``).
        """
        import dataclasses

        tr, lay, nlp = self.transcription, self.layout, self.nlp
        xs = nlp.x_scale
        start = self.start_point(model, guess)
        p_value = parameter_vector(model, start, f"problem {model.name!r}")
        start.Z = algebraic_start(model, start, guess)
        check_start_finite(model, start)
        check_final_values(model, start)
        if model.nz:
            check_start_index_one(model, start, tuple(xs[index[:, 0]] if index.size else np.zeros(0)
                                                      for index in (lay.x_index, lay.u_index, lay.z_index)))
        x0 = nlp.unscale_x(nlp.x0)
        place_start(x0, start, tr.fixed_controls)
        lbx, ubx = nlp.lbx.copy(), nlp.ubx.copy()
        for col, idx, val in ((0, model.initial_index, model.initial_value),
                              (-1, model.final_index, model.final_value)):
            ids = lay.x_index[:, col]
            lbx[ids], ubx[ids] = model.x_lo / xs[ids], model.x_up / xs[ids]
            lbx[ids[idx]] = ubx[ids[idx]] = np.asarray(val, float) / xs[ids[idx]]
        new = nlp.with_values(x0=x0 / xs, lbx=lbx, ubx=ubx, lam_g0=None, lam_x0=None, p_value=p_value)
        return dataclasses.replace(self, model=model, nlp=new, build_time=0.0)

    def start_point(self, model: ProblemModel, guess: dict | None = None) -> StartPoint:
        """The start point of :meth:`retarget` on this layout (:meth:`Transcription.initial_guess`)."""
        return StartPoint(self.layout, *self.transcription.initial_guess(model, self.layout, guess))

    def initial_multipliers(self, data: dict) -> tuple[np.ndarray, np.ndarray]:
        """Scaled ``(lam_g0, lam_x0)`` of this NLP from another solution's multiplier data
        (:func:`transcriptions.multipliers.initial_multipliers`; a warm start)."""
        from .multipliers import initial_multipliers

        return initial_multipliers(self, data)

    def solution(self, result, wall_time: float | None = None):
        """The :class:`ocp.Solution` of an :class:`ocp.nlp.NLPResult` (the parts of
        :mod:`transcriptions.extraction`, on the solved mesh)."""
        from ocp.solution import Solution

        tr, model, nlp = self.transcription, self.model, self.nlp
        xphys = nlp.unscale_x(result.x)
        t0, tf, P, X, U = tr.unpack(model, self.layout, xphys)
        Z = np.asarray(xphys[self.layout.z_index], float) if model.nz else None
        lay, quadrature = mesh_timing(self.layout).solved(xphys, self.quadrature)
        times = t0 + (tf - t0) * (lay.tau + 1.0) * 0.5
        lam_g, lam_x = nlp.unscale_multipliers(result.lam_g, result.lam_x)
        costates = estimate_costates(tr, lay, lam_g, t0, tf)
        sol = Solution(
            problem_name=model.name,
            transcription=tr.name,
            solver=result.backend,
            status=result.status,
            message=result.message,
            objective_min=float(result.f) * nlp.f_scale,
            sense=getattr(model.problem, "sense", "min"),
            t=times,
            state_names=list(model.state_names),
            control_names=list(model.control_names),
            parameter_names=list(model.parameter_names),
            state_values=X.T.copy(),
            control_values_colloc=U.T.copy(),
            colloc_index=lay.colloc.copy(),
            parameter_values=P.copy(),
            t0=t0, tf=tf,
            segments=solution_segments(lay, times, X, U, Z),
            x_lo=model.x_lo, x_up=model.x_up, u_lo=model.u_lo, u_up=model.u_up,
            **algebraic_fields(model, Z),
            costate_values=None if costates is None else np.asarray(costates).T.copy(),
            stats=solution_stats(self, result, lay, wall_time),
            log=result.log,
            # for warm starts on another mesh (mesh refinement)
            multiplier_data=warm_start_data(self, lam_g, lam_x, t0, tf, lay, quadrature, costates),
        )
        sol.extras.update(multiplier_extras(lay, lam_g, lam_x, (tf - t0) * 0.5 * quadrature))
        sol.estimation_data = least_squares_data(self, result)
        if model.inputs:         # the values of the parameters that are not optimised, and the functions at them
            sol.input_values = recorded_values(model.inputs, nlp.p_value, len(times))
            model = bind_model(model, sol.input_values, times)
        sol.attach(model)
        return sol


def measurement_meta(sym, samplings: list, residuals) -> dict:
    """The NLP's record of its measurements: how many, and the weighted residuals as a function
    of ``(x, p)`` (for :meth:`ocp.Solution.estimate`)."""
    if not samplings:
        return {}
    import casadi as ca

    return {"measurements": len(samplings),
            "measurement_residuals": ca.Function("measurement_residuals", [sym.V, sym.inputs], [residuals])}


def layout_guess(model: ProblemModel, layout: "Layout", guess: dict | None = None,
                 control_tau: np.ndarray | None = None):
    """The physical initial guess on ``layout``: (t0, tf, p, X (nx, n_points), U (nu, n_colloc)).

    The problem's ``guess()`` updated by ``guess`` (names checked), placed on the layout's points
    (``layout.tau``) and control points (``layout.colloc``; ``control_tau``: the normalised times
    to read each control column's guess at instead, e.g. the middle of an interval whose control
    is constant); what neither gives is a straight line between fixed boundary values or the
    middle of the bounds.  Every value is clipped to its bounds, fixed boundary values are exact.
    """
    from ocp.guess import merged_guess

    g = merged_guess(model, guess)
    # a fixed time stays fixed (a guess's t0/tf only place its arrays on the time axis)
    t0 = float(g.get("t0", model.t0.guess)) if model.t0.free else float(model.t0.fixed)
    tf = float(g.get("tf", model.tf.guess)) if model.tf.free else float(model.tf.fixed)
    tg = g.get("t")
    if tg is not None and "tf" not in g and model.tf.free:
        tf = float(np.asarray(tg, float)[-1])
    if model.tf.free:
        tf = min(max(tf, model.tf.lower), model.tf.upper)
    if model.t0.free:
        t0 = min(max(t0, model.t0.lower), model.t0.upper)
    times = t0 + (tf - t0) * (layout.tau + 1.0) * 0.5
    X = np.zeros((model.nx, len(layout.tau)))
    s_given = g.get("states", {}) or {}
    for i, name in enumerate(model.state_names):
        if name in s_given:
            X[i] = along(s_given[name], tg, times, name)
            continue
        var = model.problem.states[i]
        start = _fixed(model.initial_index, model.initial_value, i)
        end = _fixed(model.final_index, model.final_value, i)
        mid = var.guess if var.guess is not None else middle(model.x_lo[i], model.x_up[i])
        start = mid if start is None else start
        end = (mid if var.guess is not None or start is None else start) if end is None else end
        X[i] = start + (end - start) * (layout.tau + 1.0) * 0.5
    U = np.zeros((model.nu, len(layout.colloc)))
    c_given = g.get("controls", {}) or {}
    ctimes = times[layout.colloc] if control_tau is None else t0 + (tf - t0) * (np.asarray(control_tau) + 1.0) * 0.5
    for i, name in enumerate(model.control_names):
        if name in c_given:
            U[i] = along(c_given[name], tg, ctimes, name)
        else:
            var = model.problem.controls[i]
            U[i] = var.guess if var.guess is not None else middle(model.u_lo[i], model.u_up[i])
    p_given = g.get("parameters", {}) or {}
    P = np.array([
        float(p_given[v.name]) if v.name in p_given else
        (v.guess if v.guess is not None else middle(model.p_lo[i], model.p_up[i]))
        for i, v in enumerate(split_parameters(model.problem)[0])
    ], float)
    X = np.clip(X, model.x_lo[:, None], model.x_up[:, None])
    X[model.initial_index, 0] = model.initial_value
    X[model.final_index, -1] = model.final_value
    U = np.clip(U, model.u_lo[:, None], model.u_up[:, None])
    P = np.clip(P, model.p_lo, model.p_up) if len(P) else P
    return t0, tf, P, X, U


def unpack_decision(model: ProblemModel, lay: "Layout", xphys: np.ndarray):
    """Physical (t0, tf, p, X, U) from an unscaled decision vector laid out as ``lay``."""
    t0 = float(xphys[lay.t0_index]) if lay.t0_index is not None else float(model.t0.fixed)
    tf = float(xphys[lay.tf_index]) if lay.tf_index is not None else float(model.tf.fixed)
    P = xphys[lay.p_index] if model.np_ else np.zeros(0)
    X = xphys[lay.x_index]
    U = xphys[lay.u_index] if model.nu else np.zeros((0, len(lay.colloc)))
    return t0, tf, np.asarray(P, float), np.asarray(X, float), np.asarray(U, float)


def _fixed(index: np.ndarray, value: np.ndarray, i: int):
    hit = np.flatnonzero(index == i)
    return float(value[hit[0]]) if hit.size else None
