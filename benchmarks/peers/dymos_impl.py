"""The comparison problems in Dymos' API (OpenMDAO).

Written as Dymos' documentation does: an ODE as a vectorised
``om.ExplicitComponent`` (``num_nodes`` option), ``dm.Trajectory`` /
``dm.Phase`` with ``dm.Radau(num_segments=K, order=n)``, ``set_time_options``,
``add_state(..., fix_initial/fix_final, rate_source=...)``, ``add_control``,
``add_boundary_constraint``, ``add_objective``; phases joined by
``traj.link_phases``.  Dymos' own ODEs where it ships the problem: the
brachistochrone (``BrachistochroneODE``), Goddard (``RocketODE``, the 6b data),
the moon lander (``MoonLandingProblemODE``; Dymos maximises m(tf), the same
optimum as min int T dt = E (1 - m(tf)), which is the value compared) and the
finite-burn orbit raise (``FiniteBurnODE`` and the trajectory of its
``finite_burn_orbit_raise_problem.make_traj``, written out here with the
segment count as a parameter).  The hypersensitive (Dymos' example is the
linear x' = -x + u variant), orbit-raising, double-integrator, quadrotor and
MISER3 ODEs are written here, with analytic partials where short, otherwise
complex step with partial coloring (``declare_coloring(method='cs')``).  States
and controls of large magnitude are scaled with ``ref``.  Every problem starts
from the shared guess (``common.guess``, ``set_state_val(..., time_vals=...)``).

Driver: Dymos recommends IPOPT or SNOPT through pyOptSparse, but pyOptSparse
is not installable from the package index here (``pip install pyoptsparse``:
"No matching distribution found"), so OpenMDAO's ``ScipyOptimizeDriver``
(SLSQP) with ``declare_coloring()`` is used, as in Dymos' own quick-start.
Families: ``"h"`` (K segments x order 3), ``"p"`` (1 segment x order n, the
smooth problems) and ``"h-gl"`` (Gauss-Lobatto K segments x order 3; for the
orbit raise, whose example uses Gauss-Lobatto, ``"h"`` is Gauss-Lobatto and
``"h-radau"`` the alternative); Dymos' grid refinement is not used (each refinement pass
re-runs SLSQP from scratch, which the dense driver cannot afford here).
"""

from __future__ import annotations

import math
import os
import tempfile
import time

import dymos as dm
import numpy as np
import openmdao.api as om
from dymos.examples.brachistochrone.brachistochrone_ode import BrachistochroneODE
from dymos.examples.finite_burn_orbit_raise.finite_burn_eom import FiniteBurnODE
from dymos.examples.goddard_rocket_problem import RocketODE
from dymos.examples.moon_landing import MoonLandingProblemODE

from common import BRACH, FBOR, HYPER, MISER3, MOON, ORBIT, QUADROTOR, graded_mesh, guess

NAME = "dymos"
H_SEGMENTS = (4, 5, 6, 8, 12, 16, 24, 32, 48, 64, 96)   # 5: the finite-burn example's own mesh
P_ORDERS = (3, 5, 7, 9, 11, 15, 19, 23, 29, 35)
GRADINGS = ((2.0, 2.4), (1.0, 2.0), (0.5, 1.8), (0.25, 1.6), (0.15, 1.45), (0.1, 1.35), (0.07, 1.25),
            (0.05, 1.18))
NONSMOOTH = ("double-integrator", "moon-lander", "goddard", "quadrotor")   # no one-segment p family


def _ladders(problem: str) -> dict:
    """Families of rungs; the last item is the scheme (None: Radau; the orbit raise: its example's
    Gauss-Lobatto) and the alternative family uses the other one."""
    alt = "radau" if problem == "finite-burn-orbit-raise" else "gl"
    if problem == "hypersensitive":
        return {"p": [("graded", n, 0.25, 1.6, None) for n in (3, 4, 5, 6, 8, 10, 12)],
                "h": [("graded", 3, f, q, None) for f, q in GRADINGS],
                "h-gl": [("graded", 3, f, q, "gl") for f, q in GRADINGS]}
    fams = {} if problem in NONSMOOTH else {"p": [("h", 1, n, None) for n in P_ORDERS]}
    fams["h"] = [("h", k, 3, None) for k in H_SEGMENTS]
    fams[f"h-{alt}"] = [("h", k, 3, alt) for k in H_SEGMENTS]
    return fams


LADDERS = {prob: _ladders(prob) for prob in ("brachistochrone", "quadrotor", "double-integrator",
                                             "hypersensitive", "orbit-raising", "goddard", "moon-lander",
                                             "finite-burn-orbit-raise", "miser3")}


def version() -> str:
    return dm.__version__


# ------------------------------------------------------------------ ODEs written here
class DoubleIntegratorODE(om.ExplicitComponent):
    def initialize(self):
        self.options.declare("num_nodes", types=int)

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("v", np.zeros(nn))
        self.add_input("u", np.zeros(nn))
        self.add_output("xdot", np.zeros(nn))
        self.add_output("vdot", np.zeros(nn))
        ar = np.arange(nn)
        self.declare_partials("xdot", "v", rows=ar, cols=ar, val=1.0)
        self.declare_partials("vdot", "u", rows=ar, cols=ar, val=1.0)

    def compute(self, inputs, outputs):
        outputs["xdot"] = inputs["v"]
        outputs["vdot"] = inputs["u"]


class HypersensitiveODE(om.ExplicitComponent):
    """x' = -x^3 + u, L = (x^2 + u^2) / 2 (Dymos' own example is the linear x' = -x + u)."""

    def initialize(self):
        self.options.declare("num_nodes", types=int)

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("x", np.zeros(nn))
        self.add_input("u", np.zeros(nn))
        self.add_output("x_dot", np.zeros(nn))
        self.add_output("L", np.zeros(nn))
        ar = np.arange(nn)
        self.declare_partials("x_dot", ["x", "u"], rows=ar, cols=ar)
        self.declare_partials("L", ["x", "u"], rows=ar, cols=ar)

    def compute(self, i, o):
        o["x_dot"] = -i["x"] ** 3 + i["u"]
        o["L"] = 0.5 * (i["x"] ** 2 + i["u"] ** 2)

    def compute_partials(self, i, J):
        J["x_dot", "x"] = -3 * i["x"] ** 2
        J["x_dot", "u"] = 1.0
        J["L", "x"] = i["x"]
        J["L", "u"] = i["u"]


class OrbitRaisingODE(om.ExplicitComponent):
    """Bryson & Ho orbit raising, a = T / (1 - mdot t), plus vt_err = v_t - sqrt(1/r) for the final orbit."""

    def initialize(self):
        self.options.declare("num_nodes", types=int)

    def setup(self):
        nn = self.options["num_nodes"]
        for n in ("t", "r", "v_r", "v_t", "phi"):
            self.add_input(n, np.ones(nn))
        for n in ("r_dot", "theta_dot", "v_r_dot", "v_t_dot", "vt_err"):
            self.add_output(n, np.zeros(nn))
        self.declare_coloring(wrt="*", method="cs")

    def compute(self, i, o):
        r, vr, vt, phi = i["r"], i["v_r"], i["v_t"], i["phi"]
        a = ORBIT["T"] / (1.0 - ORBIT["mdot"] * i["t"])
        o["r_dot"] = vr
        o["theta_dot"] = vt / r
        o["v_r_dot"] = vt ** 2 / r - 1.0 / r ** 2 + a * np.sin(phi)
        o["v_t_dot"] = -vr * vt / r + a * np.cos(phi)
        o["vt_err"] = vt - np.sqrt(1.0 / r)


class MiserODE(om.ExplicitComponent):
    """x' = u, J' = x^2 + u^2."""

    def initialize(self):
        self.options.declare("num_nodes", types=int)

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("x", np.zeros(nn))
        self.add_input("u", np.zeros(nn))
        self.add_output("x_dot", np.zeros(nn))
        self.add_output("J_dot", np.zeros(nn))
        ar = np.arange(nn)
        self.declare_partials("x_dot", "u", rows=ar, cols=ar, val=1.0)
        self.declare_partials("J_dot", ["x", "u"], rows=ar, cols=ar)

    def compute(self, i, o):
        o["x_dot"] = i["u"]
        o["J_dot"] = i["x"] ** 2 + i["u"] ** 2

    def compute_partials(self, i, J):
        J["J_dot", "x"] = 2 * i["x"]
        J["J_dot", "u"] = 2 * i["u"]


class QuadrotorODE(om.ExplicitComponent):
    def initialize(self):
        self.options.declare("num_nodes", types=int)

    def setup(self):
        nn = self.options["num_nodes"]
        for n in ("vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r", "w1", "w2", "w3", "w4"):
            self.add_input(n, np.zeros(nn))
        for n in ("xdot", "ydot", "zdot", "vxdot", "vydot", "vzdot", "phidot", "thetadot", "psidot",
                  "pdot", "qdot", "rdot"):
            self.add_output(n, np.zeros(nn))
        self.declare_coloring(wrt="*", method="cs")

    def compute(self, i, o):
        P = QUADROTOR
        M, l, g, Ix, Iy, Iz, k1, k2 = (P[k] for k in ("M", "l", "g", "Ix", "Iy", "Iz", "k1", "k2"))
        w1, w2, w3, w4 = i["w1"], i["w2"], i["w3"], i["w4"]
        U1 = k1 * (w1 + w2 + w3 + w4)
        U2 = k1 * (w4 - w2)
        U3 = k1 * (w3 - w1)
        U4 = k2 * (w1 - w2 + w3 - w4)
        phi, th, psi, p, q, r = i["phi"], i["theta"], i["psi"], i["p"], i["q"], i["r"]
        o["xdot"], o["ydot"], o["zdot"] = i["vx"], i["vy"], i["vz"]
        o["vxdot"] = U1 * (np.cos(phi) * np.sin(th) * np.cos(psi) + np.sin(phi) * np.sin(psi)) / M
        o["vydot"] = U1 * (np.cos(phi) * np.sin(th) * np.sin(psi) - np.sin(phi) * np.cos(psi)) / M
        o["vzdot"] = (U1 * np.cos(phi) * np.cos(th) - M * g) / M
        o["phidot"], o["thetadot"], o["psidot"] = p, q, r
        o["pdot"] = (l * U2 + q * r * (Iy - Iz)) / Ix
        o["qdot"] = (l * U3 + p * r * (Iz - Ix)) / Iy
        o["rdot"] = (U4 + p * q * (Ix - Iy)) / Iz


# ------------------------------------------------------------------ phases
def _transcription(rung, default: str = "radau"):
    """The Dymos transcription of a rung (Gauss-Lobatto uncompressed, as the orbit-raise example)."""
    scheme = rung[-1] or default
    if rung[0] == "graded":
        _, n, first, ratio, _ = rung
        L = np.asarray(graded_mesh(HYPER["tf"], first, ratio), float)
        ends = np.concatenate([[0.0], np.cumsum(L)]) / L.sum() * 2.0 - 1.0
        ends[0], ends[-1] = -1.0, 1.0
        K, where = len(L), f" graded (first {first:g}, ratio {ratio:g})"
    else:
        _, K, n, _ = rung
        ends, where = None, ""
    if scheme == "gl":
        compressed = default != "gl"
        return (dm.GaussLobatto(num_segments=K, order=n, segment_ends=ends, compressed=compressed),
                f"Gauss-Lobatto {K}{where} segment(s) x order {n}" + ("" if compressed else " (uncompressed)"))
    return (dm.Radau(num_segments=K, order=n, segment_ends=ends),
            f"Radau {K}{where} segment(s) x order {n}")


def _init(ph, g, t0: float, T: float, states: dict, controls: dict):
    """Set the phase's time and the shared guess ``g`` (states/controls: Dymos name -> guess name)."""
    ph.set_time_val(initial=t0, duration=T)
    tv = np.asarray(g["t"], float)
    for dn, gn in states.items():
        ph.set_state_val(dn, g["states"][gn] if isinstance(gn, str) else gn, time_vals=tv)
    for dn, gn in controls.items():
        ph.set_control_val(dn, g["controls"][gn] if isinstance(gn, str) else gn, time_vals=tv)


def _single(p, traj, problem, tx):
    g = guess(problem) if problem != "finite-burn-orbit-raise" else None
    if problem == "brachistochrone":
        ph = traj.add_phase("phase0", dm.Phase(ode_class=BrachistochroneODE, transcription=tx))
        ph.set_time_options(fix_initial=True, duration_bounds=(0.5, 10.0))
        ph.add_state("x", fix_initial=True, fix_final=True)
        ph.add_state("y", fix_initial=True, fix_final=True)
        ph.add_state("v", fix_initial=True, fix_final=False)
        ph.add_control("theta", continuity=True, rate_continuity=True, units="rad", lower=0.0, upper=math.pi)
        ph.add_parameter("g", units="m/s**2", val=BRACH["g"], opt=False)
        ph.add_objective("time", loc="final", scaler=10)
        return lambda: _init(ph, g, 0.0, g["t"][-1], {"x": "x", "y": "y", "v": "v"}, {"theta": "theta"}), \
            (lambda: float(p.get_val("traj.phase0.timeseries.time")[-1, 0]))
    if problem == "double-integrator":
        ph = traj.add_phase("phase0", dm.Phase(ode_class=DoubleIntegratorODE, transcription=tx))
        ph.set_time_options(fix_initial=True, duration_bounds=(0.1, 10.0))
        ph.add_state("x", fix_initial=True, fix_final=True, rate_source="xdot")
        ph.add_state("v", fix_initial=True, fix_final=True, rate_source="vdot")
        ph.add_control("u", lower=-1.0, upper=1.0, continuity=False, rate_continuity=False)
        ph.add_objective("time", loc="final")
        return lambda: _init(ph, g, 0.0, g["t"][-1], {"x": "x", "v": "v"}, {"u": "u"}), \
            (lambda: float(p.get_val("traj.phase0.timeseries.time")[-1, 0]))
    if problem == "quadrotor":
        P = QUADROTOR
        ph = traj.add_phase("phase0", dm.Phase(ode_class=QuadrotorODE, transcription=tx))
        ph.set_time_options(fix_initial=True, duration_bounds=(0.1, 200.0), duration_ref=10.0)
        for n in "xyz":
            ph.add_state(n, fix_initial=True, fix_final=True, rate_source=f"{n}dot",
                         lower=-P["pos"], upper=P["pos"], ref=100.0)
        for n in ("vx", "vy", "vz"):
            ph.add_state(n, fix_initial=True, fix_final=True, rate_source=f"{n}dot", targets=[n],
                         lower=-P["vel"], upper=P["vel"], ref=P["vel"])
        for n in ("phi", "theta", "psi"):
            ph.add_state(n, fix_initial=True, rate_source=f"{n}dot", targets=[n], lower=-P["ang"], upper=P["ang"])
        for n in ("p", "q", "r"):
            ph.add_state(n, fix_initial=True, rate_source=f"{n}dot", targets=[n],
                         lower=-P["rate"], upper=P["rate"])
        wmax = P["omega_max"] ** 2
        for n in ("w1", "w2", "w3", "w4"):
            ph.add_control(n, lower=0.0, upper=wmax, ref=wmax, continuity=True, rate_continuity=False)
        ph.add_objective("time", loc="final")
        zero = np.zeros_like(g["t"])
        st = {n: n for n in ("x", "y", "z", "vx", "vy", "vz")}
        st.update({n: zero for n in ("phi", "theta", "psi", "p", "q", "r")})
        return lambda: _init(ph, g, 0.0, g["t"][-1], st, {n: n for n in ("w1", "w2", "w3", "w4")}), \
            (lambda: float(p.get_val("traj.phase0.timeseries.time")[-1, 0]))
    if problem == "hypersensitive":
        ph = traj.add_phase("phase0", dm.Phase(ode_class=HypersensitiveODE, transcription=tx))
        ph.set_time_options(fix_initial=True, fix_duration=True)
        ph.add_state("x", fix_initial=True, fix_final=True, rate_source="x_dot")
        ph.add_state("J", fix_initial=True, rate_source="L")
        ph.add_control("u", continuity=True, rate_continuity=True)
        ph.add_objective("J", loc="final")
        J = np.cumsum(np.r_[0.0, np.diff(g["t"])] * 0.5 * g["states"]["x"] ** 2)
        return lambda: _init(ph, g, 0.0, HYPER["tf"], {"x": "x", "J": J}, {"u": "u"}), \
            (lambda: float(p.get_val("traj.phase0.timeseries.J")[-1, 0]))
    if problem == "orbit-raising":
        ph = traj.add_phase("phase0", dm.Phase(ode_class=OrbitRaisingODE, transcription=tx))
        ph.set_time_options(fix_initial=True, fix_duration=True, targets=["t"])
        ph.add_state("r", fix_initial=True, rate_source="r_dot", lower=0.5, upper=5.0)
        ph.add_state("theta", fix_initial=True, rate_source="theta_dot", lower=-10.0, upper=10.0)
        ph.add_state("v_r", fix_initial=True, fix_final=True, rate_source="v_r_dot", lower=-2.0, upper=2.0)
        ph.add_state("v_t", fix_initial=True, rate_source="v_t_dot", lower=0.0, upper=2.0)
        ph.add_control("phi", continuity=True, rate_continuity=True, lower=-2 * math.pi, upper=2 * math.pi)
        ph.add_boundary_constraint("vt_err", loc="final", equals=0.0)
        ph.add_objective("r", loc="final", scaler=-1)
        return lambda: _init(ph, g, 0.0, ORBIT["tf"], {"r": "r", "theta": "theta", "v_r": "v_r", "v_t": "v_t"},
                             {"phi": "phi"}), \
            (lambda: float(p.get_val("traj.phase0.timeseries.r")[-1, 0]))
    if problem == "goddard":       # as Dymos' test_goddard_rocket_problem
        ph = traj.add_phase("phase0", dm.Phase(ode_class=RocketODE, transcription=tx))
        ph.set_time_options(fix_initial=True, duration_bounds=(20, 80), units="s", duration_ref=100)
        ph.add_state("h", fix_initial=True, rate_source="h_dot", units="ft", lower=0, ref=20000)
        ph.add_state("v", fix_initial=True, rate_source="v_dot", units="ft/s", ref=1000, lower=0)
        ph.add_state("m", fix_initial=True, fix_final=True, rate_source="m_dot", units="slug",
                     lower=1e-3, ref=3, upper=3.0)
        ph.add_control("T", units="lbf", lower=0, upper=200, ref=200, continuity=False, rate_continuity=False)
        ph.add_objective("h", loc="final", scaler=-1)
        return lambda: _init(ph, g, 0.0, g["t"][-1], {"h": "h", "v": "v", "m": "m"}, {"T": "T"}), \
            (lambda: float(p.get_val("traj.phase0.timeseries.h")[-1, 0]))
    if problem == "moon-lander":   # as Dymos' test_moon_landing_problem
        ph = traj.add_phase("phase0", dm.Phase(ode_class=MoonLandingProblemODE, transcription=tx))
        ph.set_time_options(fix_initial=True, duration_bounds=(0.1, 10.0))
        ph.add_state("h", fix_initial=True, rate_source="h_dot")
        ph.add_state("v", fix_initial=True, rate_source="v_dot")
        ph.add_state("m", fix_initial=True, lower=1e-3, rate_source="m_dot")
        ph.add_control("T", lower=0.0, upper=MOON["T_max"], continuity=False, rate_continuity=False)
        ph.add_boundary_constraint("h", loc="final", equals=0.0)
        ph.add_boundary_constraint("v", loc="final", equals=0.0)
        ph.add_objective("m", loc="final", scaler=-1)
        return lambda: _init(ph, g, 0.0, g["t"][-1], {"h": "h", "v": "v", "m": "m"}, {"T": "T"}), \
            (lambda: MOON["E"] * (MOON["m0"] - float(p.get_val("traj.phase0.timeseries.m")[-1, 0])))
    raise KeyError(problem)


def _miser3(p, traj, tx_of):
    P = MISER3
    g = guess("miser3")
    phs = {}
    for name, t0, T in (("before", 0.0, P["t_mid"]), ("after", P["t_mid"], 1.0 - P["t_mid"])):
        ph = traj.add_phase(name, dm.Phase(ode_class=MiserODE, transcription=tx_of()))
        ph.set_time_options(fix_initial=True, fix_duration=True)
        ph.add_state("x", fix_initial=True, fix_final=True,
                     rate_source="x_dot", lower=-1.0, upper=1.0)
        ph.add_state("J", fix_initial=(name == "before"), rate_source="J_dot")
        ph.add_control("u", lower=-1.0, upper=1.0, continuity=True, rate_continuity=True)
        phs[name] = (ph, t0, T)
    phs["after"][0].add_objective("J", loc="final")
    # x(0.75) = 0.9 is fixed at both sides of the link (fix_final before, fix_initial after); J is linked
    traj.link_phases(["before", "after"], vars=["J"])

    def init():
        for name, (ph, t0, T) in phs.items():
            gp = g[name]
            J = np.linspace(0.0 if name == "before" else 0.5, 0.5 if name == "before" else 0.9, gp["t"].size)
            _init(ph, gp, t0, T, {"x": "x", "J": J}, {"u": np.zeros_like(gp["t"])})
    return init, (lambda: float(p.get_val("traj.after.timeseries.J")[-1, 0]))


def _fbor(p, traj, tx_of):
    """Dymos' make_traj (finite_burn_orbit_raise_problem.py, connected=False), segments as a parameter."""
    traj.add_parameter("c", opt=False, val=FBOR["c"], units="DU/TU", targets={"burn1": ["c"], "burn2": ["c"]})
    burn1 = traj.add_phase("burn1", dm.Phase(ode_class=FiniteBurnODE, transcription=tx_of()))
    burn1.set_time_options(fix_initial=True, duration_bounds=(.5, 10), units="TU")
    for n, rs, u, sc in (("r", "r_dot", "DU", 1.0), ("theta", "theta_dot", "rad", 1e-3),
                         ("vr", "vr_dot", "DU/TU", 1.0), ("vt", "vt_dot", "DU/TU", 1.0)):
        burn1.add_state(n, fix_initial=True, fix_final=False, defect_scaler=sc, rate_source=rs, units=u)
    burn1.add_state("accel", fix_initial=True, fix_final=False, rate_source="at_dot", units="DU/TU**2")
    burn1.add_state("deltav", fix_initial=True, fix_final=False, rate_source="deltav_dot", units="DU/TU")
    burn1.add_control("u1", rate_continuity=False, rate2_continuity=False, units="deg", scaler=0.01,
                      rate_continuity_scaler=0.001, rate2_continuity_scaler=0.001, lower=-30, upper=30)
    coast = traj.add_phase("coast", dm.Phase(ode_class=FiniteBurnODE, transcription=tx_of()))
    coast.set_time_options(initial_bounds=(0.5, 20), duration_bounds=(.5, 50), duration_ref=50, units="TU")
    for n, rs, u, sc in (("r", "r_dot", "DU", 1.0), ("theta", "theta_dot", "rad", 1e-3),
                         ("vr", "vr_dot", "DU/TU", 1.0), ("vt", "vt_dot", "DU/TU", 1.0)):
        coast.add_state(n, fix_initial=False, fix_final=False, defect_scaler=sc, rate_source=rs, units=u)
    coast.add_state("accel", fix_initial=True, fix_final=True, rate_source="at_dot", units="DU/TU**2")
    coast.add_state("deltav", fix_initial=False, fix_final=False, rate_source="deltav_dot", units="DU/TU")
    coast.add_parameter("u1", opt=False, val=0.0, units="deg")
    coast.add_parameter("c", val=1.0, units="DU/TU")
    burn2 = traj.add_phase("burn2", dm.Phase(ode_class=FiniteBurnODE, transcription=tx_of()))
    burn2.set_time_options(initial_bounds=(0.5, 100), duration_bounds=(.5, 10), initial_ref=10, units="TU")
    for n, rs, u, sc, fin in (("r", "r_dot", "DU", 1e-2, True), ("theta", "theta_dot", "rad", 1000.0, False),
                              ("vr", "vr_dot", "DU/TU", 1e-2, True), ("vt", "vt_dot", "DU/TU", 1.0, True),
                              ("accel", "at_dot", "DU/TU**2", 1.0, False)):
        burn2.add_state(n, fix_initial=False, fix_final=fin, defect_scaler=sc, rate_source=rs, targets=[n],
                        units=u)
    burn2.add_state("deltav", fix_initial=False, fix_final=False, lower=0.0, defect_scaler=1.0,
                    rate_source="deltav_dot", units="DU/TU")
    burn2.add_objective("deltav", loc="final", scaler=100.0)
    burn2.add_control("u1", rate_continuity=False, rate2_continuity=False, units="deg", scaler=0.01,
                      lower=-180, upper=180, targets=["u1"])
    traj.link_phases(phases=["burn1", "coast", "burn2"], vars=["time", "r", "theta", "vr", "vt", "deltav"])
    traj.link_phases(phases=["burn1", "burn2"], vars=["accel"])
    rt = FBOR["r_target"]

    def init():                     # Dymos' own guess (ocpkit's is the same lines, u1 and coast deltav aside)
        traj.set_parameter_val("c", val=FBOR["c"], units="DU/TU")
        burn1.set_time_val(initial=0.0, duration=2.25)
        for n, v in (("r", [1.0, 1.5]), ("theta", [0.0, 1.7]), ("vr", [0, 0]), ("vt", [1.0, 1.0]),
                     ("accel", [0.1, 0.0]), ("deltav", [0.0, 0.1])):
            burn1.set_state_val(n, v)
        burn1.set_control_val("u1", [0.0, 0.0])
        coast.set_time_val(initial=2.25, duration=3.0)
        for n, v in (("r", [1.3, 1.5]), ("theta", [2.1767, 1.7]), ("vr", [0.3285, 0]), ("vt", [0.97, 1.0]),
                     ("accel", [0.0, 0.0]), ("deltav", [0.0, 0.0])):
            coast.set_state_val(n, v)
        coast.set_parameter_val("u1", [0.0])
        burn2.set_time_val(initial=5.25, duration=1.75)
        for n, v in (("r", [1, rt]), ("theta", [0, 4.0]), ("vr", [0, 0]), ("vt", [1, np.sqrt(1 / rt)]),
                     ("accel", [0.1, 0.0]), ("deltav", [0.1, 0.2])):
            burn2.set_state_val(n, v)
        burn2.set_control_val("u1", [0, 0])
    return init, (lambda: float(p.get_val("traj.burn2.timeseries.deltav")[-1, 0]))


def solve(problem: str, rung: tuple, tol: float = 1e-9) -> dict:
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory(prefix="dymos-") as tmp:
        os.chdir(tmp)   # Dymos/OpenMDAO write coloring and report files into the working directory
        try:
            t0 = time.perf_counter()
            p = om.Problem(model=om.Group(), reports=False)
            traj = dm.Trajectory()
            p.model.add_subsystem("traj", traj)
            default = "gl" if problem == "finite-burn-orbit-raise" else "radau"
            what = _transcription(rung, default)[1]
            if problem == "miser3":
                init, value = _miser3(p, traj, lambda: _transcription(rung)[0])
                what = "2 phases x " + what
            elif problem == "finite-burn-orbit-raise":
                # as make_traj's default: Gauss-Lobatto, uncompressed (Radau with SLSQP stops at once:
                # "Inequality constraints incompatible" / "Singular matrix C in LSQ subproblem")
                init, value = _fbor(p, traj, lambda: _transcription(rung, default)[0])
                what = "3 phases x " + what
            else:
                init, value = _single(p, traj, problem, _transcription(rung)[0])
            p.driver = om.ScipyOptimizeDriver(optimizer="SLSQP", tol=tol, maxiter=1000, disp=False)
            p.driver.declare_coloring()
            p.setup(check=False)
            init()
            failed = p.run_driver()
            wall = time.perf_counter() - t0
            v = value()
            res = getattr(p.driver, "_scipy_optimize_result", None)   # scipy's OptimizeResult
            nit = int(getattr(res, "nit", 0) or 0)
            nv = int(sum(np.size(x) for x in p.driver.get_design_var_values().values()))
            nc = int(sum(np.size(x) for x in p.driver.get_constraint_values().values()))
            ok = not (failed.success is False if hasattr(failed, "success") else bool(failed))
            msg = str(getattr(res, "message", "") or "")
            status = "optimal" if ok else f"failed: {msg}".rstrip(": ")
        finally:
            os.chdir(cwd)
    return {"value": v, "wall_time_s": wall, "iterations": nit, "n_variables": nv, "n_constraints": nc,
            "method": f"{what}, SLSQP (ScipyOptimizeDriver)", "status": status}
