"""A-posteriori verification of a solution.

Three numbers every solve reports:

* ``terminal_error``: the largest violation of the fixed initial/final values
  and of the boundary constraints (physical units);
* ``max_path_violation``: the largest violation of the path constraints and of
  the state/control bounds at the nodes, each divided by max(1, |bound|) (so a
  bound of 5.6e5 violated by IPOPT's relative bound relaxation of 1e-8 reads
  1e-8, not 5.6e-3);
* ``integral_violation`` (problems with integral constraints): the largest
  violation of ``lo <= int q dt <= up`` with the integrals computed by
  :func:`integral_values` (Gauss-Legendre on the solution's interpolants, not the
  transcription's quadrature); ``integral_values`` holds the integrals;
* ``propagation_error``: the dynamics integrated with
  :func:`scipy.integrate.solve_ivp` (DOP853) from the transcribed initial state
  under the control interpolant, interval by interval, compared with the
  transcribed final state: ``max_i |x_ode_i(tf) - x_i(tf)| / max(1, max_t |x_i(t)|)``.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np


def _violation(v: np.ndarray, lo: np.ndarray, up: np.ndarray, relative: bool = False) -> np.ndarray:
    """Violation of lo <= v <= up; with ``relative``, divided by max(1, |bound|)."""
    v = np.asarray(v, float)
    lo = np.broadcast_to(np.asarray(lo, float), v.shape)
    up = np.broadcast_to(np.asarray(up, float), v.shape)
    with np.errstate(invalid="ignore"):
        below = np.maximum(0.0, lo - v)
        above = np.maximum(0.0, v - up)
        if relative:
            below = below / np.maximum(1.0, np.abs(np.where(np.isfinite(lo), lo, 0.0)))
            above = above / np.maximum(1.0, np.abs(np.where(np.isfinite(up), up, 0.0)))
        out = np.maximum(below, above)
    return np.where(np.isnan(v), np.inf, out)


def verify_solution(sol, model, rtol: float = 1e-9, atol: float = 1e-9) -> dict[str, Any]:
    """Compute the a-posteriori checks of ``sol`` against ``model`` (see module docstring)."""
    from scipy.integrate import solve_ivp

    X = sol.state_values
    P = sol.parameter_values
    out: dict[str, Any] = {}

    # boundary
    errs = {}
    for idx, val, label, row in ((model.initial_index, model.initial_value, "initial", 0),
                                 (model.final_index, model.final_value, "final", -1)):
        for i, v in zip(idx, val):
            errs[f"{label}:{model.state_names[i]}"] = abs(float(X[row, i]) - float(v))
    if model.boundary is not None:
        e = np.asarray(model.boundary(sol.t0, X[0], sol.tf, X[-1], P), float).reshape(-1)
        for lab, ve in zip(model.boundary_labels, _violation(e, model.boundary_lo, model.boundary_up)):
            errs[lab] = float(ve)
    out["boundary_errors"] = errs
    out["terminal_error"] = max(errs.values()) if errs else 0.0

    # path and bounds at the nodes
    c = sol.colloc_index
    pv = [float(_violation(X, model.x_lo, model.x_up, True).max(initial=0.0))]
    if model.nu:
        pv.append(float(_violation(sol.control_values_colloc, model.u_lo, model.u_up, True).max(initial=0.0)))
    if model.path is not None and len(c):
        n = len(c)
        Pm = np.tile(P[:, None], (1, n)) if len(P) else np.zeros((0, n))
        g = np.asarray(model.path.map(n)(X[c].T, sol.control_values_colloc.T, sol.t[c][None, :], Pm), float)
        pv.append(float(_violation(g, model.path_lo[:, None], model.path_up[:, None], True).max(initial=0.0)))
    out["max_path_violation"] = max(pv)
    if getattr(model, "integral", None) is not None:
        q = integral_values(sol, model)
        out["integral_values"] = {lab: float(v) for lab, v in zip(model.integral_labels, q)}
        out["integral_violation"] = float(_violation(q, model.integral_lo, model.integral_up).max(initial=0.0))

    # propagation
    F = model.dynamics
    ufun = sol.control_function()
    nx = model.nx
    x = X[0].astype(float).copy()
    ok = True
    message = ""
    n_rhs = 0
    for seg in sol.segments:
        if seg.t_end <= seg.t_start:
            continue

        def rhs(t, y, _seg=seg):
            return np.asarray(F(y, ufun(t), t, P), float).reshape(-1)

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                r = solve_ivp(rhs, (seg.t_start, seg.t_end), x, method="DOP853", rtol=rtol, atol=atol)
            except Exception as exc:  # noqa: BLE001 - reported, not raised
                ok, message = False, f"integration failed: {exc}"
                break
        n_rhs += int(r.nfev)
        if not r.success or not np.all(np.isfinite(r.y[:, -1])):
            ok, message = False, f"integration failed: {r.message}"
            break
        x = r.y[:, -1]
    scale = np.maximum(1.0, np.abs(X).max(axis=0))
    if ok:
        diff = x - X[-1]
        out["propagated_final_state"] = {n: float(x[i]) for i, n in enumerate(model.state_names)}
        out["propagation_errors"] = {n: float(diff[i]) for i, n in enumerate(model.state_names)}
        out["propagation_error"] = float(np.max(np.abs(diff) / scale)) if nx else 0.0
    else:
        out["propagation_error"] = math.inf
        out["propagation_message"] = message
    out["propagation_rhs_evaluations"] = n_rhs
    return out


def integral_values(sol, model, extra_points: int = 4) -> np.ndarray:
    """``int_{t0}^{tf} q dt`` of the integral constraints on the solution's interpolants.

    Gauss-Legendre on every segment with ``extra_points`` more points than the
    segment's state or control interpolant has (exact for the polynomials
    themselves, so what remains is the integrand's own nonlinearity).
    """
    from transcriptions.nodes import legendre_gauss

    ts, ws = [], []
    for seg in sol.segments:
        if seg.t_end <= seg.t_start:
            continue
        n = max(len(seg.state_times), len(seg.control_times)) + int(extra_points)
        x, w = legendre_gauss(n)
        h = 0.5 * (seg.t_end - seg.t_start)
        ts.append(seg.t_start + (x + 1.0) * h)
        ws.append(w * h)
    t, w = np.concatenate(ts), np.concatenate(ws)
    v = sol.interpolate(t)
    n = len(t)
    P = np.asarray(sol.parameter_values, float)
    Pm = np.tile(P[:, None], (1, n)) if len(P) else np.zeros((0, n))
    U = v["controls_array"].T if model.nu else np.zeros((0, n))
    q = np.asarray(model.integral.map(n)(v["states_array"].T, U, t[None, :], Pm), float)
    return q @ w
