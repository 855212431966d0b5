"""The three comparison problems in Dymos' API (OpenMDAO).

Written as Dymos' documentation does: an ODE as a vectorised
``om.ExplicitComponent`` (``num_nodes`` option), ``dm.Trajectory`` /
``dm.Phase`` with ``dm.Radau(num_segments=K, order=3)``, ``set_time_options``,
``add_state(..., fix_initial/fix_final, rate_source=...)``, ``add_control``,
``add_boundary_constraint``, ``add_objective('time', loc='final')``.
The brachistochrone uses Dymos' own ``BrachistochroneODE`` (analytic
partials).  The double-integrator and quadrotor ODEs declare their partials
with complex step and partial coloring (``declare_coloring(method='cs')``), the
documented route when analytic partials are not written.  States and controls
are scaled with ``ref`` (Dymos' recommended scaling for large magnitudes).

Driver: Dymos recommends IPOPT or SNOPT through pyOptSparse, but pyOptSparse
is not installable from the package index here (``pip install pyoptsparse``:
"No matching distribution found"), so OpenMDAO's ``ScipyOptimizeDriver``
(SLSQP) with ``declare_coloring()`` is used, as in Dymos' own quick-start.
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

from common import BRACH, DI, QUADROTOR

NAME = "dymos"
LADDERS = {
    "brachistochrone": [(k,) for k in (5, 10, 20, 40)],
    "quadrotor": [(k,) for k in (10, 20, 30)],
    "double-integrator": [(k,) for k in (5, 10, 20, 40)],
}


def version() -> str:
    return dm.__version__


class DoubleIntegratorODE(om.ExplicitComponent):
    def initialize(self):
        self.options.declare("num_nodes", types=int)

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("v", np.zeros(nn))
        self.add_input("u", np.zeros(nn))
        self.add_output("xdot", np.zeros(nn))
        self.add_output("vdot", np.zeros(nn))
        self.declare_coloring(wrt="*", method="cs")

    def compute(self, inputs, outputs):
        outputs["xdot"] = inputs["v"]
        outputs["vdot"] = inputs["u"]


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


def _problem(problem: str, K: int):
    p = om.Problem(model=om.Group(), reports=False)
    traj = dm.Trajectory()
    p.model.add_subsystem("traj", traj)
    tx = dm.Radau(num_segments=K, order=3)
    if problem == "brachistochrone":
        ph = dm.Phase(ode_class=BrachistochroneODE, transcription=tx)
        traj.add_phase("phase0", ph)
        ph.set_time_options(fix_initial=True, duration_bounds=(0.5, 10.0))
        ph.add_state("x", fix_initial=True, fix_final=True)
        ph.add_state("y", fix_initial=True, fix_final=True)
        ph.add_state("v", fix_initial=True, fix_final=False)
        ph.add_control("theta", continuity=True, rate_continuity=True, units="deg",
                       lower=0.01, upper=179.9)
        ph.add_parameter("g", units="m/s**2", val=BRACH["g"], opt=False)
        ph.add_objective("time", loc="final", scaler=10)
        init = {"t": 2.0, "states": {"x": [0, 10], "y": [10, 5], "v": [0, 9.9]},
                "controls": {"theta": ([5, 100.5], "deg")}}
    elif problem == "double-integrator":
        ph = dm.Phase(ode_class=DoubleIntegratorODE, transcription=tx)
        traj.add_phase("phase0", ph)
        ph.set_time_options(fix_initial=True, duration_bounds=(0.1, 10.0))
        ph.add_state("x", fix_initial=True, fix_final=True, rate_source="xdot")
        ph.add_state("v", fix_initial=True, fix_final=True, rate_source="vdot")
        ph.add_control("u", lower=-1.0, upper=1.0, continuity=False, rate_continuity=False)
        ph.add_objective("time", loc="final")
        init = {"t": 3.0, "states": {"x": [0, DI["xf"]], "v": [0, 0]}, "controls": {"u": ([0, 0], None)}}
    else:
        P = QUADROTOR
        ph = dm.Phase(ode_class=QuadrotorODE, transcription=tx)
        traj.add_phase("phase0", ph)
        ph.set_time_options(fix_initial=True, duration_bounds=(0.1, 200.0), duration_ref=10.0)
        tgt = dict(zip("xyz", P["target"]))
        for n in "xyz":
            ph.add_state(n, fix_initial=True, fix_final=True, rate_source=f"{n}dot",
                         lower=-P["pos"], upper=P["pos"], ref=100.0)
        for n in ("vx", "vy", "vz"):
            ph.add_state(n, fix_initial=True, fix_final=True, rate_source=f"{n}dot", targets=[n],
                         lower=-P["vel"], upper=P["vel"], ref=P["vel"])
        for n in ("phi", "theta", "psi"):
            ph.add_state(n, fix_initial=True, rate_source=f"{n}dot", targets=[n],
                         lower=-P["ang"], upper=P["ang"])
        for n in ("p", "q", "r"):
            ph.add_state(n, fix_initial=True, rate_source=f"{n}dot", targets=[n],
                         lower=-P["rate"], upper=P["rate"])
        wmax = P["omega_max"] ** 2
        for n in ("w1", "w2", "w3", "w4"):
            ph.add_control(n, lower=0.0, upper=wmax, ref=wmax, continuity=True, rate_continuity=False)
        ph.add_objective("time", loc="final")
        T = 1.5 * math.sqrt(sum(c * c for c in P["target"])) / P["vel"]
        hover = P["M"] * P["g"] / (4 * P["k1"])
        st = {n: [0, tgt[n]] for n in "xyz"}
        st.update({n: [0, 0] for n in ("vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r")})
        init = {"t": T, "states": st, "controls": {n: ([hover, hover], None) for n in ("w1", "w2", "w3", "w4")}}
    p.driver = om.ScipyOptimizeDriver(optimizer="SLSQP", tol=1e-9, maxiter=1000, disp=False)
    p.driver.declare_coloring()
    return p, ph, init


def solve(problem: str, mesh: tuple[int], tol: float = 1e-9) -> dict:
    (K,) = mesh
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory(prefix="dymos-") as tmp:
        os.chdir(tmp)   # Dymos/OpenMDAO write coloring and report files into the working directory
        try:
            t0 = time.perf_counter()
            p, ph, init = _problem(problem, K)
            p.setup(check=False)
            ph.set_time_val(initial=0.0, duration=init["t"])
            for n, v in init["states"].items():
                ph.set_state_val(n, v)
            for n, (v, units) in init["controls"].items():
                ph.set_control_val(n, v, units=units)
            failed = p.run_driver()
            wall = time.perf_counter() - t0
            tf = float(p.get_val("traj.phase0.timeseries.time")[-1, 0])
            res = getattr(p.driver, "result", None)
            nit = int(getattr(res, "nit", 0) or getattr(p.driver, "iter_count", 0) or 0)
            nv = int(sum(np.size(v) for v in p.driver.get_design_var_values().values()))
            nc = int(sum(np.size(v) for v in p.driver.get_constraint_values().values()))
            ok = not (failed.success is False if hasattr(failed, "success") else bool(failed))
        finally:
            os.chdir(cwd)
    return {"tf": tf, "wall_time_s": wall, "iterations": nit, "n_variables": nv, "n_constraints": nc,
            "method": f"Radau {K} segments x order 3, SLSQP (ScipyOptimizeDriver)",
            "status": "optimal" if ok else "failed"}
