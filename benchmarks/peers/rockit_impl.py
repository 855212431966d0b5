"""The three comparison problems in rockit's API (rockit-meco).

Written as rockit's documentation and examples do: ``Ocp(T=FreeTime(guess))``,
``ocp.state()/ocp.control()``, ``set_der``, ``subject_to`` with ``at_t0/at_tf``,
``add_objective(ocp.T)``, IPOPT with ``expand=True``, and
``MultipleShooting(N=..., intg='rk')`` (piecewise-constant controls, one RK4
step per interval).  The quadrotor's squared rotor speeds are scaled with
rockit's ``scale=`` argument (they reach 5.6e5).
"""

from __future__ import annotations

import time

import casadi as ca
from rockit import FreeTime, MultipleShooting, Ocp

from common import BRACH, DI, QUADROTOR

NAME = "rockit"
LADDERS = {
    "brachistochrone": [(n,) for n in (10, 20, 40, 80, 160)],
    "quadrotor": [(n,) for n in (20, 30, 40, 60, 80)],
    "double-integrator": [(n,) for n in (10, 20, 40, 80)],
}


def version() -> str:
    from importlib.metadata import version as v

    return v("rockit-meco")


def _opts(tol: float) -> dict:
    return {"expand": True, "print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
            "ipopt.tol": tol}


def _brach(ocp):
    x, y, v = ocp.state(), ocp.state(), ocp.state()
    th = ocp.control()
    g = BRACH["g"]
    ocp.set_der(x, v * ca.sin(th))
    ocp.set_der(y, -v * ca.cos(th))
    ocp.set_der(v, g * ca.cos(th))
    ocp.subject_to(ocp.at_t0(x) == BRACH["x0"])
    ocp.subject_to(ocp.at_t0(y) == BRACH["y0"])
    ocp.subject_to(ocp.at_t0(v) == 0)
    ocp.subject_to(ocp.at_tf(x) == BRACH["xf"])
    ocp.subject_to(ocp.at_tf(y) == BRACH["yf"])
    ocp.subject_to(0.01 <= (th <= ca.pi))
    ocp.set_initial(th, 1.0)
    ocp.set_initial(x, ocp.t / 2 * 10)
    ocp.set_initial(y, 10 - ocp.t / 2 * 5)
    ocp.set_initial(v, ocp.t / 2 * 9.9)


def _di(ocp):
    x, v = ocp.state(), ocp.state()
    u = ocp.control()
    ocp.set_der(x, v)
    ocp.set_der(v, u)
    ocp.subject_to(-1 <= (u <= 1))
    ocp.subject_to(ocp.at_t0(x) == 0)
    ocp.subject_to(ocp.at_t0(v) == 0)
    ocp.subject_to(ocp.at_tf(x) == DI["xf"])
    ocp.subject_to(ocp.at_tf(v) == 0)


def _quad(ocp):
    P = QUADROTOR
    pb, vb, ab, rb = P["pos"], P["vel"], P["ang"], P["rate"]
    wmax = P["omega_max"] ** 2
    hover = P["M"] * P["g"] / (4 * P["k1"])
    pos = ocp.state(3, scale=pb)
    vel = ocp.state(3, scale=vb)
    att = ocp.state(3, scale=ab)
    rate = ocp.state(3, scale=rb)
    w = ocp.control(4, scale=wmax)
    M, l, g, Ix, Iy, Iz, k1, k2 = (P[k] for k in ("M", "l", "g", "Ix", "Iy", "Iz", "k1", "k2"))
    U1 = k1 * (w[0] + w[1] + w[2] + w[3])
    U2 = k1 * (w[3] - w[1])
    U3 = k1 * (w[2] - w[0])
    U4 = k2 * (w[0] - w[1] + w[2] - w[3])
    phi, th, psi = att[0], att[1], att[2]
    p, q, r = rate[0], rate[1], rate[2]
    ocp.set_der(pos, vel)
    ocp.set_der(vel, ca.vertcat(
        U1 * (ca.cos(phi) * ca.sin(th) * ca.cos(psi) + ca.sin(phi) * ca.sin(psi)) / M,
        U1 * (ca.cos(phi) * ca.sin(th) * ca.sin(psi) - ca.sin(phi) * ca.cos(psi)) / M,
        (U1 * ca.cos(phi) * ca.cos(th) - M * g) / M))
    ocp.set_der(att, rate)
    ocp.set_der(rate, ca.vertcat((l * U2 + q * r * (Iy - Iz)) / Ix, (l * U3 + p * r * (Iz - Ix)) / Iy,
                                 (U4 + p * q * (Ix - Iy)) / Iz))
    ocp.subject_to(-pb <= (pos <= pb))
    ocp.subject_to(-vb <= (vel <= vb))
    ocp.subject_to(-ab <= (att <= ab))
    ocp.subject_to(-rb <= (rate <= rb))
    ocp.subject_to(0 <= (w <= wmax))
    ocp.subject_to(ocp.at_t0(ca.vertcat(pos, vel, att, rate)) == 0)
    ocp.subject_to(ocp.at_tf(pos) == ca.DM(P["target"]))
    ocp.subject_to(ocp.at_tf(vel) == 0)
    T = 1.5 * ca.norm_2(ca.DM(P["target"])) / vb
    ocp.set_initial(pos, ca.DM(P["target"]) * ocp.t / T)
    ocp.set_initial(w, hover * ca.DM.ones(4))
    return float(T)


def solve(problem: str, mesh: tuple[int], tol: float = 1e-8) -> dict:
    (N,) = mesh
    t0 = time.perf_counter()
    guess = {"brachistochrone": 2.0, "double-integrator": 3.0, "quadrotor": 21.2}[problem]
    ocp = Ocp(T=FreeTime(guess))
    {"brachistochrone": _brach, "double-integrator": _di, "quadrotor": _quad}[problem](ocp)
    ocp.add_objective(ocp.T)
    ocp.solver("ipopt", _opts(tol))
    ocp.method(MultipleShooting(N=N, intg="rk"))
    status = "optimal"
    try:
        sol = ocp.solve()
        stats = sol.stats
        tf = float(sol.value(ocp.T))
    except RuntimeError as exc:
        sol = ocp.non_converged_solution
        stats = sol.stats
        tf = float(sol.value(ocp.T))
        status = f"failed: {stats.get('return_status', exc)}"
    wall = time.perf_counter() - t0
    opti = ocp._method.opti
    return {"tf": tf, "wall_time_s": wall, "iterations": int(stats.get("iter_count", 0)),
            "n_variables": int(opti.nx), "n_constraints": int(opti.ng),
            "method": f"MultipleShooting N={N} (rk), IPOPT expand", "status": status}
