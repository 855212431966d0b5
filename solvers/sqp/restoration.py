"""The least-squares step that relaxes an inconsistent QP subproblem and decides local
infeasibility.

When the linearised rows and the bounds have no common point, the step of the SQP method is
taken on the QP with the rows relaxed by the residual of the least-squares step (the normal
step of Byrd-Omojokun / Vardi relaxation methods)

    min_d  1/2 |J_T d - b_T|^2 + zeta/2 |d|^2   s.t.   lo_x <= d <= up_x,

with ``T`` the equality rows and the inequality rows violated at ``d = 0`` (their violated
side as target).  It is solved by the working-set rounds on the same KKT matrix: the rows of
``T`` get ``-1`` on their diagonal (their multiplier is the residual), no Hessian, ``zeta`` on the
variables' diagonal.  When this step cannot reduce the l1 violation at an infeasible point,
the point is a stationary point of the violation: the problem is locally infeasible.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .kkt import KKT
from .working_set import QPData, WorkingSet, WorkingSetSolver


def least_squares_step(kkt: KKT, qp: QPData, deadline=None, zeta: float = 1e-8):
    """``(d, converged)``: the least-squares step of the module docstring."""
    lo, up = qp.lo_g, qp.up_g
    below, above = lo > 0, up < 0                 # rows violated at d = 0
    target = qp.eq_g | below | above
    b = np.where(qp.eq_g | below, np.where(np.isfinite(lo), lo, 0.0), np.where(np.isfinite(up), up, 0.0))
    ls_qp = dataclasses.replace(qp, hv=np.zeros_like(qp.hv), grad=np.zeros_like(qp.grad),
                                lo_g=np.where(target, b, -np.inf), up_g=np.where(target, b, np.inf), eq_g=target)
    ws = WorkingSet(np.zeros(len(lo), np.int8), np.zeros(len(qp.lo_x), np.int8))
    step = WorkingSetSolver(kkt).solve(ls_qp, ws, max_rounds=20, deadline=deadline, shift=zeta,
                                       row_diag=np.ones(len(lo)))
    if step is None:
        return np.zeros(len(qp.lo_x)), False
    return np.clip(step.d, qp.lo_x, qp.up_x), step.converged


def relaxed_targets(Jd: np.ndarray, lo: np.ndarray, up: np.ndarray, eq: np.ndarray, margin: float = 1e-9):
    """Row limits moved by the residual of ``Jd`` outside ``[lo, up]`` (an equality row moves as
    a whole), widened by a small ``margin``; and the residual's l1 norm."""
    r = np.where(Jd > up, Jd - up, np.where(Jd < lo, Jd - lo, 0.0))
    widened = r + np.sign(r) * (np.abs(r) * margin + margin)
    lo2 = lo + np.where(eq, r, np.minimum(widened, 0.0))
    up2 = up + np.where(eq, r, np.maximum(widened, 0.0))
    return lo2, up2, float(np.abs(r).sum())
