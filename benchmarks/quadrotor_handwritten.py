"""Hand-written CasADi reference solver for the minimum-time quadrotor problem.

Purpose
-------
This script is an *independent* reference implementation: it deliberately
imports nothing from the ocpkit project (``ocp``, ``transcriptions``, ...).
Its final time is what the framework's Gauss pseudospectral transcription of
the same problem is checked against (1e-4 relative), and its wall time is the
baseline the framework's overhead is measured against.  It uses only numpy
(LG nodes via numpy.polynomial.legendre) and casadi.

Problem (seed paper "GPM UAV with terminal constraints", Sec. 2 and 4)
-------------------------------------------------------------------------
States (12):   x, y, z, vx, vy, vz, phi, theta, psi, p, q, r
Controls (4):  w1..w4 = squared rotor speeds, 0 <= w_i <= omega_max**2
               (the paper gives no rotor bound; hover is at ~664 rad/s, the
               default omega_max = 750 rad/s is our choice).

    U1 = k1 (w1 + w2 + w3 + w4)      U2 = k1 (w4 - w2)
    U3 = k1 (w3 - w1)                U4 = k2 (w1 - w2 + w3 - w4)

    xdot = vx, ydot = vy, zdot = vz
    vxdot = U1 (cos phi sin theta cos psi + sin phi sin psi) / M
    vydot = U1 (cos phi sin theta sin psi - sin phi cos psi) / M
    vzdot = (U1 cos phi cos theta - M g) / M
    phidot = p, thetadot = q, psidot = r
    pdot = (l U2 + q r (Iy - Iz)) / Ix
    qdot = (l U3 + p r (Iz - Ix)) / Iy
    rdot = (U4 + p q (Ix - Iy)) / Iz

Bounds: |x|,|y|,|z| <= 120, |vx|,|vy|,|vz| <= 10, |phi|,|theta|,|psi| <= pi/2,
|p|,|q|,|r| <= 1.7.  Initial state 0; final position = target (default
(2, 100, 100)), final velocity 0, final attitude/rates free.  Minimise tf.

Transcription: standard Gauss pseudospectral method (Benson 2006, Garg 2010)
---------------------------------------------------------------------------
Single interval, N Legendre-Gauss points tau_1..tau_N in (-1, 1).  State
variables at tau_0 = -1 and at the N LG points, plus the final state X_f;
controls at the N LG points.  With D the N x (N+1) differentiation matrix of
the Lagrange basis on {-1, tau_1..tau_N} evaluated at the LG points:

    sum_j D[k, j] X_j = (tf - t0)/2 f(X_k, U_k),         k = 1..N
    X_f = X_0 + (tf - t0)/2 sum_k w_k f(X_k, U_k)

Scaling: the NLP is posed in scaled variables (state / its bound magnitude,
control / omega_max**2, tf / tf_guess); every defect row is divided by the
scale of its state.  The dynamics are one SX casadi.Function evaluated at all
nodes with ``Function.map(N)``; IPOPT (MUMPS, exact Hessian) solves the NLP.

Derivatives: the constraint Jacobian handed to nlpsol (option ``jac_g``) is
exact and assembled from structure: the linear block D (x) I_12 is a
constant, and only the node-local terms (tf-t0)/2 f_k and the 12 quadrature
rows are differentiated by CasADi AD.  It matches CasADi's whole-g Jacobian
to ~1e-14, but the whole-g Jacobian needs hundreds of sweeps over the
expression graph (dense D couples all nodes and tf couples all rows), so
building nlpsol without this took ~0.9 s at N = 30 and ~5.8 s at N = 60.
The Hessian of the Lagrangian is CasADi's default (exact, SX).

Known behaviour: the optimum contains a long cruise arc with |vy| = |vz| = 10
(speed bounds active) on which controls and attitude are not unique.  The
problem is therefore degenerate: IPOPT regularises the Hessian in most
iterations, and at N >= 40 the iteration count depends on rounding (BLAS
threads, MUMPS ordering) and ranges from about 50 to 500.  Nearby local
solutions give final times a few 1e-5 apart (relative).

Usage
-----
    python benchmarks/quadrotor_handwritten.py --nodes 20 30 40 60 --repeat 3
    python benchmarks/quadrotor_handwritten.py --nodes 30 --omega-max 700 800
    python benchmarks/quadrotor_handwritten.py --nodes 30 --unscaled
"""

from __future__ import annotations

import argparse
import time

import casadi as ca
import numpy as np

# --- model parameters (paper Table 1) -------------------------------------
M = 0.99
L_ARM = 0.23
G = 9.8
IX, IY, IZ = 0.01, 0.011, 0.0206
K1 = 5.5e-6
K2 = 3.65e-7

N_X = 12
N_U = 4
T0 = 0.0
TF_GUESS = 15.0
TF_BOUNDS = (0.1, 100.0)

# |velocity|, |attitude|, |angular rate| bounds (paper Table 2)
V_MAX = 10.0
ANG_MAX = np.pi / 2
RATE_MAX = 1.7


# --- Gauss pseudospectral ingredients -------------------------------------
def lg_nodes_weights(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Legendre-Gauss points (in (-1, 1)) and quadrature weights."""
    return np.polynomial.legendre.leggauss(n)


def lagrange_diff_matrix(s: np.ndarray) -> np.ndarray:
    """Differentiation matrix of the Lagrange basis on support points ``s``.

    Returns the (len(s) x len(s)) matrix with entry [i, j] = L_j'(s_i),
    computed with barycentric weights; the diagonal uses the
    negative-sum trick (rows of a differentiation matrix sum to zero).
    """
    diff = s[:, None] - s[None, :]
    np.fill_diagonal(diff, 1.0)
    bary = 1.0 / np.prod(diff, axis=1)  # barycentric weights w_j
    dmat = (bary[None, :] / bary[:, None]) / diff
    np.fill_diagonal(dmat, 0.0)
    np.fill_diagonal(dmat, -dmat.sum(axis=1))
    return dmat


def gauss_collocation_matrices(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """LG points, weights and the N x (N+1) Gauss differentiation matrix.

    The matrix differentiates the interpolant through {-1, tau_1..tau_N}
    and evaluates the derivative at the N LG points (support point -1
    excluded from the rows).
    """
    tau, w = lg_nodes_weights(n)
    support = np.concatenate(([-1.0], tau))
    d_full = lagrange_diff_matrix(support)
    return tau, w, d_full[1:, :]


# --- dynamics ---------------------------------------------------------------
def quadrotor_dynamics() -> ca.Function:
    """Paper Eq. (2)-(3) as an SX Function f(x[12], w[4]) -> xdot[12]."""
    x = ca.SX.sym("x", N_X)
    w = ca.SX.sym("w", N_U)
    _, _, _, vx, vy, vz, phi, theta, psi, p, q, r = ca.vertsplit(x)
    w1, w2, w3, w4 = ca.vertsplit(w)

    u1 = K1 * (w1 + w2 + w3 + w4)
    u2 = K1 * (w4 - w2)
    u3 = K1 * (w3 - w1)
    u4 = K2 * (w1 - w2 + w3 - w4)

    cphi, sphi = ca.cos(phi), ca.sin(phi)
    cth, sth = ca.cos(theta), ca.sin(theta)
    cpsi, spsi = ca.cos(psi), ca.sin(psi)

    xdot = ca.vertcat(
        vx,
        vy,
        vz,
        u1 * (cphi * sth * cpsi + sphi * spsi) / M,
        u1 * (cphi * sth * spsi - sphi * cpsi) / M,
        (u1 * cphi * cth - M * G) / M,
        p,
        q,
        r,
        (L_ARM * u2 + q * r * (IY - IZ)) / IX,
        (L_ARM * u3 + p * r * (IZ - IX)) / IY,
        (u4 + p * q * (IX - IY)) / IZ,
    )
    return ca.Function("f", [x, w], [xdot], ["x", "w"], ["xdot"])


# --- NLP ------------------------------------------------------------------
def solve_handwritten(
    n_nodes: int = 30,
    target=(2.0, 100.0, 100.0),
    omega_max: float = 750.0,
    position_bound: float = 120.0,
    ipopt_options: dict | None = None,
    scaled: bool = True,
    structured_jacobian: bool = True,
) -> dict:
    """Build and solve the LG transcription of the minimum-time quadrotor.

    Parameters
    ----------
    n_nodes : number N of Legendre-Gauss collocation points.
    target : final position (x, y, z).
    omega_max : rotor speed bound [rad/s]; controls are 0 <= w_i <= omega_max**2.
    position_bound : |x|, |y|, |z| bound [m].
    ipopt_options : extra IPOPT options (override the defaults).
    scaled : pose the NLP in scaled variables (default).  ``False`` gives
        the raw transcription, kept only to measure the effect of scaling.
    structured_jacobian : pass nlpsol an exact constraint Jacobian assembled
        from the constant D block plus AD of the node-local terms (default).
        ``False`` lets CasADi differentiate g as a whole: the same NLP and a
        Jacobian equal up to rounding (~1e-14), but a much slower nlpsol
        construction at large N (about 5 s at N = 60).

    Returns
    -------
    dict with final_time, status, success, iterations, wall_time_s (NLP
    construction + solve), solve_time_s (nlpsol call only), n_variables,
    n_constraints, x_final (12 final states X_f, unscaled) and
    terminal_position_error (norm of the dynamics-implied final position
    X_0 + (tf-t0)/2 sum w_k f_k minus the target, in m; evaluated after the
    timed region).
    """
    t_start = time.perf_counter()
    n = int(n_nodes)
    target = np.asarray(target, dtype=float)
    w_max = float(omega_max) ** 2
    w_hover = M * G / (4.0 * K1)

    # Bound magnitudes, which double as scale factors.
    x_bound = np.array(
        [position_bound] * 3 + [V_MAX] * 3 + [ANG_MAX] * 3 + [RATE_MAX] * 3
    )
    if scaled:
        s_x, s_u, s_t = x_bound, w_max, TF_GUESS
    else:
        s_x, s_u, s_t = np.ones(N_X), 1.0, 1.0

    tau, quad_w, dmat = gauss_collocation_matrices(n)

    # Decision variables (scaled): X at tau_0..tau_N, U at tau_1..tau_N, X_f, tf.
    xs = ca.SX.sym("X", N_X, n + 1)
    us = ca.SX.sym("U", N_U, n)
    xfs = ca.SX.sym("Xf", N_X)
    tfs = ca.SX.sym("tf")
    z = ca.vertcat(ca.vec(xs), ca.vec(us), xfs, tfs)

    s_x_dm = ca.DM(s_x)
    tf = s_t * tfs
    half_dt = (tf - T0) / 2.0

    # Dynamics at all LG points at once, divided row-wise by the state scale.
    f_all = quadrotor_dynamics().map(n)
    x_lg = xs[:, 1:] * ca.repmat(s_x_dm, 1, n)  # unscaled states at LG points
    f_scaled = f_all(x_lg, us * s_u) / ca.repmat(s_x_dm, 1, n)  # 12 x N

    # Collocation defects (already divided by the state scale):
    #   (D X)/s - (tf - t0)/2 f/s, with X = s * Xs.
    h_f = half_dt * f_scaled  # 12 x N
    defects = ca.mtimes(xs, ca.DM(dmat.T)) - h_f
    # Quadrature (final-state) constraint, scaled the same way.
    quad = xfs - xs[:, 0] - ca.mtimes(h_f, ca.DM(quad_w))
    g = ca.vertcat(ca.vec(defects), quad)

    solver_opts = {"print_time": False}
    if structured_jacobian:
        # Exact constraint Jacobian assembled from its structure.  CasADi's
        # generic SX Jacobian of g needs ~40% of 12(N+1) forward sweeps over
        # the whole expression graph (the dense D couples all nodes, tf
        # couples all rows), which costs seconds at N = 60.  Here the linear
        # part D (x) I_12 is a constant matrix and only the node-local
        # nonlinear part h*f (a few forward sweeps) and the 12 quadrature
        # rows (12 reverse sweeps) are differentiated by AD.
        # d vec(X D^T) / d vec(X) = D (x) I_12 (column-major vec); zero
        # columns for U, X_f and tf.
        d_lin = ca.horzcat(
            ca.kron(ca.DM(dmat), ca.DM.eye(N_X)),
            ca.DM(N_X * n, N_U * n + N_X + 1),
        )
        jac = ca.vertcat(
            d_lin - ca.jacobian(ca.vec(h_f), z),
            ca.jacobian(quad, z),
        )
        p_empty = ca.SX.sym("p", 0)
        solver_opts["jac_g"] = ca.Function(
            "nlp_jac_g", [z, p_empty], [g, jac], ["x", "p"], ["g", "jac_g_x"]
        )

    # Bounds (scaled).
    lb_x = np.tile((-x_bound / s_x)[:, None], (1, n + 1))
    ub_x = np.tile((x_bound / s_x)[:, None], (1, n + 1))
    lb_x[:, 0] = ub_x[:, 0] = 0.0  # initial state fixed at 0
    lb_xf, ub_xf = -x_bound / s_x, x_bound / s_x
    fixed_f = np.r_[target, np.zeros(3)] / s_x[:6]  # position + velocity
    lb_xf[:6] = ub_xf[:6] = fixed_f
    lbz = np.concatenate(
        [lb_x.ravel(order="F"), np.zeros(N_U * n), lb_xf, [TF_BOUNDS[0] / s_t]]
    )
    ubz = np.concatenate(
        [ub_x.ravel(order="F"), np.full(N_U * n, w_max / s_u), ub_xf,
         [TF_BOUNDS[1] / s_t]]
    )

    # Initial guess: straight line in position over TF_GUESS, constant
    # average velocity, zero attitude and rates, hover controls.
    t_nodes = np.concatenate(([-1.0], tau))
    frac = (t_nodes + 1.0) / 2.0
    x0_guess = np.zeros((N_X, n + 1))
    x0_guess[0:3, :] = target[:, None] * frac[None, :]
    x0_guess[3:6, :] = (target / TF_GUESS)[:, None]
    xf_guess = np.r_[target, np.zeros(9)]  # X_f: at target, at rest
    u_guess = np.full((N_U, n), w_hover)
    z0 = np.concatenate(
        [
            (x0_guess / s_x[:, None]).ravel(order="F"),
            (u_guess / s_u).ravel(order="F"),
            xf_guess / s_x,
            [TF_GUESS / s_t],
        ]
    )
    z0 = np.clip(z0, lbz, ubz)

    opts = {
        "tol": 1e-8,
        "print_level": 0,
        "hessian_approximation": "exact",
        "linear_solver": "mumps",
        "sb": "yes",  # no IPOPT banner
    }
    if ipopt_options:
        opts.update(ipopt_options)
    solver = ca.nlpsol(
        "quadrotor_lg",
        "ipopt",
        {"x": z, "f": tfs, "g": g},
        {"ipopt": opts, **solver_opts},
    )

    t_solve = time.perf_counter()
    sol = solver(x0=z0, lbx=lbz, ubx=ubz, lbg=0.0, ubg=0.0)
    t_end = time.perf_counter()

    stats = solver.stats()
    z_opt = np.asarray(sol["x"]).ravel()
    n_state_vars = N_X * (n + 1)
    xf_opt = z_opt[n_state_vars + N_U * n : n_state_vars + N_U * n + N_X] * s_x
    # X_f's position is pinned by its bounds, so measure the terminal error on
    # the final state implied by the dynamics: X_0 + (tf-t0)/2 sum_k w_k f_k.
    x_end = (xs[:, 0] + ca.mtimes(h_f, ca.DM(quad_w))) * s_x_dm
    x_end_quad = ca.Function("x_end", [z], [x_end])
    pos_err = np.asarray(x_end_quad(z_opt)).ravel()[:3] - target
    return {
        "final_time": float(z_opt[-1] * s_t),
        "status": stats["return_status"],
        "success": bool(stats["success"]),
        "iterations": int(stats["iter_count"]),
        "wall_time_s": t_end - t_start,
        "solve_time_s": t_end - t_solve,
        "n_variables": int(z.numel()),
        "n_constraints": int(g.numel()),
        "x_final": xf_opt,
        "terminal_position_error": float(np.linalg.norm(pos_err)),
    }


# --- command line -----------------------------------------------------------
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--nodes", type=int, nargs="+", default=[20, 30, 40, 60],
                        help="numbers of LG points to solve with")
    parser.add_argument("--repeat", type=int, default=1,
                        help="solves per case; the minimum wall time is shown")
    parser.add_argument("--omega-max", type=float, nargs="+", default=[750.0],
                        help="rotor speed bound(s) [rad/s]")
    parser.add_argument("--target", type=float, nargs=3, default=[2.0, 100.0, 100.0])
    parser.add_argument("--unscaled", action="store_true",
                        help="solve the unscaled NLP (to measure scaling)")
    parser.add_argument("--auto-jacobian", action="store_true",
                        help="let CasADi build the constraint Jacobian of g as "
                             "a whole (slow construction; for checking)")
    args = parser.parse_args()

    header = (f"{'N':>4} {'omega_max':>9} {'tf [s]':>12} {'status':>26} "
              f"{'iter':>5} {'wall [s]':>9} {'solve [s]':>9} "
              f"{'nvar':>5} {'ncon':>5} {'|pos err|':>9}")
    print(header)
    print("-" * len(header))
    for om in args.omega_max:
        for n in args.nodes:
            runs = [solve_handwritten(n, target=args.target, omega_max=om,
                                      scaled=not args.unscaled,
                                      structured_jacobian=not args.auto_jacobian)
                    for _ in range(max(1, args.repeat))]
            res = min(runs, key=lambda r: r["wall_time_s"])
            pos_err = res["terminal_position_error"]
            print(f"{n:>4} {om:>9.1f} {res['final_time']:>12.8f} "
                  f"{res['status']:>26} {res['iterations']:>5} "
                  f"{res['wall_time_s']:>9.4f} {res['solve_time_s']:>9.4f} "
                  f"{res['n_variables']:>5} {res['n_constraints']:>5} "
                  f"{pos_err:>9.2e}", flush=True)


if __name__ == "__main__":
    main()
