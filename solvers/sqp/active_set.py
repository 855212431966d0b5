"""Active-set iterations on the QP subproblem of the SQP method.

OSQP (:mod:`solvers.sqp.osqp_qp`) is a first-order (ADMM) method and its
solutions are accurate to its tolerances only; :func:`refine` turns an OSQP
solution into an exact one by a primal-dual active-set iteration on the
equality-constrained KKT system of the detected active set, which is what lets
the SQP reach 1e-8 KKT residuals.  :func:`active_set_step` computes the step
actually taken: the KKT point of the QP with the *exact* Hessian plus the least
inertia-correcting ``delta I`` on an active set (positive-definiteness tests and
quasi-definite KKT solves by QDLDL, :mod:`solvers.sqp.kkt`, no indefinite
factorisation needed, see its docstring).  :func:`primal_active_set_step` is the
primal active-set method for the degenerate working sets where the primal-dual
iteration fails; :func:`initial_active_set` the start set from the multipliers.

The functions keep state as attributes, read by the SQP loop after a call:
``refine.last_active`` (the active set of the last successful refinement),
``active_set_step.reason`` and ``primal_active_set_step.reason`` (why no step
was found) and ``primal_active_set_step.iterations``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from . import osqp_qp as _osqp_qp
from .kkt import (_gmres_refine, _sym_with_diagonal, is_positive_definite, ldl_inertia, pardiso_inertia,
                  quasidefinite_solve)
from .osqp_qp import INF, check_deadline


def refine(P: sp.spmatrix, q: np.ndarray, A: sp.csc_matrix, l: np.ndarray, u: np.ndarray,
           d: np.ndarray, y: np.ndarray, max_rounds: int = 6, tol: float = 1e-9):
    """Exact QP solution from an approximate one by an active-set iteration.

    ``P`` full symmetric (n x n), rows of ``A`` with ``l == u`` are equalities.
    Starting from the active set the OSQP dual ``y`` indicates, solve the KKT
    system of the active rows exactly; drop rows whose multiplier has the wrong
    sign, add violated rows, repeat.  Returns ``(d, y, ok)``.
    """
    mA = A.shape[0]
    scale_y = max(1.0, np.abs(y).max(initial=0.0))
    eq = l == u
    upper = (y > 1e-7 * scale_y) & (u < INF)
    lower = (y < -1e-7 * scale_y) & (l > -INF)
    act_side = np.zeros(mA, int)           # +1 upper, -1 lower, 2 equality
    act_side[lower] = -1
    act_side[upper] = 1
    act_side[eq] = 2
    Ad = A @ d
    # rows OSQP left violated are active too
    act_side[(act_side == 0) & (Ad > u + 1e-6 * (1 + np.abs(u)))] = 1
    act_side[(act_side == 0) & (Ad < l - 1e-6 * (1 + np.abs(l)))] = -1
    Pf = sp.csc_matrix(P)
    n = Pf.shape[0]
    for _ in range(max_rounds):
        act = np.flatnonzero(act_side != 0)
        Aa = A[act]
        b = np.where(act_side[act] == 1, u[act], l[act])
        K = sp.bmat([[Pf, Aa.T], [Aa, None]], format="csc")
        rhs = np.concatenate([-q, b])
        # P is positive definite (convexified), so [P A'; A -dc I] is quasi-definite and its
        # LDL^T without pivoting (QDLDL) is stable; iterative refinement removes dc.  (SuperLU
        # on the singular KKT matrix of a degenerate active set made BLAS print "On entry to
        # DTRSV parameter number 6 had an illegal value".)
        sol = quasidefinite_solve(Pf, Aa, rhs)
        if sol is None or not np.all(np.isfinite(sol)):
            return d, y, False
        dn = sol[:n]
        ya = sol[n:]
        yn = np.zeros(mA)
        yn[act] = ya
        Ad = A @ dn
        sc = 1.0 + np.abs(np.concatenate([q, b])).max(initial=0.0)
        viol_up = (Ad > u + tol * (1 + np.abs(u))) & (act_side == 0)
        viol_lo = (Ad < l - tol * (1 + np.abs(l))) & (act_side == 0)
        wrong = ((act_side == 1) & (yn < -tol * sc)) | ((act_side == -1) & (yn > tol * sc))
        res = np.abs(K @ sol - rhs).max(initial=0.0)
        if not (viol_up.any() or viol_lo.any() or wrong.any()):
            if res <= 1e-8 * sc:
                yn[(act_side == 1) & (yn < 0)] = 0.0
                yn[(act_side == -1) & (yn > 0)] = 0.0
                refine.last_active = act_side.copy()
                return dn, yn, True
            return d, y, False
        act_side[wrong] = 0
        act_side[viol_up] = 1
        act_side[viol_lo] = -1
    return d, y, False


refine.last_active = None


# ---------------------------------------------------------------------------------------------
# Exact-Hessian steps on an active set: sparse LDL^T (QDLDL) with an inertia test
# ---------------------------------------------------------------------------------------------
class InertiaControl:
    """IPOPT's inertia correction (Wächter & Biegler 2006, Alg. IC) for ``H + delta I``."""

    def __init__(self, delta0: float = 1e-4, delta_min: float = 1e-20, delta_max: float = 1e20):
        self.delta0, self.delta_min, self.delta_max = delta0, delta_min, delta_max
        self.last = 0.0

    def trials(self):
        yield 0.0
        delta = max(self.delta_min, self.last / 3.0) if self.last > 0 else self.delta0
        grow = 8.0 if self.last > 0 else 100.0
        while delta <= self.delta_max:
            yield delta
            delta *= grow


def _matrices(H: sp.spmatrix, A: sp.csc_matrix, m: int):
    """The forms of ``H`` and ``J = A[:m]`` the working-set solves read: ``H`` as coo and csr,
    its diagonal, ``J`` as csc rows and coo."""
    Hc = sp.coo_matrix(H)
    hd = np.zeros(H.shape[0])
    on = Hc.row == Hc.col
    np.add.at(hd, Hc.row[on], Hc.data[on])
    Jm = A[:m] if m > 0 else None
    return Hc, sp.csr_matrix(H), hd, Jm, (sp.coo_matrix(Jm) if m > 0 else None)


def _working_set_solve(Hc, Hcsr, hd, Jm, Jcoo, q, l, u, act_side, m, n, control, shift,
                       fixed_delta, delta_floor, deadline, gmres: bool = False, inertia: str = "finsler"):
    """The KKT point of the QP on the working set ``act_side`` (bounds in it fix their
    variables, rows in it are equalities) with ``H + (delta + shift) I``, ``delta`` the least
    inertia-correcting value.  Returns ``(d, y, delta)``, ``"inconsistent"`` (the working set's
    rows cannot all hold: a degenerate set), another reason string, or ``None`` (no ``delta``
    gives the right inertia).

    ``inertia="finsler"``: the inertia test of ``H + delta I + gamma J_W'J_W`` (QDLDL, stable
    without pivoting) and a quasi-definite solve; ``"pardiso"``: the inertia read from PARDISO's
    pivoted LDL^T of the KKT matrix itself, which also solves it (the barrier mode of the SQP,
    :mod:`solvers.sqp.barrier`, where the Finsler test needs ``gamma`` beyond 1e7)."""
    ab = act_side[m:]
    B = ab != 0
    F = ~B
    W = np.flatnonzero(act_side[:m] != 0)
    nF, nW = int(F.sum()), len(W)
    dB = np.zeros(n)
    bb = np.where(ab == 1, u[m:], l[m:])
    dB[B] = bb[B]
    fidx = -np.ones(n, np.int64)
    fidx[F] = np.arange(nF)
    widx = -np.ones(m, np.int64)
    widx[W] = nF + np.arange(nW)
    # H_FF
    keep = F[Hc.row] & F[Hc.col] & (Hc.row != Hc.col)
    r_h, c_h, v_h = fidx[Hc.row[keep]], fidx[Hc.col[keep]], Hc.data[keep]
    hdF = hd[F] + shift
    if m > 0 and nW:
        kj = (widx[Jcoo.row] >= 0) & F[Jcoo.col]
        r_j, c_j, v_j = widx[Jcoo.row[kj]], fidx[Jcoo.col[kj]], Jcoo.data[kj]
    else:
        r_j = c_j = np.zeros(0, np.int64)
        v_j = np.zeros(0)
    rows = np.concatenate([r_h, r_j, c_j])
    cols = np.concatenate([c_h, c_j, r_j])
    vals = np.concatenate([v_h, v_j, v_j])
    N = nF + nW
    rhs = np.zeros(N)
    rhs[:nF] = -(q + Hcsr @ dB + shift * dB)[F]
    if nW:
        bW = np.where(act_side[W] == 1, u[W], l[W])
        rhs[nF:] = bW - (Jm[W] @ dB)
    # symmetric diagonal scaling (inertia-preserving congruence)
    K0 = _sym_with_diagonal(rows, cols, vals, np.concatenate([hdF, np.zeros(nW)]), N)
    rmax = np.sqrt(abs(K0).max(axis=1).toarray().ravel())
    S = np.where(rmax > 1e-150, 1.0 / np.maximum(rmax, 1e-150), 1.0)
    SF = S[:nF]
    Hs = sp.csr_matrix((v_h * S[r_h] * S[c_h], (r_h, c_h)), shape=(nF, nF))
    Js = sp.csr_matrix((v_j * S[r_j] * S[c_j], (r_j - nF, c_j)), shape=(nW, nF))
    JTJ = (Js.T @ Js).tocsr()
    bs = rhs * S
    sol = None
    if fixed_delta is not None:
        deltas = [fixed_delta]
    elif delta_floor > 0:
        deltas = delta_floor * 8.0 ** np.arange(12)
    else:
        deltas = control.trials()
    for delta in deltas:
        check_deadline(deadline)
        if inertia == "pardiso":
            # the inertia from PARDISO's pivoted LDL^T of the KKT matrix itself
            z = _pardiso_solve(Hs, hdF, SF, Js, delta, S, nF, nW, N, bs)
            if z is None:
                continue
        else:
            # inertia test without an indefinite factorisation: the reduced Hessian of
            # H + delta I on {J_W d = 0} is positive definite iff H + delta I + gamma J_W'J_W is
            # for some gamma (Finsler); that is tested by a (stable) sparse Cholesky-type LDL^T
            Ms = None
            for gamma in (1.0, 1e4, 1e7):
                Mt = (Hs + sp.diags(hdF * SF ** 2 + delta * SF ** 2) + gamma * JTJ).tocsc()
                if is_positive_definite(Mt):
                    Ms = Mt
                    break
            if Ms is None:
                continue
            # the KKT system with M in place of H has the same d, and y = y' + gamma b_W; its
            # matrix [M J'; J -dc I] is quasi-definite, so QDLDL factorises it stably
            dc = 1e-10
            Kq = sp.bmat([[Ms, Js.T], [Js, sp.diags(-dc * np.ones(nW)) if nW else None]], format="csc")
            f = ldl_inertia(Kq)
            if f is None or f[1] != nF or f[2] != nW:
                continue
            fs = f[0]
            z = fs.solve(bs)
            ok_ref = False
            for _r in range(10):
                res = bs - Kq @ z
                res[nF:] -= dc * z[nF:]
                if np.abs(res).max(initial=0.0) <= 1e-15 * (1 + np.abs(bs).max(initial=0.0)):
                    ok_ref = True
                    break
                z = z + fs.solve(res)
            if gmres and not ok_ref and np.abs(res).max(initial=0.0) > 1e-10 * (1 + np.abs(bs).max(initial=0.0)):
                # ill-conditioned (a large gamma): iterative refinement stalls; GMRES preconditioned
                # by the same factorisation converges where the plain refinement does not
                z = _gmres_refine(Kq, dc, nF, fs, bs, z)
            z[nF:] += gamma * bs[nF:]
            z = z * S
            if not np.all(np.isfinite(z)):
                return "non-finite solution"
        resid = np.abs(K0 @ z + np.concatenate([delta * z[:nF], np.zeros(nW)]) - rhs).max(initial=0.0)
        sc = 1.0 + np.abs(rhs).max(initial=0.0)
        if _osqp_qp._DEBUG:
            print(f"       pdas nF={nF} nW={nW} nB={int(B.sum())} delta={delta:.1e} resid={resid:.1e}")
        if resid > 1e-8 * sc:
            active_set_step.reason = f"KKT residual {resid:.1e} (degenerate active set)"
            sol = "inconsistent"
            break
        if fixed_delta is None and delta_floor == 0:
            control.last = delta if delta > 0 else control.last
        sol = (z, delta)
        break
    if sol is None:
        return None
    if isinstance(sol, str):
        return sol
    z, delta = sol
    d = dB.copy()
    d[F] = z[:nF]
    y = np.zeros(m + n)
    if nW:
        y[W] = z[nF:]
    # bound multipliers from stationarity (H + delta + shift) d + q + J_W' y_W + y_B = 0
    st = Hcsr @ d + (delta + shift) * d + q
    if m > 0:
        st = st + Jm.T @ y[:m]
    yb = np.zeros(n)
    yb[B] = -st[B]
    y[m:] = yb
    return d, y, delta


def _pardiso_solve(Hs, hdF, SF, Js, delta, S, nF, nW, N, bs):
    """The scaled KKT system ``[H + delta I, J_W'; J_W, -dc I] z = bs`` by PARDISO: the unscaled
    solution when the matrix has the inertia ``(nF, nW, 0)`` and the solution is finite, else
    ``None``."""
    dc = 1e-9
    Kd = sp.bmat([[(Hs + sp.diags(hdF * SF ** 2 + delta * SF ** 2)).tocsc(), Js.T],
                  [Js, sp.diags(-dc * np.ones(nW)) if nW else None]], format="csc")
    C = Kd.tocoo()
    off = C.row != C.col
    dg = np.zeros(N)
    np.add.at(dg, C.row[~off], C.data[~off])
    f = pardiso_inertia(_sym_with_diagonal(C.row[off], C.col[off], C.data[off], dg, N))
    if f is None or f[1] != nF or f[2] != nW:
        return None
    z = f[0].solve(bs)
    Kx = (Kd + sp.diags(np.concatenate([np.zeros(nF), dc * np.ones(nW)]))) if nW else Kd
    for _ in range(10):
        r = bs - Kx @ z
        if np.abs(r).max(initial=0.0) <= 1e-15 * (1 + np.abs(bs).max(initial=0.0)):
            break
        z = z + f[0].solve(r)
    else:
        z = _gmres_refine(Kd, dc, nF, f[0], bs, z)
    z = z * S
    return z if np.all(np.isfinite(z)) else None


def active_set_step(H: sp.spmatrix, q: np.ndarray, A: sp.csc_matrix, l: np.ndarray, u: np.ndarray,
                    act_side: np.ndarray, m: int, control: InertiaControl, shift: float = 0.0,
                    max_rounds: int = 12, tol: float = 1e-9, fixed_delta: float | None = None,
                    delta_floor: float = 0.0, deadline: float | None = None, inertia: str = "finsler"):
    """A KKT point of ``min 1/2 d'(H + (delta + shift) I)d + q'd, l <= A d <= u``, ``A = [J; I]``
    (``m`` rows of ``J``, then the ``n`` bound rows), at which the reduced Hessian on the active
    set is positive definite, by a primal-dual active-set iteration from ``act_side``
    (+1 upper, -1 lower, 2 equality, 0 inactive).

    Each round solves the equality-constrained KKT system of the active set: the bounds in the
    active set fix their variables (eliminated), the active rows of ``J`` stay as constraints.
    ``delta`` is the smallest value of the inertia control for which the KKT matrix has the
    inertia ``(free variables, active rows, 0)`` (``delta = 0``, the exact Newton step, when the
    reduced Hessian is positive definite); ``delta_floor > 0`` starts the search there instead
    (a larger ``delta`` makes the QP closer to convex, which helps the active-set iteration
    converge).  Returns ``(d, y, act_side, delta)`` or ``None``; raises
    :class:`~solvers.sqp.osqp_qp.DeadlineReached` when ``deadline`` (a ``time.perf_counter()``
    value) passes.
    """
    n = H.shape[0]
    Hc, Hcsr, hd, Jm, Jcoo = _matrices(H, A, m)
    act_side = act_side.copy()
    n_changed = len(act_side)
    prev_side = last_cand = last_new = None
    for rnd in range(max_rounds):
        check_deadline(deadline)
        res = _working_set_solve(Hc, Hcsr, hd, Jm, Jcoo, q, l, u, act_side, m, n, control, shift,
                                 fixed_delta, delta_floor, deadline, inertia=inertia)
        if res is None:
            active_set_step.reason = "no inertia correction found"
            return None
        if isinstance(res, str):
            if res != "inconsistent":
                active_set_step.reason = res
                return None
            # the last changes made the active rows inconsistent (too many bounds added at a
            # degenerate point): go back and make only the more important half of them
            if prev_side is None or len(last_cand) <= 1:
                return None
            act_side = prev_side.copy()
            last_cand = last_cand[: len(last_cand) // 2]
            act_side[last_cand] = last_new[last_cand]
            n_changed = len(last_cand)
            continue
        d, y, delta = res
        Ad = A @ d
        sc = 1.0 + np.abs(q).max(initial=0.0) + np.abs(y).max(initial=0.0)
        inact = act_side == 0
        viol_up = inact & (Ad > u + tol * (1 + np.abs(u)))
        viol_lo = inact & (Ad < l - tol * (1 + np.abs(l)))
        wrong = ((act_side == 1) & (y < -tol * sc)) | ((act_side == -1) & (y > tol * sc))
        if _osqp_qp._DEBUG:
            print(f"       pdas viol={int(viol_up.sum() + viol_lo.sum())} wrong={int(wrong.sum())}")
        if not (viol_up.any() or viol_lo.any() or wrong.any()):
            y[(act_side == 1) & (y < 0)] = 0.0
            y[(act_side == -1) & (y > 0)] = 0.0
            return d, y, act_side, delta
        # primal-dual active-set update; after two full rounds it is damped (at most half as
        # many changes as in the previous round, largest violations and wrong-sign multipliers
        # first), which stops the block oscillations near degenerate (switching) points
        cand = np.flatnonzero(wrong | viol_up | viol_lo)
        score = np.zeros(len(l))
        score[viol_up] = (Ad - u)[viol_up] / (1 + np.abs(u[viol_up]))
        score[viol_lo] = (l - Ad)[viol_lo] / (1 + np.abs(l[viol_lo]))
        score[wrong] = np.abs(y[wrong]) / sc
        cand = cand[np.argsort(-score[cand])]
        if rnd >= 4 and len(cand) > 1:
            cand = cand[:max(1, min(len(cand), n_changed // 2))]
        n_changed = len(cand)
        new_side = act_side.copy()
        new_side[wrong] = 0
        new_side[viol_up] = 1
        new_side[viol_lo] = -1
        prev_side, last_cand, last_new = act_side.copy(), cand, new_side
        act_side[cand] = new_side[cand]
    active_set_step.reason = f"no active set after {max_rounds} rounds"
    return None


active_set_step.reason = ""


def primal_active_set_step(H: sp.spmatrix, q: np.ndarray, A: sp.csc_matrix, l: np.ndarray,
                           u: np.ndarray, act_side: np.ndarray, d0: np.ndarray, m: int,
                           control: InertiaControl, shift: float = 0.0, max_iter: int = 400,
                           tol: float = 1e-9, deadline: float | None = None, inertia: str = "finsler"):
    """A KKT point of the QP of :func:`active_set_step` by a *primal* active-set method.

    Starts at the feasible ``d0`` whose working set ``act_side`` is consistent (the exact
    solution of the convexified QP, :func:`refine`).  Each iteration solves the working-set
    KKT system (least inertia-correcting ``delta``) for ``d*``, moves from ``d`` towards it
    as far as the inactive rows allow (ratio test) and adds the first blocking row, or, at
    ``d*``, drops the working row whose multiplier has the most wrong sign.  A blocking row is
    linearly independent of the working set (the step lies in the working set's null space), so
    the working set stays consistent; that is what the primal-dual iteration of
    :func:`active_set_step` cannot guarantee at the degenerate vertices of bang-bang problems
    (controls entering linearly: the QP is an LP in them).  Returns ``(d, y, act_side, delta)``
    or ``None`` (``primal_active_set_step.reason`` says why).
    """
    n = H.shape[0]
    Hc, Hcsr, hd, Jm, Jcoo = _matrices(H, A, m)
    act = act_side.copy()
    d = d0.copy()
    Ad = A @ d
    fin_u, fin_l = u < INF, l > -INF
    for it in range(max_iter):
        check_deadline(deadline)
        res = _working_set_solve(Hc, Hcsr, hd, Jm, Jcoo, q, l, u, act, m, n, control, shift,
                                 None, 0.0, deadline, gmres=True, inertia=inertia)
        if res is None or isinstance(res, str):
            primal_active_set_step.reason = f"working set {it}: {res or 'no inertia correction'}"
            return None
        d_star, y, delta = res
        p = d_star - d
        Ap = A @ p
        inact = act == 0
        scale_p = 1e-12 * (1.0 + np.abs(Ap).max(initial=0.0))
        up = inact & fin_u & (Ap > scale_p)
        lo = inact & fin_l & (Ap < -scale_p)
        ratios = np.full(len(l), np.inf)
        ratios[up] = (u[up] - Ad[up]) / Ap[up]
        ratios[lo] = (l[lo] - Ad[lo]) / Ap[lo]
        i = int(np.argmin(ratios)) if ratios.size else -1
        alpha = float(ratios[i]) if i >= 0 else np.inf
        if alpha < 1.0:
            alpha = max(alpha, 0.0)
            d = d + alpha * p
            Ad = A @ d
            act[i] = 1 if up[i] else -1
            continue
        d, Ad = d_star, A @ d_star
        sc = 1.0 + np.abs(q).max(initial=0.0) + np.abs(y).max(initial=0.0)
        wrong = np.zeros(len(l))
        wu, wl = (act == 1) & (y < -tol * sc), (act == -1) & (y > tol * sc)
        wrong[wu] = -y[wu]
        wrong[wl] = y[wl]
        if not wrong.any():
            y[(act == 1) & (y < 0)] = 0.0
            y[(act == -1) & (y > 0)] = 0.0
            primal_active_set_step.iterations = it + 1
            return d, y, act, delta
        act[int(np.argmax(wrong))] = 0
    primal_active_set_step.reason = f"no solution after {max_iter} iterations"
    return None


primal_active_set_step.reason = ""
primal_active_set_step.iterations = 0


def initial_active_set(l: np.ndarray, u: np.ndarray, y: np.ndarray | None = None, rel: float = 1e-7):
    """Active set of ``l <= A d <= u``: equalities (``l == u``), and where ``y`` is given, the
    rows whose multiplier is clearly nonzero (side by its sign)."""
    act = np.zeros(len(l), int)
    if y is not None:
        sc = max(1.0, np.abs(y).max(initial=0.0))
        act[(y > rel * sc) & (u < INF)] = 1
        act[(y < -rel * sc) & (l > -INF)] = -1
    act[l == u] = 2
    return act
