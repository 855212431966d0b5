"""The arguments of multiple shooting's pointwise functions: sparse maps of the decision vector.

Every function of a multiple-shooting NLP (the interval function, the functions at the
boundaries, the measurements' residuals) is evaluated at points whose arguments are affine in the
scaled decision vector ``v`` and the NLP's parameters ``p``: ``Z v + P p + z`` column-stacked
(:class:`ArgumentMap`, the form of :class:`transcriptions.structure.Pointwise`).  Here:

* :func:`add_interval_column`: one interval's argument
  (:func:`transcriptions.shooting_functions.argument_rows`), over the whole interval or from its
  start to a fraction of its length (the controls' and the varying parameters' end values then
  interpolated linearly: a measurement between two boundaries);
* :func:`interval_arguments`: every interval's;
* :func:`point_arguments`: ``[x, u, p, t0, tf, tau]`` (a DAE's ``[..., z]``) at the ``K + 1``
  boundaries (:func:`transcriptions.derivatives.point_function`), the path constraints' and the
  algebraic equations' points.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sps

from ocp.model import ProblemModel

from .derivatives import function_parameters
from .shooting_functions import argument_rows

if TYPE_CHECKING:
    from .multiple_shooting import ShootingLayout


class ArgumentMap:
    """The arguments ``Z v + P p + z`` of ``N`` points, ``nz`` rows each (column-stacked)."""

    def __init__(self, nz: int, N: int, n: int, n_p: int):
        self.nz, self.N, self.n, self.n_p = nz, N, n, n_p
        self.zr: list[int] = []
        self.zc: list[int] = []
        self.zv: list[float] = []
        self.pr: list[int] = []
        self.pc: list[int] = []
        self.pv: list[float] = []
        self.z = np.zeros(nz * N)

    def variables(self, point: int, row: int, cols, scales) -> None:
        """Rows ``row..`` of ``point``: the decision variables ``cols`` times ``scales``."""
        base = self.nz * point + row
        cols = list(np.asarray(cols, int).reshape(-1))
        self.zr += range(base, base + len(cols))
        self.zc += cols
        self.zv += list(np.asarray(scales, float).reshape(-1))

    def inputs(self, point: int, row: int, cols, weight: float = 1.0) -> None:
        """Rows ``row..`` of ``point``: the NLP parameters ``cols`` (times ``weight``)."""
        base = self.nz * point + row
        cols = list(cols)
        self.pr += range(base, base + len(cols))
        self.pc += cols
        self.pv += [float(weight)] * len(cols)

    def time(self, point: int, row: int, index: int | None, fixed: float | None, scale: float) -> None:
        if index is None:
            self.z[self.nz * point + row] = float(fixed)
        else:
            self.variables(point, row, [index], [scale])

    def matrices(self):
        """``Z`` (nz N x n), ``z`` and ``P`` (nz N x n_p, None when no parameter enters)."""
        m = self.nz * self.N
        Z = sps.csc_matrix((self.zv, (self.zr, self.zc)), shape=(m, self.n))
        P = sps.csc_matrix((self.pv, (self.pr, self.pc)), shape=(m, self.n_p)) if self.pr else None
        return Z, self.z.copy(), P

    def at(self, v: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The numerical arguments (nz, N) at the scaled decision vector ``v`` and parameters ``p``."""
        Z, z, P = self.matrices()
        flat = Z @ v + z + (P @ p if P is not None else 0.0)
        return np.asarray(flat, float).reshape(self.N, self.nz).T


def parameter_columns(model: ProblemModel, node: int) -> tuple[list[int], list[int]]:
    """The NLP parameter entries of the static values and of the varying values at ``node``."""
    ns, nv = model.n_static, model.n_varying
    return list(range(ns)), [ns + nv * node + i for i in range(nv)]


def parameter_count(model: ProblemModel, lay: "ShootingLayout") -> int:
    """The size of the NLP's parameter vector ``p`` on ``lay`` (static, then varying per boundary)."""
    return model.n_static + model.n_varying * len(lay.tau)


def add_interval_column(args: ArgumentMap, point: int, model: ProblemModel, lay: "ShootingLayout",
                        x_scale: np.ndarray, k: int, fraction: float = 1.0) -> None:
    """Column ``point`` of ``args``: interval ``k``'s argument over ``[tau_k, tau_k + fraction
    (tau_{k+1} - tau_k)]`` (``fraction`` 1: the whole interval), the end values of linear controls
    and of the varying parameters interpolated at that end."""
    rows = argument_rows(model, lay.linear)
    whole = fraction == 1.0
    ids = lay.x_index[:, k]
    args.variables(point, rows["x"].start, ids, x_scale[ids])
    if model.nz:
        ids = lay.z_index[:, k]
        args.variables(point, rows["za"].start, ids, x_scale[ids])
    if model.nu:
        ids = lay.u_index[:, k]
        args.variables(point, rows["ua"].start, ids, x_scale[ids])
        if lay.linear:
            ends = [(k + 1, 1.0)] if whole else [(k, 1.0 - fraction), (k + 1, fraction)]
            for col, w in ends:
                ids = lay.u_index[:, col]
                args.variables(point, rows["ub"].start, ids, w * x_scale[ids])
    if model.np_:
        args.variables(point, rows["p"].start, lay.p_index, x_scale[lay.p_index])
    static, vary_a = parameter_columns(model, k)
    args.inputs(point, rows["p"].start + model.np_, static)
    args.inputs(point, rows["va"].start, vary_a)
    ends = [(k + 1, 1.0)] if whole else [(k, 1.0 - fraction), (k + 1, fraction)]
    for node, w in ends:
        args.inputs(point, rows["vb"].start, parameter_columns(model, node)[1], w)
    for name, index, spec in (("t0", lay.t0_index, model.t0), ("tf", lay.tf_index, model.tf)):
        args.time(point, rows[name].start, index, spec.fixed, x_scale[index] if index is not None else 1.0)
    args.z[args.nz * point + rows["ta"].start] = lay.tau[k]
    args.z[args.nz * point + rows["tb"].start] = (lay.tau[k + 1] if whole else
                                                 lay.tau[k] + fraction * (lay.tau[k + 1] - lay.tau[k]))


def interval_arguments(model: ProblemModel, lay: "ShootingLayout", x_scale: np.ndarray, n_p: int) -> ArgumentMap:
    """The interval function's arguments ``z_k`` of every interval (:func:`add_interval_column`)."""
    K = lay.intervals
    args = ArgumentMap(argument_rows(model, lay.linear)["all"].stop, K, lay.n, n_p)
    for k in range(K):
        add_interval_column(args, k, model, lay, x_scale, k)
    return args


def point_arguments(model: ProblemModel, lay: "ShootingLayout", x_scale: np.ndarray, n_p: int) -> ArgumentMap:
    """The arguments ``[x, u, p, t0, tf, tau]`` (a DAE's ``[x, u, p, t0, tf, tau, z]``) of the
    functions at the boundaries (:func:`transcriptions.derivatives.point_function`): the path
    constraints and the algebraic equations, boundary ``j`` with the control ``path_u[j]``."""
    nx, nu, npar = model.nx, model.nu, model.np_
    n_fun = function_parameters(model)
    args = ArgumentMap(nx + nu + n_fun + 3 + model.nz, len(lay.path_x), lay.n, n_p)
    for j, (xc, uc) in enumerate(zip(lay.path_x, lay.path_u)):
        ids = lay.x_index[:, xc]
        args.variables(j, 0, ids, x_scale[ids])
        if nu:
            ids = lay.u_index[:, uc]
            args.variables(j, nx, ids, x_scale[ids])
        if npar:
            args.variables(j, nx + nu, lay.p_index, x_scale[lay.p_index])
        static, varying = parameter_columns(model, int(xc))
        args.inputs(j, nx + nu + npar, static + varying)
        at = nx + nu + n_fun
        for r, index, spec in ((at, lay.t0_index, model.t0), (at + 1, lay.tf_index, model.tf)):
            args.time(j, r, index, spec.fixed, x_scale[index] if index is not None else 1.0)
        args.z[args.nz * j + at + 2] = lay.tau[xc]
        if model.nz:
            ids = lay.z_index[:, xc]
            args.variables(j, at + 3, ids, x_scale[ids])
    return args
