"""Measurements on a multiple-shooting mesh: the outputs at the measurement times from the integrator.

A measurement's output ``y(t_k) = output(x(t_k), u(t_k), p(t_k))``
(:class:`ocp.measurements.MeasurementModel`) is read where the NLP computes the trajectory:

* at a boundary (``tau_k`` within :data:`transcriptions.measurements.NODE_TOLERANCE` of one):
  the boundary's state, the control held there (the interval that starts there; at ``t_f`` the
  last interval's, as :attr:`ocp.Solution.controls` reads it) and the parameters there;
* between the boundaries ``j`` and ``j + 1``: the state the interval's own integrator reaches
  from ``x_j`` at ``t_k`` -- the interval function over the part ``[t_j, t_k]`` of the interval
  (:func:`transcriptions.shooting_arguments.add_interval_column` with the fraction of its length:
  the same integrator, ``steps`` RK4 steps over the part, or the SUNDIALS integrator to
  ``t_k``), the control at ``t_k`` (constant: ``u_j``; linear: interpolated), the varying
  parameters linear.  That is one more integration per measurement time between the boundaries
  (the interval's own from ``x_j`` is not split at ``t_k``: both run from the same start, so the
  interval function keeps one form for every interval and the continuity defects do not change).

The weighted residuals ``(y(t_k) - values_k) / sigma_k`` of each measurement are two
:class:`~transcriptions.structure.Pointwise` parts (the times at boundaries and those between
them) whose ``S`` places them time-major, the order of :func:`transcriptions.measurements.least_squares_data`;
the objective adds ``||r||^2`` as parts of the same points.  With ``"rk4"`` they are SX (the
structure's exact derivatives include them), with a SUNDIALS integrator the backend's AD goes
through the integrator.  ``values`` naming an :class:`ocp.Parameter` are entries of the NLP's
``p`` (new data per solve without a new NLP).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
import scipy.sparse as sps

from ocp.model import ProblemModel

from .derivatives import function_parameters
from .measurements import NODE_TOLERANCE
from .shooting_arguments import ArgumentMap, add_interval_column, parameter_columns
from .shooting_functions import argument_rows
from .structure import Pointwise, Structure

if TYPE_CHECKING:
    from .multiple_shooting import ShootingLayout


@dataclass
class MeasurementPoints:
    """One measurement's times on the mesh: ``node`` (the boundary of each time, -1 between two),
    ``interval`` and ``fraction`` (where a time between two boundaries lies)."""

    measurement: Any
    node: np.ndarray
    interval: np.ndarray
    fraction: np.ndarray

    @property
    def at_nodes(self) -> np.ndarray:
        return np.flatnonzero(self.node >= 0)

    @property
    def between(self) -> np.ndarray:
        return np.flatnonzero(self.node < 0)


def measurement_points(model: ProblemModel, lay: "ShootingLayout") -> list[MeasurementPoints]:
    """Where every measurement time of ``model`` falls on the boundaries ``lay.tau`` (fixed horizon)."""
    if not model.measurements:
        return []
    t0, tf = float(model.t0.fixed), float(model.tf.fixed)
    tau, K = np.asarray(lay.tau, float), lay.intervals
    out = []
    for mm in model.measurements:
        s = np.clip(2.0 * (mm.times - t0) / (tf - t0) - 1.0, -1.0, 1.0)
        nearest = np.abs(tau[None, :] - s[:, None]).argmin(axis=1)
        node = np.where(np.abs(tau[nearest] - s) <= NODE_TOLERANCE, nearest, -1)
        k = np.clip(np.searchsorted(tau, s, side="right") - 1, 0, K - 1)
        fraction = np.clip((s - tau[k]) / (tau[k + 1] - tau[k]), 0.0, 1.0)
        out.append(MeasurementPoints(mm, node, k, fraction))
    return out


def weighted_residual(model: ProblemModel, mm, interval: ca.Function | None, linear: bool) -> ca.Function:
    """``w -> (y - values) / sigma`` (m,) of one time: ``w = [x, u, p, values, sigma]`` at a
    boundary (``interval`` None), or ``w = [z, values, sigma]`` with ``z`` the interval function's
    argument over the part of the interval up to the time (the output of the state it reaches)."""
    m = mm.size
    if interval is None:
        nx, nu, npf = model.nx, model.nu, function_parameters(model)
        n_arg = nx + nu + npf
        w = ca.SX.sym("w", n_arg + 2 * m)
        y = mm.output(w[:nx], w[nx:n_arg - npf], w[n_arg - npf:n_arg])
    else:
        rows = argument_rows(model, linear)
        n_arg = rows["all"].stop
        w = (ca.SX if interval.is_a("SXFunction") else ca.MX).sym("w", n_arg + 2 * m)
        x_end = interval(w[:n_arg])[:model.nx]
        u_end = w[rows["ub"]] if linear else w[rows["ua"]]
        y = mm.output(x_end, u_end, ca.vertcat(w[rows["p"]], w[rows["vb"]]))
    return ca.Function("measurement_residual", [w], [(y - w[n_arg:n_arg + m]) / w[n_arg + m:]])


def data_rows(args: ArgumentMap, point: int, row: int, mm, k: int) -> None:
    """The values and sigmas of time ``k`` of ``mm`` at rows ``row..`` of ``point``."""
    m = mm.size
    base = args.nz * point + row
    if mm.parameter is None:
        args.z[base:base + m] = mm.values[k]
    else:
        offset = mm.parameter.offset + k * m
        args.inputs(point, row, range(offset, offset + m))
    args.z[base + m:base + 2 * m] = mm.sigma[k]


def node_arguments(model: ProblemModel, lay: "ShootingLayout", x_scale: np.ndarray, n_p: int,
                   points: MeasurementPoints) -> ArgumentMap:
    """``[x, u, p, values, sigma]`` of the times at boundaries (:func:`weighted_residual`)."""
    nx, nu, npar, npf = model.nx, model.nu, model.np_, function_parameters(model)
    mm, ks = points.measurement, points.at_nodes
    args = ArgumentMap(nx + nu + npf + 2 * mm.size, len(ks), lay.n, n_p)
    for q, k in enumerate(ks):
        j = int(points.node[k])
        ids = lay.x_index[:, j]
        args.variables(q, 0, ids, x_scale[ids])
        if nu:
            ids = lay.u_index[:, lay.path_u[j]]
            args.variables(q, nx, ids, x_scale[ids])
        if npar:
            args.variables(q, nx + nu, lay.p_index, x_scale[lay.p_index])
        static, varying = parameter_columns(model, j)
        args.inputs(q, nx + nu + npar, static + varying)
        data_rows(args, q, nx + nu + npf, mm, int(k))
    return args


def between_arguments(model: ProblemModel, lay: "ShootingLayout", x_scale: np.ndarray, n_p: int,
                      points: MeasurementPoints) -> ArgumentMap:
    """``[z, values, sigma]`` of the times between boundaries: ``z`` the interval function's
    argument from the interval's start to the time."""
    n_arg = argument_rows(model, lay.linear)["all"].stop
    mm, ks = points.measurement, points.between
    args = ArgumentMap(n_arg + 2 * mm.size, len(ks), lay.n, n_p)
    for q, k in enumerate(ks):
        add_interval_column(args, q, model, lay, x_scale, int(points.interval[k]), float(points.fraction[k]))
        data_rows(args, q, n_arg, mm, int(k))
    return args


class ShootingMeasurements:
    """The measurements of a multiple-shooting NLP: per measurement the residual functions and
    their arguments at the times at boundaries and between them (see the module docstring)."""

    def __init__(self, model: ProblemModel, lay: "ShootingLayout", interval: ca.Function, expandable: bool,
                 x_scale: np.ndarray, n_p: int):
        self.n, self.expandable = lay.n, expandable
        self.groups = []               # (residual function, arguments, residual rows, expand)
        offset = 0
        for points in measurement_points(model, lay):
            mm = points.measurement
            rows = offset + np.arange(mm.count * mm.size).reshape(mm.count, mm.size)
            for ks, fun, args, expand in (
                    (points.at_nodes, weighted_residual(model, mm, None, lay.linear),
                     node_arguments(model, lay, x_scale, n_p, points), True),
                    (points.between, weighted_residual(model, mm, interval, lay.linear),
                     between_arguments(model, lay, x_scale, n_p, points), expandable)):
                if len(ks):
                    self.groups.append((fun, args, rows[ks].reshape(-1), expand))
            offset += mm.count * mm.size
        self.count = offset
        self.measurements = len(model.measurements)

    def residual_structure(self) -> Structure:
        """The weighted residuals (``count`` rows, per measurement time-major) as a structure."""
        parts = []
        for fun, args, rows, expand in self.groups:
            S = sps.csc_matrix((np.ones(len(rows)), (rows, np.arange(len(rows)))), shape=(self.count, len(rows)))
            Z, z, P = args.matrices()
            parts.append(Pointwise(fun, args.N, Z, z, S, P, expand=expand))
        return Structure(self.n, sps.csc_matrix((self.count, self.n)), np.zeros(self.count), parts)

    def objective_parts(self, fs: float) -> list[Pointwise]:
        """``||r||^2 / fs`` of every time, as parts of the objective."""
        parts = []
        for fun, args, _, expand in self.groups:
            w = (ca.SX if fun.is_a("SXFunction") else ca.MX).sym("w", fun.size1_in(0))
            phi = ca.Function(f"{fun.name()}_squares", [w], [ca.sumsqr(fun(w))])
            Z, z, P = args.matrices()
            parts.append(Pointwise(phi, args.N, Z, z, sps.csc_matrix(np.full((1, args.N), 1.0 / fs)), P,
                                   expand=expand))
        return parts

    def residuals_at(self, v: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The weighted residuals at the scaled ``v`` and parameters ``p`` (numbers)."""
        out = np.zeros(self.count)
        for fun, args, rows, _ in self.groups:
            out[rows] = np.asarray(fun.map(args.N)(args.at(v, p)), float).T.reshape(-1)
        return out

    def meta(self, V: ca.MX, P: ca.MX) -> dict:
        """The NLP's record of its measurements (:func:`transcriptions.base.measurement_meta`'s keys)."""
        if not self.measurements:
            return {}
        residuals = self.residual_structure().values(V, P)
        return {"measurements": self.measurements,
                "measurement_residuals": ca.Function("measurement_residuals", [V, P], [residuals])}
