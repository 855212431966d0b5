"""The scaled KKT error of the SQP iterates (IPOPT's scaling of stationarity and
complementarity by the size of the multipliers, ``s_max = 100``)."""

from __future__ import annotations

import numpy as np


def kkt_error(x, g, grad, JTlam, lam_g, lam_x, lbx, ubx, lbg, ubg):
    """``(error, stationarity, primal infeasibility, complementarity)``.

    Stationarity ``|grad f + J^T lam_g + lam_x|_inf``; infeasibility the largest bound or row
    violation; complementarity ``lam * distance to the active side`` (a multiplier of the wrong
    sign, or on an infinite side, counts with distance 1).  Stationarity and complementarity are
    divided by ``max(100, mean |lam|) / 100``.
    """
    n, m = len(x), len(g)
    s_max = 100.0
    s_d = max(s_max, (np.abs(lam_g).sum() + np.abs(lam_x).sum()) / max(1, n + m)) / s_max
    stat = float(np.abs(grad + JTlam + lam_x).max(initial=0.0)) / s_d
    prim = max(float(np.max(np.maximum(0.0, np.maximum(lbx - x, x - ubx)), initial=0.0)),
               float(np.max(np.maximum(0.0, np.maximum(lbg - g, g - ubg)), initial=0.0)))
    comp = 0.0
    for val, lam, lo, up in ((g, lam_g, lbg, ubg), (x, lam_x, lbx, ubx)):
        with np.errstate(invalid="ignore"):
            c_up = np.where(lam > 0, lam * np.where(np.isfinite(up), np.abs(up - val), 1.0), 0.0)
            c_lo = np.where(lam < 0, -lam * np.where(np.isfinite(lo), np.abs(val - lo), 1.0), 0.0)
        if c_up.size:
            comp = max(comp, float(np.maximum(c_up, c_lo).max()))
    comp /= s_d
    return max(stat, prim, comp), stat, prim, comp
