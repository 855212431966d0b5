"""The three comparison problems in pycollo's API.

Written as pycollo's examples do (``OptimalControlProblem`` -> ``new_phase``,
sympy symbols, ``state_equations``, ``bounds``, ``guess``,
``objective_function = phase.final_time_variable``); its default Radau (LGR)
collocation with its default automatic scaling (from the bounds); CasADi
backend with IPOPT.  One mesh (``max_mesh_iterations = 1``), so the mesh is the
one the ladder names: ``number_mesh_sections`` x ``number_mesh_section_nodes``.
"""

from __future__ import annotations

import contextlib
import io
import math
import time

import numpy as np
import pycollo
import sympy as sym

from common import BRACH, DI, QUADROTOR

NAME = "pycollo"
LADDERS = {
    "brachistochrone": [(k, 4) for k in (2, 4, 6, 10, 20)],
    "quadrotor": [(k, 4) for k in (10, 20, 30, 40)],
    "double-integrator": [(k, 4) for k in (2, 4, 10, 20, 40)],
}


def version() -> str:
    from importlib.metadata import version as v

    return v("pycollo")


def _brach(phase, problem):
    x, y, v, u = sym.symbols("x y v u")
    phase.state_variables = [x, y, v]
    phase.control_variables = u
    g = BRACH["g"]
    phase.state_equations = [v * sym.sin(u), -v * sym.cos(u), g * sym.cos(u)]
    problem.objective_function = phase.final_time_variable
    phase.bounds.initial_time = 0.0
    phase.bounds.final_time = [0.5, 10.0]
    phase.bounds.state_variables = [[0, 10], [0, 10], [0, 100]]
    phase.bounds.control_variables = [[0.01, math.pi]]
    phase.bounds.initial_state_constraints = {x: BRACH["x0"], y: BRACH["y0"], v: 0.0}
    phase.bounds.final_state_constraints = {x: BRACH["xf"], y: BRACH["yf"]}
    phase.guess.time = np.array([0.0, 2.0])
    phase.guess.state_variables = np.array([[0, 10], [10, 5], [0, 9.9]])
    phase.guess.control_variables = np.array([[0.1, 1.75]])


def _di(phase, problem):
    x, v, u = sym.symbols("x v u")
    phase.state_variables = [x, v]
    phase.control_variables = u
    phase.state_equations = [v, u]
    problem.objective_function = phase.final_time_variable
    phase.bounds.initial_time = 0.0
    phase.bounds.final_time = [0.1, 10.0]
    phase.bounds.state_variables = [[-10, 10], [-10, 10]]
    phase.bounds.control_variables = [[-1, 1]]
    phase.bounds.initial_state_constraints = {x: 0.0, v: 0.0}
    phase.bounds.final_state_constraints = {x: DI["xf"], v: 0.0}
    phase.guess.time = np.array([0.0, 3.0])
    phase.guess.state_variables = np.array([[0, DI["xf"]], [0, 0]])
    phase.guess.control_variables = np.array([[0.0, 0.0]])


def _quad(phase, problem):
    P = QUADROTOR
    X = sym.symbols("x y z vx vy vz phi theta psi p q r")
    W = sym.symbols("w1 w2 w3 w4")
    x, y, z, vx, vy, vz, phi, th, psi, p, q, r = X
    w1, w2, w3, w4 = W
    M, l, g, Ix, Iy, Iz, k1, k2 = (P[k] for k in ("M", "l", "g", "Ix", "Iy", "Iz", "k1", "k2"))
    U1 = k1 * (w1 + w2 + w3 + w4)
    U2 = k1 * (w4 - w2)
    U3 = k1 * (w3 - w1)
    U4 = k2 * (w1 - w2 + w3 - w4)
    phase.state_variables = list(X)
    phase.control_variables = list(W)
    phase.state_equations = [
        vx, vy, vz,
        U1 * (sym.cos(phi) * sym.sin(th) * sym.cos(psi) + sym.sin(phi) * sym.sin(psi)) / M,
        U1 * (sym.cos(phi) * sym.sin(th) * sym.sin(psi) - sym.sin(phi) * sym.cos(psi)) / M,
        (U1 * sym.cos(phi) * sym.cos(th) - M * g) / M,
        p, q, r,
        (l * U2 + q * r * (Iy - Iz)) / Ix, (l * U3 + p * r * (Iz - Ix)) / Iy, (U4 + p * q * (Ix - Iy)) / Iz,
    ]
    problem.objective_function = phase.final_time_variable
    pb, vb, ab, rb = P["pos"], P["vel"], P["ang"], P["rate"]
    wmax = P["omega_max"] ** 2
    hover = M * g / (4 * k1)
    phase.bounds.initial_time = 0.0
    phase.bounds.final_time = [0.1, 200.0]
    phase.bounds.state_variables = [[-pb, pb]] * 3 + [[-vb, vb]] * 3 + [[-ab, ab]] * 3 + [[-rb, rb]] * 3
    phase.bounds.control_variables = [[0.0, wmax]] * 4
    phase.bounds.initial_state_constraints = {s: 0.0 for s in X}
    tx, ty, tz = P["target"]
    phase.bounds.final_state_constraints = {x: tx, y: ty, z: tz, vx: 0.0, vy: 0.0, vz: 0.0}
    T = 1.5 * math.sqrt(tx * tx + ty * ty + tz * tz) / vb
    phase.guess.time = np.array([0.0, T])
    guess = [[0, tx], [0, ty], [0, tz]] + [[0, 0]] * 9
    phase.guess.state_variables = np.array(guess, float)
    phase.guess.control_variables = np.array([[hover, hover]] * 4)


def solve(problem: str, mesh: tuple[int, int], tol: float = 1e-8) -> dict:
    K, n = mesh
    t0 = time.perf_counter()
    prob = pycollo.OptimalControlProblem(name=problem)
    phase = prob.new_phase(name="A")
    {"brachistochrone": _brach, "double-integrator": _di, "quadrotor": _quad}[problem](phase, prob)
    phase.auxiliary_data = {}
    phase.mesh.number_mesh_sections = K
    phase.mesh.number_mesh_section_nodes = n
    s = prob.settings
    s.display_mesh_result_graph = False
    s.display_mesh_result_info = False
    s.display_mesh_refinement_info = False
    s.console_out_progress = False
    s.max_mesh_iterations = 1
    s.nlp_tolerance = tol
    with contextlib.redirect_stdout(io.StringIO()):
        prob.initialise()
        prob.solve()
    wall = time.perf_counter() - t0
    sol = prob.solution
    stats = prob._backend.nlp_solver.stats()
    return {"tf": float(sol.final_time[0]), "wall_time_s": wall,
            "iterations": int(stats.get("iter_count", 0)),
            "n_variables": int(sol.it.num_x), "n_constraints": int(sol.it.num_c),
            "method": f"Radau {K} sections x {n} nodes, IPOPT", "status":
            "optimal" if stats.get("success") else f"failed: {stats.get('return_status')}"}
