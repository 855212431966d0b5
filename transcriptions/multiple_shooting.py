"""Direct multiple shooting: the states at the interval boundaries, an integrator in between.

``ocp.solve(problem, transcription="multiple-shooting", intervals=N, transcription_options=
{"integrator": "rk4", "steps": 2, "controls": "constant"})``.  The decision variables are the
states at the ``K + 1`` boundaries of the mesh (``x_0 .. x_K``), the controls (``"constant"``:
one value per interval, ``"linear"``: continuous and piecewise linear, one value per boundary),
the decision parameters and the free times.  The constraints, in this order in ``g``:

* the continuity defects ``x_{k+1} - F_k(x_k, u_k, p) = 0`` of every interval, ``F_k`` the
  interval's integrator (:mod:`transcriptions.shooting_functions`: an explicit RK4 with
  ``steps`` steps, or CVODES/IDAS), one CasADi function mapped over the intervals;
* the path constraints at the ``K + 1`` boundaries, at boundary ``j`` with the control that
  the interval starting there holds (at ``t_f`` the last interval's);
* the boundary constraints, the time order ``t_f - t_0 > 0`` (both free), the integral
  constraints (their integrands integrated as quadratures of the integrator).

The objective is ``Phi + sum_k Q_k`` with the running cost integrated as a quadrature state.
Between the boundaries the path constraints and the state bounds are not enforced; the
verification checks them on the solution's polynomials.  Parameters that are not optimised
(:class:`ocp.Parameter`) enter the integrator as inputs: the NLP's ``p``, values only.

The assembly reuses the collocation stages (:mod:`transcriptions.assembly`: the start point,
the scales, the decision vector's bounds, the constraint blocks), and the NLP is written in the
form of :mod:`transcriptions.structure` (``C v + c + sum_k S_k phi_k(Z_k v + P_k p + z_k)``, the
interval function, the path constraints at the boundaries and the boundary functions as the
``phi_k``): its graph is that form's, and with ``"rk4"`` (an SX function) the exact derivatives
come from the structure too; the SUNDIALS integrators' are CasADi's AD through their
sensitivities.  The solution's extraction is :mod:`transcriptions.shooting_solution`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import casadi as ca
import numpy as np
import scipy.sparse as sps

from ocp.errors import EvaluationError, MethodOptionError, unknown_option
from ocp.model import ProblemModel
from ocp.nlp import NLP
from ocp.scaling import constraint_scale, objective_scale

from .assembly import (ConstraintRows, StartPoint, algebraic_start, check_final_values, check_start_finite,
                       check_start_index_one, decision_vector, parameter_vector, variable_scales)
from .base import Layout, layout_guess, unpack_decision
from .derivatives import StructureData, end_arguments, ends_function, point_function
from .mesh import as_degrees, mesh_boundaries
from .segments import SegmentTranscription
from .shooting_arguments import ArgumentMap, interval_arguments, parameter_count, point_arguments
from .shooting_functions import INTEGRATORS, SUNDIALS, IntegratorSpec, interval_function, sample_function, state_jacobian
from .shooting_measurements import ShootingMeasurements
from .shooting_solution import ShootingProblem, interior_samples
from .structure import NLPStructure, Pointwise, Structure
from .timing import FixedMesh

#: control parametrisations per interval
CONTROLS = ("constant", "linear")


@dataclass
class ShootingLayout(Layout):
    """The layout of a multiple-shooting NLP: the points are the ``K + 1`` interval boundaries
    (``tau``), the control columns ``colloc`` (``"constant"``: the boundaries 0..K-1, one per
    interval; ``"linear"``: all K + 1).  ``path_x[j]`` and ``path_u[j]`` are the state column and
    control column of path point ``j`` (the boundaries)."""

    path_x: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    path_u: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    linear: bool = False

    @property
    def intervals(self) -> int:
        return len(self.tau) - 1


class MultipleShooting:
    """Direct multiple shooting ("multiple-shooting"): RK4 or CVODES between the states at the boundaries.

    See the module docstring.  The options (``transcription_options``):

    * ``integrator``: ``"rk4"`` (default; ``steps`` explicit Runge-Kutta steps per interval, an SX
      function, the fastest), ``"cvodes"`` (SUNDIALS CVODES, BDF, adaptive, tolerances
      ``rtol``/``atol``) or ``"idas"`` (SUNDIALS IDAS, for problems with algebraic states);
    * ``steps``: RK4 steps per interval (``"rk4"`` only), a whole number >= 1 (default 1);
    * ``controls``: ``"constant"`` (default) on each interval, or ``"linear"`` between the values
      at its ends (continuous);
    * ``rtol``, ``atol``: the SUNDIALS integrators' tolerances (default 1e-10);
    * ``scale``: automatic scaling (:mod:`ocp.scaling`); ``structured``: exact derivatives from
      the NLP's structure with ``"rk4"`` (SX) and ``"idas"`` (each interval's IDAS sensitivities,
      assembled per interval); else, and with ``"cvodes"``, CasADi's AD of the NLP's graph.

    Parameters
    ----------
    nodes : int or sequence of int, optional
        Shooting intervals per mesh interval (as the segments of the trapezoidal method:
        default 50 when neither ``intervals`` nor ``mesh`` is given, else 1).
    intervals : int
        Number of uniform mesh intervals.
    mesh : sequence of float, optional
        Relative interval lengths; overrides ``intervals``.
    **options
        The options above.
    """

    name = "multiple-shooting"
    default_nodes = 50
    min_nodes = 1
    option_defaults: dict[str, Any] = {"integrator": "rk4", "steps": 1, "controls": "constant",
                                       "rtol": 1e-10, "atol": 1e-10, "scale": True, "structured": True}
    supports_integral_constraints = True
    #: measurements read the integrated states at their times (:mod:`transcriptions.shooting_measurements`)
    supports_measurements = True
    #: algebraic states at the boundaries, the intervals integrated by IDAS (``integrator="idas"``)
    supports_algebraics = True

    def __init__(self, nodes: int | Sequence[int] | None = None, intervals: int = 1,
                 mesh: Sequence[float] | None = None, **options: Any):
        free = options.pop("free_boundaries", None)
        if free:
            raise MethodOptionError(
                "transcription 'multiple-shooting' keeps its interval boundaries fixed; free mesh points "
                "(free_boundaries) need a collocation transcription ('lg', 'lgr', ...)")
        self.fixed_controls = {int(k): {int(i): float(v) for i, v in d.items()}
                               for k, d in (options.pop("fixed_controls", None) or {}).items()}
        options.pop("min_boundary_gap", None)
        self.free_boundaries: dict = {}
        outer = mesh_boundaries(intervals, mesh)
        if nodes is None:
            nodes = 1 if (mesh is not None or len(outer) > 2) else self.default_nodes
        per = as_degrees(nodes, len(outer) - 1, self.min_nodes)
        self.boundaries, self.degrees = SegmentTranscription.laid_out(per, outer)
        self.nodes = int(nodes) if isinstance(nodes, (int, np.integer)) else list(per)
        self.segments_per_interval = per
        self.options = checked_options(self.name, self.option_defaults, options)

    @property
    def intervals(self) -> int:
        return len(self.boundaries) - 1

    @property
    def spec(self) -> IntegratorSpec:
        o = self.options
        return IntegratorSpec(o["integrator"], int(o["steps"]), o["controls"] == "linear",
                              float(o["rtol"]), float(o["atol"]))

    laid_out = SegmentTranscription.laid_out
    #: the interval boundaries stay fixed (mesh refinement places no free mesh points)
    supports_free_boundaries = False

    @staticmethod
    def interval_errors(sol, extra_points: int = 1) -> np.ndarray:
        """The error estimate of each interval for mesh refinement: the larger of its integration
        error (the step-doubling check, ``sol.extras["integration_errors"]``,
        :func:`integration_errors`) and the largest violation of the path constraints and bounds
        between its boundaries (:func:`ocp.verify.interval_violations`)."""
        from ocp.verify import interval_violations

        errors = np.asarray(sol.extras.get("integration_errors", np.full(len(sol.segments), np.inf)), float)
        return np.maximum(errors, interval_violations(sol, sol.model))

    def points(self) -> np.ndarray:
        """The normalised times of the points that carry a state: the interval boundaries."""
        return np.asarray(self.boundaries, float).copy()

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "nodes": self.nodes, "intervals": self.intervals, **self.options}

    def unpack(self, model: ProblemModel, lay: ShootingLayout, xphys: np.ndarray):
        """Physical (t0, tf, p, X, U) from an unscaled decision vector (:func:`transcriptions.base.unpack_decision`)."""
        return unpack_decision(model, lay, xphys)

    # -- layout and guess -------------------------------------------------------------
    def layout(self, model: ProblemModel) -> ShootingLayout:
        """States at every boundary, each followed by the controls that start there and (a DAE)
        the algebraic states there (``z_index``, (nz, K + 1))."""
        K, linear = self.intervals, self.options["controls"] == "linear"
        nx, nu = model.nx, model.nu
        n_ctrl = K + 1 if linear else K
        n = model.np_
        p_index = np.arange(n)
        t0_index = tf_index = None
        if model.t0.free:
            t0_index, n = n, n + 1
        if model.tf.free:
            tf_index, n = n, n + 1
        nz = model.nz
        x_index, u_index = np.zeros((nx, K + 1), int), np.zeros((nu, n_ctrl), int)
        z_index = np.zeros((nz, K + 1), int)
        for j in range(K + 1):
            x_index[:, j] = np.arange(n, n + nx); n += nx
            if j < n_ctrl:
                u_index[:, j] = np.arange(n, n + nu); n += nu
            z_index[:, j] = np.arange(n, n + nz); n += nz
        colloc = np.arange(n_ctrl)
        return ShootingLayout(
            boundaries=np.asarray(self.boundaries, float), degrees=list(self.degrees), schemes=[],
            tau=np.asarray(self.boundaries, float).copy(),
            interval_points=[np.array([k, k + 1]) for k in range(K)],
            interval_colloc=[np.array([k, k + 1]) if linear else np.array([k]) for k in range(K)],
            colloc=colloc, x_index=x_index, u_index=u_index, p_index=p_index, t0_index=t0_index,
            tf_index=tf_index, n=n, z_index=z_index, path_x=np.arange(K + 1),
            path_u=np.arange(K + 1) if linear else np.minimum(np.arange(K + 1), K - 1), linear=linear)

    def initial_guess(self, model: ProblemModel, layout: ShootingLayout, guess: dict | None = None):
        """Physical guess (t0, tf, p, X, U) (:func:`transcriptions.base.layout_guess`); a constant
        control's guess is read at the middle of its interval."""
        b = layout.tau
        control_tau = None if layout.linear else 0.5 * (b[:-1] + b[1:])
        return layout_guess(model, layout, guess, control_tau)

    def start_point(self, model: ProblemModel, layout: ShootingLayout, guess: dict | None = None) -> "ShootingStart":
        """The start on ``layout`` (:meth:`initial_guess`), its functions' points the boundaries."""
        return ShootingStart(layout, *self.initial_guess(model, layout, guess))

    # -- the NLP ----------------------------------------------------------------------
    def transcribe(self, model: ProblemModel, guess: dict | None = None) -> ShootingProblem:
        """The scaled NLP of ``model`` on this mesh (the module docstring)."""
        t_start = time.perf_counter()
        check_model(model, self.spec)
        lay = self.layout(model)
        start = self.start_point(model, lay, guess)
        p_value = parameter_vector(model, start, f"problem {model.name!r}")
        start.Z = algebraic_start(model, start, guess)
        check_start_finite(model, start)
        check_final_values(model, start)
        use_scale = bool(self.options["scale"])
        scales = variable_scales(model, start, use_scale)
        check_start_index_one(model, start, (scales.x, scales.u, scales.z))
        box = decision_vector(model, start, scales, self.fixed_controls, FixedMesh(lay))
        spec = self.spec
        parts = ShootingParts(model, lay, spec, box.x_scale, scales.x)
        v0 = box.x0 / box.x_scale
        at_guess = parts.at_guess(v0, p_value, start)
        rows = ConstraintRows()
        lay.defect_rows = rows.add("defects", None, np.zeros(model.nx * lay.intervals),
                                   np.zeros(model.nx * lay.intervals),
                                   np.tile(scales.x, lay.intervals)).reshape(lay.intervals, model.nx).T
        lay.defect_interval = np.arange(lay.intervals)          # defect row k: interval k
        add_shooting_rows(rows, model, lay, at_guess, use_scale, box.x_scale)
        fs = objective_scale(at_guess["objective"]) if use_scale else 1.0
        f_struct, g_struct = parts.structures(rows, fs, scales.tf)
        V, P = ca.MX.sym("v", lay.n), ca.MX.sym("p", len(p_value))
        derivatives = None
        if (spec.expandable or model.nz) and bool(self.options["structured"]):
            derivatives = functools.partial(structure_functions, f_struct, g_struct, V, P)
        lbg, ubg = rows.bounds()
        nlp = NLP(x=V, f=f_struct.values(V, P), g=g_struct.values(V, P),
                  lbx=box.lbx / box.x_scale, ubx=box.ubx / box.x_scale, lbg=lbg, ubg=ubg, x0=v0,
                  x_scale=box.x_scale, g_scale=rows.g_scale(), f_scale=fs,
                  meta={"transcription": self.name, "problem": model.name, **parts.measurements.meta(V, P)},
                  derivative_functions=derivatives, p=P, p_value=p_value)
        return ShootingProblem(self, model, lay, nlp, node_weights(lay.tau), time.perf_counter() - t_start,
                               parts=parts)


@dataclass
class ShootingStart(StartPoint):
    """The start of a multiple-shooting NLP (:class:`transcriptions.assembly.StartPoint`) whose
    functions of ``(x, u, t, p[, z])`` are evaluated at the ``K + 1`` boundaries, boundary ``j``
    with the control ``path_u[j]`` (the interval that starts there; at ``t_f`` the last one's):
    where the path constraints and the algebraic equations are imposed and the algebraic states
    live (``Z`` (nz, K + 1)).  The checks of the start (finite values, the index-1 test, the final
    values) and the algebraic states' start run there."""

    @property
    def colloc_times(self) -> np.ndarray:
        """The times of the boundaries."""
        return self.point_times[self.layout.path_x]

    def colloc_arguments(self) -> tuple:
        """``(x, u, t, p)`` at the boundaries, one column each (without ``z``)."""
        lay = self.layout
        n = len(lay.path_x)
        Pm = np.tile(self.P[:, None], (1, n)) if len(self.P) else np.zeros((0, n))
        if self.inputs is not None:
            Pm = np.vstack([Pm, self.inputs[:, lay.path_x]])
        return self.X[:, lay.path_x], self.U[:, lay.path_u], self.colloc_times[None, :], Pm

    def at_collocation(self, fun: ca.Function) -> np.ndarray:
        """``fun(x, u, t, p[, z])`` at every boundary, (n_out, K + 1)."""
        z = () if self.Z is None else (self.Z,)
        return np.asarray(fun.map(len(self.layout.path_x))(*self.colloc_arguments(), *z), float)


def checked_options(name: str, defaults: dict, given: dict) -> dict:
    """The options over their defaults, each checked (a clear error names the option and the fix)."""
    options = dict(defaults)
    for key, value in given.items():
        if key not in defaults:
            raise unknown_option(f"transcription {name!r}", key, defaults)
        options[key] = value
    where = f"transcription {name!r}"
    if options["integrator"] not in INTEGRATORS:
        raise MethodOptionError(f"{where}: integrator {options['integrator']!r} is not one of "
                                f"{', '.join(map(repr, INTEGRATORS))}")
    if options["controls"] not in CONTROLS:
        raise MethodOptionError(f"{where}: controls {options['controls']!r} is not one of "
                                f"{', '.join(map(repr, CONTROLS))}")
    steps = options["steps"]
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise MethodOptionError(f"{where}: steps must be a whole number >= 1 (RK4 steps per interval), "
                                f"got {steps!r}")
    # a value other than the default for an integrator that does not use it is refused (a transcription
    # rebuilt from another's options, as grid sequencing does, passes the defaults along)
    if steps != defaults["steps"] and options["integrator"] in SUNDIALS:
        raise MethodOptionError(f"{where}: steps applies to integrator 'rk4' only; "
                                f"{options['integrator']!r} chooses its own steps (set rtol/atol)")
    for key in ("rtol", "atol"):
        v = options[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0 < v < 1):
            raise MethodOptionError(f"{where}: {key} must be a number in (0, 1), got {v!r}")
        if v != defaults[key] and options["integrator"] not in SUNDIALS:
            raise MethodOptionError(f"{where}: {key} applies to the SUNDIALS integrators ('cvodes', "
                                    "'idas'); 'rk4' takes steps")
    options["steps"] = int(steps)
    return options


def check_model(model: ProblemModel, spec: IntegratorSpec) -> None:
    """Refuse what the chosen integrator cannot integrate, before anything is built: a DAE
    needs ``"idas"``, and ``"idas"`` a DAE."""
    nz = int(getattr(model, "nz", 0) or 0)
    if nz and spec.integrator != "idas":
        raise MethodOptionError(
            f"problem {model.name!r} has {nz} algebraic state(s) ({', '.join(model.algebraic_names)}), which "
            f"integrator {spec.integrator!r} of transcription 'multiple-shooting' does not integrate (it integrates "
            "ODEs); give integrator=\"idas\" (transcription_options={'integrator': 'idas'}), which integrates the "
            "differential-algebraic equations, or use a collocation transcription ('lg', 'lgr', ...)")
    if spec.integrator == "idas" and not nz:
        raise MethodOptionError(
            f"transcription 'multiple-shooting': integrator 'idas' integrates differential-algebraic "
            f"equations, and problem {model.name!r} has no algebraic states; use integrator 'cvodes' "
            "(adaptive) or 'rk4' (fixed steps) for its ODE")


def node_weights(tau: np.ndarray) -> np.ndarray:
    """The trapezoidal weights in tau of the boundaries (half of each neighbouring interval):
    what a point quantity at a boundary (a path multiplier) is a density over."""
    h = np.diff(np.asarray(tau, float))
    w = np.zeros(len(tau))
    w[:-1] += 0.5 * h
    w[1:] += 0.5 * h
    return w


# --------------------------------------------------------------------------------------
# the pieces of the NLP
# --------------------------------------------------------------------------------------
class ShootingParts:
    """The pointwise functions of a multiple-shooting NLP and their arguments: the interval
    function (:func:`transcriptions.shooting_functions.interval_function`), the path
    constraints and a DAE's algebraic equations at the boundaries, the boundary functions at
    the ends, the measurements (:class:`transcriptions.shooting_measurements.ShootingMeasurements`)."""

    def __init__(self, model: ProblemModel, lay: ShootingLayout, spec: IntegratorSpec, x_scale: np.ndarray,
                 state_scale: np.ndarray):
        self.model, self.layout, self.spec = model, lay, spec
        self.x_scale, self.state_scale = x_scale, state_scale
        n_p = parameter_count(model, lay)
        self.interval = interval_function(model, spec)
        self.interval_args = interval_arguments(model, lay, x_scale, n_p)
        self.path = self.algebraic = None
        if model.path is not None and model.n_path:
            self.path = point_function(model, "path", lambda x, u, t, p, h, alg: [model.path(x, u, t, p, *alg)])
        if model.nz:
            self.algebraic = point_function(model, "algebraic",
                                            lambda x, u, t, p, h, alg: [model.algebraic(x, u, t, p, *alg)])
        if self.path is not None or self.algebraic is not None:
            self.point_args = point_arguments(model, lay, x_scale, n_p)
        data = StructureData(model, lay, x_scale, state_scale, None, None, {}, np.zeros(0), 1.0, 1.0)
        self.ends = end_arguments(data)
        self.measurements = ShootingMeasurements(model, lay, self.interval, spec.expandable, x_scale, n_p)

    @property
    def ny(self) -> int:
        return int(self.interval.size1_out(0))

    @property
    def sample_points(self) -> np.ndarray:
        """The points ``s`` of an interval where :meth:`samples` integrates to: the interior sample
        points of the solution's polynomial (a DAE's also the end, for the algebraic states)."""
        s = interior_samples()
        return np.append(s, 1.0) if self.model.nz else s

    @functools.cached_property
    def sampler(self) -> ca.Function:
        """The states (a DAE's and the algebraic states) at :attr:`sample_points`."""
        return sample_function(self.model, self.spec, self.sample_points)

    def samples(self, args: np.ndarray) -> np.ndarray:
        """The states (a DAE's and the algebraic states) at the sample points of every interval,
        (nx [+ nz], K * n_samples)."""
        return np.asarray(self.sampler.map(args.shape[1])(args), float)

    @functools.cached_property
    def reference(self) -> ca.Function:
        """The interval function of the step-doubling check: ``2 steps`` RK4 steps, or the
        SUNDIALS integrator at tolerances 100 times tighter."""
        spec = self.spec
        finer = dataclasses.replace(spec, steps=2 * spec.steps) if spec.expandable else \
            dataclasses.replace(spec, rtol=spec.rtol / 100.0, atol=spec.atol / 100.0)
        return interval_function(self.model, finer)

    def integration_errors(self, args: np.ndarray, X: np.ndarray) -> np.ndarray:
        """The local error estimate of each interval's end state (see :func:`integration_errors`)."""
        K, nx = self.layout.intervals, self.model.nx
        coarse = np.asarray(self.interval.map(K)(args), float)[:nx]
        fine = np.asarray(self.reference.map(K)(args), float)[:nx]
        return integration_errors(coarse, fine, X, self.spec)

    @functools.cached_property
    def jacobian(self) -> ca.Function:
        return state_jacobian(self.interval, self.model.nx)

    def state_jacobian(self, z: np.ndarray) -> np.ndarray:
        """d (interval function) / d x at one interval's arguments ``z``, (ny, nx)."""
        return np.asarray(self.jacobian(z), float)

    def intervals_at(self, v: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The interval function at every interval, (ny, K), at the scaled ``v`` and parameters ``p``."""
        K = self.layout.intervals
        try:
            out = np.asarray(self.interval.map(K)(self.interval_args.at(v, p)), float)
        except RuntimeError as exc:
            raise EvaluationError(
                f"problem {self.model.name!r}: the {self.spec.integrator} integrator of transcription "
                f"'multiple-shooting' failed at the initial guess ({str(exc).splitlines()[-1][:160]}); give a "
                "guess the dynamics can be integrated from, or more intervals") from exc
        return out.reshape(self.ny, K)

    def at_guess(self, v0: np.ndarray, p: np.ndarray, start: StartPoint) -> dict[str, Any]:
        """The intervals' values, the path constraints, the boundary functions and the objective
        at the start point (the constraint and objective scales)."""
        model, nx = self.model, self.model.nx
        Y = self.intervals_at(v0, p)
        bad = np.flatnonzero(~np.all(np.isfinite(Y), axis=0))
        if bad.size:
            k = int(bad[0])
            t = start.t0 + (start.tf - start.t0) * (self.layout.tau[[k, k + 1]] + 1.0) * 0.5
            raise EvaluationError(
                f"problem {model.name!r}: the {self.spec.integrator} integrator of transcription 'multiple-shooting' "
                f"gives a state or cost that is not finite at the initial guess on interval {k} "
                f"(t = {t[0]:.6g} .. {t[1]:.6g}); shorter intervals (intervals=, mesh=), more steps or "
                "integrator='cvodes' integrate stiff or fast dynamics, or give a better guess")
        out: dict[str, Any] = {"intervals": Y}
        for key, fun in (("path", self.path), ("algebraic", self.algebraic)):
            if fun is not None:
                out[key] = np.asarray(fun.map(self.point_args.N)(self.point_args.at(v0, p)), float)
        if model.boundary is not None and model.n_boundary:
            out["boundary"] = start.at_ends(model.boundary).reshape(-1)
        J = float(start.at_ends(model.terminal_cost).reshape(-1)[0]) if model.terminal_cost is not None else 0.0
        if model.running_cost is not None:
            J += float(np.sum(Y[nx]))
        if self.measurements.count:
            J += float(np.sum(self.measurements.residuals_at(v0, p) ** 2))
        if not math.isfinite(J):
            raise EvaluationError(
                f"problem {model.name!r}: the objective is {J} at the initial guess; check the cost "
                "functions (division by zero, log of a non-positive value, ...) or give a better guess")
        out["objective"] = J
        nL = int(model.running_cost is not None)
        out["integral"] = Y[nx + nL:].sum(axis=1)
        return out

    def structures(self, rows: ConstraintRows, fs: float, tf_scale: float) -> tuple[Structure, Structure]:
        """The objective and the constraints in the form of :mod:`transcriptions.structure`."""
        return self.objective_structure(fs), self.constraint_structure(rows, tf_scale)

    def pointwise(self, fun: ca.Function, args: ArgumentMap, S, expand: bool = True) -> Pointwise:
        Z, z, P = args.matrices()
        return Pointwise(fun, args.N, Z, z, S, P, expand=expand)

    def objective_structure(self, fs: float) -> Structure:
        """``sum_k Q_k / fs`` from the interval function, ``Phi / fs`` at the ends."""
        model, lay = self.model, self.layout
        K, ny, parts = lay.intervals, self.ny, []
        if model.running_cost is not None:
            S = sps.csc_matrix((np.full(K, 1.0 / fs), (np.zeros(K, int), ny * np.arange(K) + model.nx)),
                               shape=(1, ny * K))
            if model.nz:
                Z, z, P = self.interval_args.matrices()
                shift = np.concatenate([np.ones(model.nx), np.zeros(ny - model.nx)])
                parts.append(ShiftedSeedPointwise(self.interval, K, Z, z, S, P, expand=False, shift=shift))
            else:
                parts.append(self.pointwise(self.interval, self.interval_args, S, self.spec.expandable))
        if model.terminal_cost is not None:
            Z, z, P = self.ends
            parts.append(Pointwise(ends_function(model, "terminal_cost", model.terminal_cost), 1, Z, z,
                                   sps.csc_matrix(np.array([[1.0 / fs]])), P))
        parts += self.measurements.objective_parts(fs)
        return Structure(lay.n, sps.csc_matrix((1, lay.n)), np.zeros(1), parts)

    def constraint_structure(self, rows: ConstraintRows, tf_scale: float) -> Structure:
        """The defects ``v(x_{k+1}) - F_k / sx`` and the integrals from the interval function, the
        path rows, the boundary rows; the time order in ``C``."""
        model, lay = self.model, self.layout
        m, K, ny, nx = rows.count, lay.intervals, self.ny, model.nx
        gs = rows.g_scale()
        sr, sc, sv = [], [], []
        for i in range(nx):
            sr += lay.defect_rows[i].tolist(); sc += (ny * np.arange(K) + i).tolist()
            sv += [-1.0 / self.state_scale[i]] * K
        nL = int(model.running_cost is not None)
        for l, r in enumerate(rows.rows.get("integral", [])):
            sr += [int(r)] * K; sc += (ny * np.arange(K) + nx + nL + l).tolist(); sv += [1.0 / gs[r]] * K
        parts = [self.pointwise(self.interval, self.interval_args, sps.csc_matrix((sv, (sr, sc)), shape=(m, ny * K)),
                                self.spec.expandable)]
        for fun, ids in ((self.algebraic, lay.algebraic_rows), (self.path, lay.path_rows)):
            if fun is not None:
                flat = ids.T.reshape(-1)          # point-major, as the mapped outputs
                S = sps.csc_matrix((1.0 / gs[flat], (flat, np.arange(len(flat)))), shape=(m, len(flat)))
                parts.append(self.pointwise(fun, self.point_args, S))
        if len(lay.boundary_rows):
            ids = lay.boundary_rows
            Z, z, P = self.ends
            Sb = sps.csc_matrix((1.0 / gs[ids], (ids, np.arange(len(ids)))), shape=(m, len(ids)))
            parts.append(Pointwise(ends_function(model, "boundary", model.boundary), 1, Z, z, Sb, P))
        cr = lay.defect_rows.reshape(-1).tolist()
        cc = lay.x_index[:, 1:].reshape(-1).tolist()
        cv = [1.0] * len(cr)
        for r in rows.rows.get("time_order", []):
            cr += [int(r), int(r)]; cc += [lay.tf_index, lay.t0_index]
            cv += [self.x_scale[lay.tf_index] / gs[r], -self.x_scale[lay.t0_index] / gs[r]]
        return Structure(lay.n, sps.csc_matrix((cv, (cr, cc)), shape=(m, lay.n)), np.zeros(m), parts)


@dataclass
class ShiftedSeedPointwise(Pointwise):
    """A :class:`~transcriptions.structure.Pointwise` of an IDAS interval function whose second
    derivatives are ``H(w) = H(w + e) - H(e)`` (``H(w)`` of ``w^T phi`` linear in ``w``, ``e``
    the fixed seed ``shift``): IDAS's second-order adjoint from a seed on the quadratures alone
    (the objective's: zero on the states) takes thousands of steps per interval or fails to start;
    with a seed on the states as well it takes its usual few."""

    shift: np.ndarray | None = None

    @functools.cached_property
    def hess(self) -> ca.Function:
        zs, w = self.symbol("z", self.nz), self.symbol("w", self.ny)
        e = ca.DM(self.shift)
        y = self.phi(zs)
        H = ca.hessian(ca.dot(w + e, y), zs)[0] - ca.hessian(ca.dot(e, y), zs)[0]
        return ca.Function(f"{self.phi.name()}_hess", [zs, w], [H])


def add_shooting_rows(rows: ConstraintRows, model: ProblemModel, lay: ShootingLayout, at_guess: dict,
                      use_scale: bool, x_scale: np.ndarray) -> None:
    """The blocks after the defects: a DAE's algebraic equations and the path rows at the
    boundaries, boundary rows, the time order, the integral rows; each scaled by its own size at
    the guess (their rows in ``lay``)."""
    N = len(lay.path_x)
    if "algebraic" in at_guess:
        nz, zero = model.nz, np.zeros(model.nz)
        gs = (constraint_scale(zero, zero, np.abs(at_guess["algebraic"]).max(axis=1)) if use_scale
              else np.ones(nz))
        lay.algebraic_rows = rows.add("algebraic", None, np.zeros(nz * N), np.zeros(nz * N),
                                      np.tile(gs, N)).reshape(N, nz).T
    lay.path_rows = np.zeros((0, N), int)
    if "path" in at_guess:
        ng = model.n_path
        gs = (constraint_scale(model.path_lo, model.path_up, np.abs(at_guess["path"]).max(axis=1)) if use_scale
              else np.ones(ng))
        lay.path_rows = rows.add("path", None, np.tile(model.path_lo / gs, N), np.tile(model.path_up / gs, N),
                                 np.tile(gs, N)).reshape(N, ng).T
    lay.boundary_rows = np.zeros(0, int)
    if "boundary" in at_guess:
        es = (constraint_scale(model.boundary_lo, model.boundary_up, at_guess["boundary"]) if use_scale
              else np.ones(model.n_boundary))
        lay.boundary_rows = rows.add("boundary", None, model.boundary_lo / es, model.boundary_up / es, es)
    if lay.t0_index is not None and lay.tf_index is not None:
        rows.add("time_order", None, np.array([1e-8]), np.array([np.inf]), np.array([x_scale[lay.tf_index]]))
    lay.integral_rows = np.zeros(0, int)
    if model.integral is not None:
        qs = (constraint_scale(model.integral_lo, model.integral_up, np.abs(at_guess["integral"])) if use_scale
              else np.ones(model.n_integral))
        lay.integral_rows = rows.add("integral", None, model.integral_lo / qs, model.integral_up / qs, qs)


def integration_errors(coarse: np.ndarray, fine: np.ndarray, X: np.ndarray, spec: IntegratorSpec) -> np.ndarray:
    """Each interval's local integration error from a step-doubling check, relative as the
    collocation estimate (:func:`ocp.mesh_refinement.interval_errors`)::

        e_k = max_i |x_i^(fine) - x_i^(coarse)| * c / (1 + max_j |x_i(t_j)|)

    ``coarse`` and ``fine`` (nx, K) the end states with ``steps`` and ``2 steps`` RK4 steps
    (``c = 16/15``, Richardson's factor of a fourth-order method: the estimate is the error of
    ``coarse``), or with the SUNDIALS integrator at its tolerances and 100 times tighter
    (``c = 1``); ``X`` (nx, K + 1) the states at the boundaries."""
    factor = 16.0 / 15.0 if spec.expandable else 1.0
    denom = 1.0 + np.abs(np.asarray(X, float)).max(axis=1)
    err = np.abs(np.asarray(fine, float) - np.asarray(coarse, float)) * factor / denom[:, None]
    return np.where(np.isfinite(err), err, np.inf).max(axis=0, initial=0.0)


def structure_functions(f: Structure, g: Structure, V: ca.MX, P: ca.MX) -> dict[str, ca.Function]:
    """The exact derivative functions of the NLP from its structure (:class:`NLPStructure`)."""
    return NLPStructure(f, g).functions(V, P)
