"""Moving NLP multipliers from one mesh to another (warm starts of mesh refinement).

The multipliers of a transcribed problem are not functions of time themselves,
but each kind is a function of time times a mesh quantity:

* defect multipliers ``nu``: the costate ``lambda(t)`` through the covector
  mapping of :mod:`transcriptions.costates` (``lambda_c = -(B^T nu)_c / w_c`` at
  collocation points, the transversality values ``(A^T nu)_start`` and
  ``-(A^T nu)_end`` at the interval ends);
* path-constraint multipliers, the algebraic equations' multipliers and bound multipliers of
  controls and algebraic states (and of states at collocation points): a density ``mu(t)``
  times the physical quadrature weight ``dt_c = (t_f - t_0)/2 * w_c`` of their point;
* boundary-constraint and integral-constraint multipliers, the multipliers of the
  fixed initial/final states, of ``t0``, ``tf`` and the parameters: point quantities,
  one per NLP entry on every mesh.

:func:`multiplier_data` extracts these functions (sampled at the old mesh's
normalised times ``tau``) from a solved :class:`~transcriptions.base.TranscribedProblem`;
:func:`initial_multipliers` rebuilds the scaled ``lam_g0``/``lam_x0`` of another
mesh's NLP from them: densities and costates are interpolated linearly in ``tau``,
and per interval the defect multipliers are the least-squares solution of the
covector-mapping equations (exact for the Gauss and Radau schemes when the costate
is the one of the old mesh at the same points).
"""

from __future__ import annotations

from typing import Any

import numpy as np


def multiplier_data(tp, lam_g_phys: np.ndarray, lam_x_phys: np.ndarray, t0: float, tf: float,
                    layout=None, quadrature: np.ndarray | None = None,
                    costates: np.ndarray | None = None) -> dict[str, Any] | None:
    """Mesh-independent multiplier data of a solved transcribed problem.

    Parameters
    ----------
    tp : TranscribedProblem
        The transcribed problem that was solved (a Scheme-based transcription).
    lam_g_phys, lam_x_phys : ndarray
        Physical multipliers (:meth:`ocp.nlp.NLP.unscale_multipliers`).
    t0, tf : float
        The solution's initial and final time.
    layout, quadrature : optional
        The layout and quadrature weights of the solved mesh when they differ from
        ``tp``'s (free mesh points: the optimised boundaries).
    costates : ndarray, optional
        The costates of this solution when already computed (otherwise from
        ``tp.transcription.costates``).

    Returns
    -------
    dict or None
        ``None`` when the transcription has no covector mapping.
    """
    lay = tp.layout if layout is None else layout
    model = tp.model
    if lam_g_phys is None or lam_x_phys is None or lay.defect_rows.size == 0 and model.nx:
        return None
    if costates is None:
        costates = tp.transcription.costates(lay, lam_g_phys[lay.defect_rows], None)
    if costates is None or not np.all(np.isfinite(costates)):
        return None
    dt_w = (tf - t0) * 0.5 * np.asarray(tp.quadrature if quadrature is None else quadrature, float)
    safe = np.where(dt_w > 0, dt_w, np.inf)
    tau_c = lay.tau[lay.colloc]
    lam_x = np.asarray(lam_x_phys, float)
    data: dict[str, Any] = {
        "tau": np.asarray(lay.tau, float).copy(),
        "tau_colloc": tau_c.copy(),
        "costates": np.asarray(costates, float).copy(),
        "path_density": (lam_g_phys[lay.path_rows] / safe[None, :]) if lay.path_rows.size else None,
        "control_density": (lam_x[lay.u_index] / safe[None, :]) if model.nu else None,
        "state_density": lam_x[lay.x_index[:, lay.colloc]] / safe[None, :],
        "boundary": lam_g_phys[lay.boundary_rows].copy() if lay.boundary_rows.size else None,
        "integral": lam_g_phys[lay.integral_rows].copy() if getattr(lay, "integral_rows", np.zeros(0)).size else None,
        "x_initial": lam_x[lay.x_index[:, 0]].copy(),
        "x_final": lam_x[lay.x_index[:, -1]].copy(),
        "t0": float(lam_x[lay.t0_index]) if lay.t0_index is not None else None,
        "tf": float(lam_x[lay.tf_index]) if lay.tf_index is not None else None,
        "parameters": lam_x[lay.p_index].copy() if model.np_ else None,
    }
    if model.nz:
        data["algebraic_density"] = (lam_g_phys[lay.algebraic_rows] / safe[None, :]
                                     if lay.algebraic_rows.size else None)
        data["algebraic_bound_density"] = lam_x[lay.z_index] / safe[None, :]
    return data


def _interp_rows(tau_new: np.ndarray, tau_old: np.ndarray, values: np.ndarray) -> np.ndarray:
    order = np.argsort(tau_old, kind="stable")
    to, vo = tau_old[order], values[:, order]
    return np.vstack([np.interp(tau_new, to, row) for row in vo]) if vo.shape[0] else np.zeros((0, len(tau_new)))


def defect_multipliers(layout, costates: np.ndarray) -> np.ndarray:
    """Physical defect multipliers (nx, n_defects) whose covector mapping is ``costates``.

    ``costates`` (nx, n_points) are values at the layout's points.  Per interval
    ``k`` (``frac = d tau / d xi``), the unknown ``nu_k`` (nx, nd) solves in the
    least-squares sense::

        nu_k B[:, c] = -w_c lambda(t_c)          (each collocation point c)
        (nu_k A)[:, 0] = lambda(start),   -(nu_k A)[:, -1] = lambda(end)

    the end equations only at ends that are no collocation points (there the
    mapping of :func:`~transcriptions.costates.collocation_costates` uses them).
    """
    nx = costates.shape[0]
    is_colloc = np.zeros(len(layout.tau), bool)
    is_colloc[layout.colloc] = True
    blocks = []
    for k, sc in enumerate(layout.schemes):
        frac = 0.5 * (layout.boundaries[k + 1] - layout.boundaries[k])
        ids = layout.interval_points[k]
        cids = layout.interval_colloc[k]
        lam_pts = costates[:, ids]                                   # (nx, n_p)
        lam_col = costates[:, layout.colloc[cids]]                  # (nx, n_c)
        rows_M, rows_R = [sc.B.T], [-(sc.weights[:, None] * lam_col.T)]
        # the transversality values where the covector mapping uses them (ends that are
        # no collocation points)
        if not is_colloc[ids[0]]:
            rows_M.append(sc.A[:, 0][None, :]); rows_R.append(lam_pts[:, 0][None, :])
        if not is_colloc[ids[-1]]:
            rows_M.append(-sc.A[:, -1][None, :]); rows_R.append(lam_pts[:, -1][None, :])
        M, R = np.vstack(rows_M), np.vstack(rows_R)                  # (n_eq, nd), (n_eq, nx)
        sol, *_ = np.linalg.lstsq(M, R, rcond=None)                  # (nd, nx)
        blocks.append(sol.T)
    return np.hstack(blocks) if blocks else np.zeros((nx, 0))


def initial_multipliers(tp, data: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """Scaled ``(lam_g0, lam_x0)`` for ``tp.nlp`` from :func:`multiplier_data` of another mesh."""
    lay, model, nlp = tp.layout, tp.model, tp.nlp
    lam_g = np.zeros(nlp.m)
    lam_x = np.zeros(nlp.n)
    tau, tau_c = np.asarray(lay.tau, float), np.asarray(lay.tau[lay.colloc], float)
    # densities times the new mesh's physical quadrature weights, at the start point's time span
    x0_phys = nlp.unscale_x(nlp.x0)
    t0 = float(x0_phys[lay.t0_index]) if lay.t0_index is not None else float(model.t0.fixed)
    tf = float(x0_phys[lay.tf_index]) if lay.tf_index is not None else float(model.tf.fixed)
    dt_w = (tf - t0) * 0.5 * np.asarray(tp.quadrature, float)

    lam_new = _interp_rows(tau, data["tau"], data["costates"])
    nu = defect_multipliers(lay, lam_new)
    lam_g[lay.defect_rows] = nu
    if lay.path_rows.size and data.get("path_density") is not None \
            and data["path_density"].shape[0] == lay.path_rows.shape[0]:
        lam_g[lay.path_rows] = _interp_rows(tau_c, data["tau_colloc"], data["path_density"]) * dt_w[None, :]
    if lay.boundary_rows.size and data.get("boundary") is not None \
            and len(data["boundary"]) == len(lay.boundary_rows):
        lam_g[lay.boundary_rows] = data["boundary"]
    rows = getattr(lay, "integral_rows", np.zeros(0, int))
    if rows.size and data.get("integral") is not None and len(data["integral"]) == len(rows):
        lam_g[rows] = data["integral"]
    if model.nu and data.get("control_density") is not None:
        lam_x[lay.u_index] = _interp_rows(tau_c, data["tau_colloc"], data["control_density"]) * dt_w[None, :]
    if lay.algebraic_rows.size and data.get("algebraic_density") is not None \
            and data["algebraic_density"].shape[0] == lay.algebraic_rows.shape[0]:
        lam_g[lay.algebraic_rows] = _interp_rows(tau_c, data["tau_colloc"], data["algebraic_density"]) * dt_w[None, :]
    if model.nz and data.get("algebraic_bound_density") is not None \
            and data["algebraic_bound_density"].shape[0] == model.nz:
        lam_x[lay.z_index] = _interp_rows(tau_c, data["tau_colloc"], data["algebraic_bound_density"]) * dt_w[None, :]
    lam_x[lay.x_index[:, lay.colloc]] = _interp_rows(tau_c, data["tau_colloc"], data["state_density"]) * dt_w[None, :]
    return with_end_multipliers(lam_g, lam_x, lay, model, nlp, data)


def with_end_multipliers(lam_g: np.ndarray, lam_x: np.ndarray, lay: Any, model: Any, nlp: Any,
                         data: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """``lam_g``, ``lam_x`` (physical) with the bound multipliers of the end states, the free
    times and the decision parameters of ``data`` placed in ``lam_x``, both scaled as the NLP's
    (the inverse of ``NLP.unscale_multipliers``), entries that are not finite set to 0."""
    lam_x[lay.x_index[:, 0]] = data["x_initial"]
    lam_x[lay.x_index[:, -1]] = data["x_final"]
    if lay.t0_index is not None and data.get("t0") is not None:
        lam_x[lay.t0_index] = data["t0"]
    if lay.tf_index is not None and data.get("tf") is not None:
        lam_x[lay.tf_index] = data["tf"]
    if model.np_ and data.get("parameters") is not None:
        lam_x[lay.p_index] = data["parameters"]
    lam_g = lam_g * nlp.g_scale / nlp.f_scale
    lam_x = lam_x * nlp.x_scale / nlp.f_scale
    lam_g[~np.isfinite(lam_g)] = 0.0
    lam_x[~np.isfinite(lam_x)] = 0.0
    return lam_g, lam_x
