"""The :class:`ocp.Solution` of a multiple-shooting NLP, its costates and its multipliers.

* **Segments.** Interval ``k``'s state polynomial passes through the transcribed states at its
  two ends and the states the NLP's own integrator reaches at the interior points of
  :data:`SAMPLE_POINTS` Legendre-Gauss-Lobatto points (:func:`transcriptions.shooting_functions.sample_function`),
  so interpolation, plots and the verification's dense grid follow the integrated trajectory;
  its control polynomial is the interval's constant (one support point, in the middle) or the
  line between the values at its ends.
* **Costates** from the continuity multipliers: with the NLP Lagrangian
  ``J + sum_k nu_k^T (x_{k+1} - F_k(x_k, ...)) + ...`` (physical rows, the sign convention of
  :class:`ocp.nlp.NLPResult`), stationarity in ``x_{k+1}`` is the discrete adjoint recursion
  ``lambda_{k+1} = dQ_{k+1}/dx + (dF_{k+1}/dx)^T lambda_{k+2}`` with::

      lambda(t_{k+1}) = -nu_k               (k = 0 .. K-1)
      lambda(t_0)     = (dF_0/dx)^T lambda(t_1) + dQ_0/dx   (+ the integral constraints' terms)

  the costate of ``H = L + lambda^T f`` at the boundaries (``Q_k`` the running cost's quadrature
  of interval ``k``); an active path constraint at a boundary makes the value there the one
  from the left.
* **Multiplier data** (warm starts, :mod:`transcriptions.multipliers`' format): the costates at
  the boundaries, the path and state-bound multipliers as densities over the boundaries'
  trapezoidal weights, the control-bound multipliers over their intervals, the point
  quantities; on the same mesh :meth:`ShootingProblem.initial_multipliers` puts them back exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ocp.parameters import bind_model, recorded_values

from .base import TranscribedProblem, unpack_decision
from .extraction import algebraic_fields, multiplier_extras, solution_stats
from .measurements import least_squares_data
from .multipliers import with_end_multipliers
from .nodes import legendre_gauss_lobatto

#: Legendre-Gauss-Lobatto points per interval of the solution's state polynomial (both ends included)
SAMPLE_POINTS = 5


def interior_samples() -> np.ndarray:
    """The interior sample points ``s`` in (0, 1) of an interval."""
    x, _ = legendre_gauss_lobatto(SAMPLE_POINTS)
    return (x[1:-1] + 1.0) * 0.5


def interp_rows(tau_new: np.ndarray, tau_old: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Each row of ``values`` (at ``tau_old``) linearly interpolated at ``tau_new``."""
    values = np.asarray(values, float)
    order = np.argsort(tau_old, kind="stable")
    to, vo = np.asarray(tau_old, float)[order], values[:, order]
    return np.vstack([np.interp(tau_new, to, row) for row in vo]) if vo.shape[0] else np.zeros((0, len(tau_new)))


@dataclass
class ShootingProblem(TranscribedProblem):
    """A multiple-shooting NLP with what maps its results back (``quadrature``: the boundaries'
    trapezoidal weights in tau; ``parts``: the pointwise functions and their arguments)."""

    parts: Any = None

    def start_point(self, model, guess: dict | None = None):
        """The start of a re-solve (:meth:`TranscribedProblem.retarget`): the functions' points
        the boundaries (:class:`transcriptions.multiple_shooting.ShootingStart`)."""
        return self.transcription.start_point(model, self.layout, guess)

    # -- the physical weights --------------------------------------------------------------
    def node_dt(self, t0: float, tf: float) -> np.ndarray:
        """The physical trapezoidal weight of every boundary."""
        return (tf - t0) * 0.5 * np.asarray(self.quadrature, float)

    def control_dt(self, t0: float, tf: float) -> np.ndarray:
        """The physical length each control column acts over (an interval; linear: its boundary's weight)."""
        lay = self.layout
        if lay.linear:
            return self.node_dt(t0, tf)
        return (tf - t0) * 0.5 * np.diff(lay.tau)

    def control_tau(self) -> np.ndarray:
        """Where each control column sits in tau (constant: the middle of its interval)."""
        tau = self.layout.tau
        return tau.copy() if self.layout.linear else 0.5 * (tau[:-1] + tau[1:])

    # -- the solution ----------------------------------------------------------------------
    def solution(self, result, wall_time: float | None = None):
        """The :class:`ocp.Solution` of an :class:`ocp.nlp.NLPResult` (see the module docstring)."""
        from ocp.solution import Solution

        tr, model, nlp, lay = self.transcription, self.model, self.nlp, self.layout
        xphys = nlp.unscale_x(result.x)
        t0, tf, P, X, U = unpack_decision(model, lay, xphys)
        Z = np.asarray(xphys[lay.z_index], float) if model.nz else None
        times = t0 + (tf - t0) * (lay.tau + 1.0) * 0.5
        lam_g, lam_x = nlp.unscale_multipliers(result.lam_g, result.lam_x)
        args = self.parts.interval_args.at(np.asarray(result.x, float), nlp.p_value)
        costates = self.costates(lam_g, args)
        sol = Solution(
            problem_name=model.name, transcription=tr.name, solver=result.backend, status=result.status,
            message=result.message, objective_min=float(result.f) * nlp.f_scale,
            sense=getattr(model.problem, "sense", "min"), t=times,
            state_names=list(model.state_names), control_names=list(model.control_names),
            parameter_names=list(model.parameter_names), state_values=X.T.copy(),
            control_values_colloc=U.T.copy(), colloc_index=lay.colloc.copy(), parameter_values=P.copy(),
            t0=t0, tf=tf, segments=self.segments(times, X, U, args, Z),
            x_lo=model.x_lo, x_up=model.x_up, u_lo=model.u_lo, u_up=model.u_up,
            **algebraic_fields(model, None if Z is None else Z[:, lay.colloc]),
            costate_values=None if costates is None else costates.T.copy(),
            stats=solution_stats(self, result, lay, wall_time), log=result.log,
            multiplier_data=self.multiplier_data(lam_g, lam_x, t0, tf, costates),
        )
        sol.extras.update(multiplier_extras(lay, lam_g, lam_x, self.node_dt(t0, tf)))
        sol.estimation_data = least_squares_data(self, result)
        errors = self.integration_errors(args, X)
        sol.extras["integration_errors"] = errors
        sol.stats["max_integration_error"] = float(errors.max(initial=0.0))
        if model.inputs:
            sol.input_values = recorded_values(model.inputs, nlp.p_value, len(times))
            model = bind_model(model, sol.input_values, times)
        sol.attach(model)
        return sol

    def segments(self, times: np.ndarray, X: np.ndarray, U: np.ndarray, args: np.ndarray,
                 Z: np.ndarray | None = None) -> list:
        """One :class:`ocp.solution.Segment` per interval: the states at its ends and at the
        interior sample points (integrated; the ends alone when the integration fails), the
        constant or linear control; a DAE's (``Z`` (nz, K + 1) at the boundaries) see
        :meth:`dae_segments`."""
        from ocp.solution import Segment

        if Z is not None:
            return self.dae_segments(times, X, U, args, Z)
        lay, nx = self.layout, self.model.nx
        s = interior_samples()
        K = lay.intervals
        try:
            inner = np.asarray(self.parts.samples(args), float).reshape(nx, K, len(s))
            if not np.all(np.isfinite(inner)):
                raise RuntimeError("samples are not finite")
        except RuntimeError:
            s, inner = np.zeros(0), np.zeros((nx, K, 0))
        local = np.concatenate([[0.0], s, [1.0]])
        out = []
        for k in range(K):
            a, b = float(times[k]), float(times[k + 1])
            values = np.column_stack([X[:, k], inner[:, k, :], X[:, k + 1]]).T
            if lay.linear:
                ct, cv = np.array([a, b]), U[:, [k, k + 1]].T.copy()
            else:
                ct, cv = np.array([0.5 * (a + b)]), U[:, [k]].T.copy()
            out.append(Segment(t_start=a, t_end=b, state_times=a + (b - a) * local, state_values=values,
                               control_times=ct, control_values=cv))
        return out

    def dae_segments(self, times: np.ndarray, X: np.ndarray, U: np.ndarray, args: np.ndarray,
                     Z: np.ndarray) -> list:
        """A DAE's segments: the states as an ODE's, and the algebraic states' polynomial through
        the interval's start value (the decision variables at the boundary) and the values IDAS
        reaches at the interior sample points and at the end (the left limit: with constant
        controls the algebraic states jump at the boundaries with the controls).  A segment's
        algebraic polynomial lives on its control points (:class:`ocp.solution.Segment`), so
        here those are the state's support points, with the interval's constant or linear
        control evaluated there (the same control polynomial).  Without integrated samples
        (the integration fails) the ends' decision values."""
        from ocp.solution import Segment

        lay, nx, nz = self.layout, self.model.nx, self.model.nz
        s = interior_samples()
        K, ns = lay.intervals, len(s) + 1
        try:
            inner = np.asarray(self.parts.samples(args), float).reshape(nx + nz, K, ns)
            if not np.all(np.isfinite(inner)):
                raise RuntimeError("samples are not finite")
            z_end = inner[nx:, :, -1]
        except RuntimeError:
            s, inner, z_end = np.zeros(0), np.zeros((nx + nz, K, 1)), Z[:, 1:]
        local = np.concatenate([[0.0], s, [1.0]])
        out = []
        for k in range(K):
            a, b = float(times[k]), float(times[k + 1])
            states = np.column_stack([X[:, k], inner[:nx, k, :len(s)], X[:, k + 1]]).T
            algebraic = np.column_stack([Z[:, k], inner[nx:, k, :len(s)], z_end[:, k]]).T
            ub = U[:, k + 1] if lay.linear else U[:, k]
            controls = U[:, k][None, :] + local[:, None] * (ub - U[:, k])[None, :]
            tt = a + (b - a) * local
            out.append(Segment(t_start=a, t_end=b, state_times=tt, state_values=states, control_times=tt.copy(),
                               control_values=controls, algebraic_values=algebraic))
        return out

    def integration_errors(self, args: np.ndarray, X: np.ndarray) -> np.ndarray:
        """Each interval's local integration error (the step-doubling check of the parts); inf
        where the integration fails."""
        try:
            return np.asarray(self.parts.integration_errors(args, X), float)
        except RuntimeError:
            return np.full(self.layout.intervals, np.inf)

    def costates(self, lam_g: np.ndarray | None, args: np.ndarray) -> np.ndarray | None:
        """The costates (nx, K + 1) from the continuity multipliers (see the module docstring);
        None without multipliers or when the estimate fails (it is never fatal)."""
        if lam_g is None:
            return None
        lay, model = self.layout, self.model
        try:
            lam = np.zeros((model.nx, lay.intervals + 1))
            lam[:, 1:] = -np.asarray(lam_g, float)[lay.defect_rows]
            weights = np.concatenate([lam[:, 1], np.ones(int(model.running_cost is not None)),
                                      np.asarray(lam_g, float)[lay.integral_rows]])
            lam[:, 0] = np.asarray(self.parts.state_jacobian(args[:, 0]), float).T @ weights
        except Exception:  # noqa: BLE001 - an estimate, never fatal
            return None
        return lam if np.all(np.isfinite(lam)) else None

    # -- multipliers ------------------------------------------------------------------------
    def multiplier_data(self, lam_g, lam_x, t0: float, tf: float, costates) -> dict[str, Any] | None:
        """The mesh-independent multipliers (:mod:`transcriptions.multipliers`' keys, with the
        boundary-based densities of multiple shooting under ``"shooting"``)."""
        if lam_g is None or lam_x is None or costates is None:
            return None
        lay, model = self.layout, self.model
        lam_g, lam_x = np.asarray(lam_g, float), np.asarray(lam_x, float)
        dt_node = self.node_dt(t0, tf)
        safe = np.where(dt_node > 0, dt_node, np.inf)
        path = lam_g[lay.path_rows] / safe[None, :] if lay.path_rows.size else None
        states = lam_x[lay.x_index] / safe[None, :]
        tau_c = self.control_tau()
        dt_c = self.control_dt(t0, tf)
        own = {"path_density": path, "state_density": states}
        algebraic = {}
        if model.nz:
            own["algebraic_density"] = lam_g[lay.algebraic_rows] / safe[None, :]
            own["algebraic_bound_density"] = lam_x[lay.z_index] / safe[None, :]
            algebraic = {key: interp_rows(tau_c, lay.tau, own[key])
                         for key in ("algebraic_density", "algebraic_bound_density")}
        return {
            "tau": lay.tau.copy(), "tau_colloc": tau_c, "costates": np.asarray(costates, float).copy(),
            "path_density": None if path is None else interp_rows(tau_c, lay.tau, path),
            "control_density": lam_x[lay.u_index] / np.where(dt_c > 0, dt_c, np.inf)[None, :] if model.nu else None,
            "state_density": interp_rows(tau_c, lay.tau, states),
            "boundary": lam_g[lay.boundary_rows].copy() if lay.boundary_rows.size else None,
            "integral": lam_g[lay.integral_rows].copy() if lay.integral_rows.size else None,
            "x_initial": lam_x[lay.x_index[:, 0]].copy(), "x_final": lam_x[lay.x_index[:, -1]].copy(),
            "t0": float(lam_x[lay.t0_index]) if lay.t0_index is not None else None,
            "tf": float(lam_x[lay.tf_index]) if lay.tf_index is not None else None,
            "parameters": lam_x[lay.p_index].copy() if model.np_ else None,
            **algebraic, "shooting": own,
        }

    def initial_multipliers(self, data: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        """Scaled ``(lam_g0, lam_x0)`` of this NLP from multiplier data of this or another
        transcription (exact on the same mesh)."""
        lay, model, nlp = self.layout, self.model, self.nlp
        lam_g, lam_x = np.zeros(nlp.m), np.zeros(nlp.n)
        x0 = nlp.unscale_x(nlp.x0)
        t0 = float(x0[lay.t0_index]) if lay.t0_index is not None else float(model.t0.fixed)
        tf = float(x0[lay.tf_index]) if lay.tf_index is not None else float(model.tf.fixed)
        dt_node = self.node_dt(t0, tf)
        lam_g[lay.defect_rows] = -interp_rows(lay.tau[1:], data["tau"], data["costates"])
        own = data.get("shooting") or {}
        if lay.path_rows.size:
            density = own.get("path_density")
            if density is not None and density.shape[0] == lay.path_rows.shape[0]:
                lam_g[lay.path_rows] = interp_rows(lay.tau, data["tau"], density) * dt_node[None, :]
            elif data.get("path_density") is not None and data["path_density"].shape[0] == lay.path_rows.shape[0]:
                lam_g[lay.path_rows] = interp_rows(lay.tau, data["tau_colloc"], data["path_density"]) * dt_node[None, :]
        if model.nz:
            self.algebraic_multipliers(data, lam_g, lam_x, dt_node)
        for rows, key in ((lay.boundary_rows, "boundary"), (lay.integral_rows, "integral")):
            if rows.size and data.get(key) is not None and len(data[key]) == len(rows):
                lam_g[rows] = data[key]
        if model.nu and data.get("control_density") is not None:
            lam_x[lay.u_index] = interp_rows(self.control_tau(), data["tau_colloc"], data["control_density"]) \
                * self.control_dt(t0, tf)[None, :]
        if own.get("state_density") is not None:
            lam_x[lay.x_index] = interp_rows(lay.tau, data["tau"], own["state_density"]) * dt_node[None, :]
        elif data.get("state_density") is not None:
            lam_x[lay.x_index] = interp_rows(lay.tau, data["tau_colloc"], data["state_density"]) * dt_node[None, :]
        return with_end_multipliers(lam_g, lam_x, lay, model, nlp, data)

    def algebraic_multipliers(self, data: dict[str, Any], lam_g: np.ndarray, lam_x: np.ndarray,
                              dt_node: np.ndarray) -> None:
        """The algebraic equations' and the algebraic states' bound multipliers at the boundaries
        (physical, into ``lam_g``, ``lam_x``) from multiplier data: this transcription's own
        densities at the boundaries, or another's at its collocation points."""
        lay, nz = self.layout, self.model.nz
        own = data.get("shooting") or {}
        for key, target, index in (("algebraic_density", lam_g, lay.algebraic_rows),
                                   ("algebraic_bound_density", lam_x, lay.z_index)):
            if own.get(key) is not None and own[key].shape[0] == nz:
                target[index] = interp_rows(lay.tau, data["tau"], own[key]) * dt_node[None, :]
            elif data.get(key) is not None and data[key].shape[0] == nz:
                target[index] = interp_rows(lay.tau, data["tau_colloc"], data[key]) * dt_node[None, :]
