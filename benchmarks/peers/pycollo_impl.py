"""The comparison problems in pycollo's API.

Written as pycollo's examples do (``OptimalControlProblem`` -> ``new_phase``,
sympy symbols, ``state_equations``, ``integrand_functions`` with
``integral_variables``, ``bounds``, ``guess``, ``objective_function``;
several phases joined by ``endpoint_constraints`` between
``final_state_variables`` and ``initial_state_variables``, as its
``multiphase_point_move`` example); its default collocation (Legendre-Gauss-Lobatto:
``settings.quadrature_method`` defaults to ``"lobatto"``) with its default
automatic scaling (from the bounds, so every variable has bounds: the
hypersensitive problem uses its own example's), CasADi backend with IPOPT.
pycollo has no continuous time symbol, so the orbit raising carries the mass
as a state (m' = -mdot, a = T / m, the same dynamics).  Families:

* ``"h"``: ``number_mesh_sections`` x 4 nodes (``max_mesh_iterations = 1``);
  the hypersensitive problem: graded ``mesh_section_sizes`` (``common.graded_mesh``);
* ``"p"``: 1 section x n nodes (the hypersensitive problem: the 40 graded sections x n);
  smooth problems only;
* ``"h-radau"``: as ``"h"`` with ``quadrature_method = "radau"`` (its alternative scheme;
  not on problems with an integral cost, whose value its Radau quadrature doubles);
* ``"refine"``: pycollo's own mesh refinement at ``mesh_tolerance`` (falling 10x
  per rung) from its default mesh, 10 sections x 4 nodes (as its hypersensitive
  example), with its default ``max_mesh_iterations = 10``.

Every problem starts from the shared guess (``common.guess``) at its samples.
"""

from __future__ import annotations

import contextlib
import io
import math
import time

import numpy as np
import pycollo
import sympy as sym

from common import BRACH, DI, FBOR, GODDARD, HYPER, MISER3, MOON, ORBIT, QUADROTOR, graded_mesh, guess

NAME = "pycollo"
H_SECTIONS = (2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64, 96, 128)
P_NODES = (4, 6, 8, 10, 12, 16, 20)   # pycollo allows at most 20 nodes per section
REFINE_TOLS = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)
GRADINGS = ((2.0, 2.4), (1.0, 2.0), (0.5, 1.8), (0.25, 1.6), (0.15, 1.45), (0.1, 1.35), (0.07, 1.25),
            (0.05, 1.18), (0.04, 1.13), (0.03, 1.1))
NONSMOOTH = ("double-integrator", "moon-lander", "goddard", "quadrotor")   # no one-section p family
#: problems with an integral cost: pycollo 0.1.6's Radau quadrature returns their integrals doubled
#: (moon-lander 10 x 4: 2.840793 = 2 x 1.420396; MISER3: 1.841063 = 2 x 0.920531), so no Radau family
INTEGRAL_COST = ("hypersensitive", "moon-lander", "miser3")


def _ladders(problem: str) -> dict:
    """Families of rungs; the last item of a rung is the quadrature (None: pycollo's default, Lobatto)."""
    refine = [("refine", tol, None) for tol in REFINE_TOLS]
    if problem == "hypersensitive":
        return {"p": [("graded", n, 0.25, 1.6, None) for n in (3, 4, 5, 6, 8, 10, 12, 16)],
                "h": [("graded", 4, f, q, None) for f, q in GRADINGS], "refine": refine}
    fams = {} if problem in NONSMOOTH else {"p": [("h", 1, n, None) for n in P_NODES]}
    fams["h"] = [("h", k, 4, None) for k in H_SECTIONS]
    if problem not in INTEGRAL_COST:
        fams["h-radau"] = [("h", k, 4, "radau") for k in H_SECTIONS]
    fams["refine"] = refine
    return fams


LADDERS = {prob: _ladders(prob) for prob in ("brachistochrone", "quadrotor", "double-integrator",
                                             "hypersensitive", "orbit-raising", "goddard", "moon-lander",
                                             "finite-burn-orbit-raise", "miser3")}


def version() -> str:
    from importlib.metadata import version as v

    return v("pycollo")


def _guess(phase, samples: dict, states, controls, ints=()):
    """The shared guess at its own time samples (pycollo interpolates)."""
    phase.guess.time = np.asarray(samples["t"], float)
    phase.guess.state_variables = np.array([samples["states"][n] for n in states])
    if controls:
        phase.guess.control_variables = np.array([samples["controls"][n] for n in controls])
    if ints:
        phase.guess.integral_variables = np.array(ints, float)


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
    phase.bounds.control_variables = [[0.0, math.pi]]
    phase.bounds.initial_state_constraints = {x: BRACH["x0"], y: BRACH["y0"], v: 0.0}
    phase.bounds.final_state_constraints = {x: BRACH["xf"], y: BRACH["yf"]}
    _guess(phase, guess("brachistochrone"), "x y v".split(), ["theta"])
    return lambda sol: float(sol.final_time[0])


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
    _guess(phase, guess("double-integrator"), ["x", "v"], ["u"])
    return lambda sol: float(sol.final_time[0])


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
    phase.bounds.initial_time = 0.0
    phase.bounds.final_time = [0.1, 200.0]
    phase.bounds.state_variables = [[-pb, pb]] * 3 + [[-vb, vb]] * 3 + [[-ab, ab]] * 3 + [[-rb, rb]] * 3
    phase.bounds.control_variables = [[0.0, wmax]] * 4
    phase.bounds.initial_state_constraints = {s: 0.0 for s in X}
    tx, ty, tz = P["target"]
    phase.bounds.final_state_constraints = {x: tx, y: ty, z: tz, vx: 0.0, vy: 0.0, vz: 0.0}
    g0 = guess("quadrotor")
    zero = np.zeros_like(g0["t"])
    for n in ("phi", "theta", "psi", "p", "q", "r"):
        g0["states"][n] = zero
    _guess(phase, g0, [str(s) for s in X], ["w1", "w2", "w3", "w4"])
    return lambda sol: float(sol.final_time[0])


def _hyper(phase, problem):
    x, u = sym.symbols("x u")
    phase.state_variables = x
    phase.control_variables = u
    phase.state_equations = [-(x ** 3) + u]
    phase.integrand_functions = [0.5 * (x ** 2 + u ** 2)]
    phase.bounds.initial_time = 0.0
    phase.bounds.final_time = HYPER["tf"]
    phase.bounds.state_variables = [[0, 2]]            # pycollo's own hypersensitive example
    phase.bounds.control_variables = [[-1, 8]]
    phase.bounds.integral_variables = [[0, 2000]]
    phase.bounds.initial_state_constraints = [[HYPER["x0"], HYPER["x0"]]]
    phase.bounds.final_state_constraints = [[HYPER["xf"], HYPER["xf"]]]
    _guess(phase, guess("hypersensitive"), ["x"], ["u"], ints=[4.0])
    problem.objective_function = phase.integral_variables[0]
    return lambda sol: float(sol.objective)


def _orbit(phase, problem):
    r, th, vr, vt, m, phi = sym.symbols("r theta v_r v_t m phi")
    phase.state_variables = [r, th, vr, vt, m]
    phase.control_variables = phi
    a = ORBIT["T"] / m
    phase.state_equations = [vr, vt / r, vt ** 2 / r - 1 / r ** 2 + a * sym.sin(phi),
                             -vr * vt / r + a * sym.cos(phi), -ORBIT["mdot"]]
    phase.path_constraints = []
    phase.bounds.initial_time = 0.0
    phase.bounds.final_time = ORBIT["tf"]
    phase.bounds.state_variables = [[0.5, 5.0], [-10.0, 10.0], [-2.0, 2.0], [0.0, 2.0], [0.5, 1.0]]
    phase.bounds.control_variables = [[-2 * math.pi, 2 * math.pi]]
    phase.bounds.initial_state_constraints = {r: 1.0, th: 0.0, vr: 0.0, vt: 1.0, m: 1.0}
    phase.bounds.final_state_constraints = {vr: 0.0}
    g = guess("orbit-raising")
    g["states"]["m"] = 1.0 - ORBIT["mdot"] * g["t"]
    _guess(phase, g, ["r", "theta", "v_r", "v_t", "m"], ["phi"])
    rf, vtf = phase.final_state_variables.r, phase.final_state_variables.v_t
    problem.endpoint_constraints = [vtf - sym.sqrt(1 / rf)]
    problem.bounds.endpoint_constraints = [[0.0, 0.0]]
    problem.objective_function = -rf
    return lambda sol: -float(sol.objective)


def _goddard(phase, problem):
    P = GODDARD
    h, v, m, T = sym.symbols("h v m T")
    phase.state_variables = [h, v, m]
    phase.control_variables = T
    phase.state_equations = [v, (T - P["sigma"] * v ** 2 * sym.exp(-h / P["h0"])) / m - P["g"], -T / P["c"]]
    phase.bounds.initial_time = 0.0
    phase.bounds.final_time = [20.0, 80.0]
    phase.bounds.state_variables = [[0.0, 30000.0], [0.0, 15000.0], [1e-3, P["m0"]]]
    phase.bounds.control_variables = [[0.0, P["T_max"]]]
    phase.bounds.initial_state_constraints = {h: 0.0, v: 0.0, m: P["m0"]}
    phase.bounds.final_state_constraints = {m: P["mf"]}
    _guess(phase, guess("goddard"), ["h", "v", "m"], ["T"])
    problem.objective_function = -phase.final_state_variables.h
    return lambda sol: -float(sol.objective)


def _moon(phase, problem):
    P = MOON
    h, v, m, T = sym.symbols("h v m T")
    phase.state_variables = [h, v, m]
    phase.control_variables = T
    phase.state_equations = [v, -P["g"] + T / m, -T / P["E"]]
    phase.integrand_functions = [T]
    phase.bounds.initial_time = 0.0
    phase.bounds.final_time = [0.1, 10.0]
    phase.bounds.state_variables = [[-20.0, 20.0], [-20.0, 20.0], [0.01, 1.0]]
    phase.bounds.control_variables = [[0.0, P["T_max"]]]
    phase.bounds.integral_variables = [[0.0, 20.0]]
    phase.bounds.initial_state_constraints = {h: P["h0"], v: P["v0"], m: P["m0"]}
    phase.bounds.final_state_constraints = {h: 0.0, v: 0.0}
    _guess(phase, guess("moon-lander"), ["h", "v", "m"], ["T"], ints=[1.0])
    problem.objective_function = phase.integral_variables[0]
    return lambda sol: float(sol.objective)


SINGLE = {"brachistochrone": _brach, "double-integrator": _di, "quadrotor": _quad,
          "hypersensitive": _hyper, "orbit-raising": _orbit, "goddard": _goddard, "moon-lander": _moon}


def _miser3(problem):
    P = MISER3
    g = guess("miser3")
    x, u = sym.symbols("x u")
    phases = []
    for name, t0, tf in (("before", 0.0, P["t_mid"]), ("after", P["t_mid"], 1.0)):
        ph = problem.new_phase(name=name)
        ph.state_variables = x
        ph.control_variables = u
        ph.state_equations = [u]
        ph.integrand_functions = [x ** 2 + u ** 2]
        ph.auxiliary_data = {}
        ph.bounds.initial_time = t0
        ph.bounds.final_time = tf
        ph.bounds.state_variables = [[-1.0, 1.0]]
        ph.bounds.control_variables = [[-1.0, 1.0]]
        ph.bounds.integral_variables = [[0.0, 10.0]]
        gp = dict(g[name])
        gp["controls"] = {"u": np.zeros_like(gp["t"])}
        _guess(ph, gp, ["x"], ["u"], ints=[0.5])
        phases.append(ph)
    a, b = phases
    a.bounds.initial_state_constraints = {x: P["x0"]}
    a.bounds.final_state_constraints = {x: P["x_mid"]}
    b.bounds.final_state_constraints = {x: P["xf"]}
    problem.endpoint_constraints = [a.final_state_variables.x - b.initial_state_variables.x]
    problem.bounds.endpoint_constraints = [[0.0, 0.0]]
    problem.objective_function = a.integral_variables[0] + b.integral_variables[0]
    return phases, (lambda sol: float(sol.objective))


def _fbor(problem):
    g = guess("finite-burn-orbit-raise")
    c, deg = FBOR["c"], math.pi / 180.0
    r, th, vr, vt, a, dv, u1 = sym.symbols("r theta vr vt accel deltav u1")
    bounds = {r: [0.5, 10.0], th: [-10.0, 40.0], vr: [-2.0, 2.0], vt: [0.0, 2.0], a: [0.0, 5.0], dv: [0.0, 5.0]}
    phases = {}
    for name, t0, tf, umax in (("burn1", 0.0, [0.5, 10.0], 30 * deg), ("coast", [0.5, 20.0], [1.0, 70.0], None),
                               ("burn2", [0.5, 50.0], [1.0, 60.0], 180 * deg)):
        ph = problem.new_phase(name=name)
        if umax is None:     # the coast: no thrust, so no accel state (pycollo needs a control: a dummy one)
            states = [r, th, vr, vt, dv]
            ph.state_variables = states
            ph.control_variables = u1
            ph.state_equations = [vr, vt / r, vt ** 2 / r - 1 / r ** 2, -vr * vt / r, 0]
            ph.bounds.control_variables = [[-1.0, 1.0]]
        else:
            states = [r, th, vr, vt, a, dv]
            ph.state_variables = states
            ph.control_variables = u1
            ph.state_equations = [vr, vt / r, vt ** 2 / r - 1 / r ** 2 + a * sym.sin(u1),
                                  -vr * vt / r + a * sym.cos(u1), a ** 2 / c, a]
            ph.bounds.control_variables = [[-umax, umax]]
        ph.auxiliary_data = {}
        ph.bounds.initial_time = t0
        ph.bounds.final_time = tf
        ph.bounds.state_variables = [bounds[s] for s in states]
        gp = dict(g[name])
        gp["controls"] = {"u1": gp["controls"].get("u1", np.zeros_like(gp["t"]))}
        _guess(ph, gp, [str(s) for s in states], ["u1"])
        phases[name] = ph
    b1, co, b2 = phases["burn1"], phases["coast"], phases["burn2"]
    b1.bounds.initial_state_constraints = {r: 1.0, th: 0.0, vr: 0.0, vt: 1.0, a: FBOR["a0"], dv: 0.0}
    rt = FBOR["r_target"]
    b2.bounds.final_state_constraints = {r: rt, vr: 0.0, vt: math.sqrt(1.0 / rt)}
    E = [b1.final_time_variable - co.initial_time_variable, co.final_time_variable - b2.initial_time_variable]
    for n in ("r", "theta", "vr", "vt", "deltav"):
        E.append(getattr(b1.final_state_variables, n) - getattr(co.initial_state_variables, n))
        E.append(getattr(co.final_state_variables, n) - getattr(b2.initial_state_variables, n))
    E.append(b1.final_state_variables.accel - b2.initial_state_variables.accel)
    n_eq = len(E)
    E += [co.final_time_variable - co.initial_time_variable, b2.final_time_variable - b2.initial_time_variable]
    problem.endpoint_constraints = E
    problem.bounds.endpoint_constraints = [[0.0, 0.0]] * n_eq + [[0.5, 50.0], [0.5, 10.0]]
    problem.objective_function = b2.final_state_variables.deltav
    return list(phases.values()), (lambda sol: float(sol.objective))


def _mesh(phase, rung):
    kind = rung[0]
    if kind == "refine":
        phase.mesh.number_mesh_sections = 10
        phase.mesh.number_mesh_section_nodes = 4
    elif kind == "graded":
        _, n, first, ratio, _ = rung
        sizes = np.asarray(graded_mesh(HYPER["tf"], first, ratio), float)
        phase.mesh.number_mesh_sections = len(sizes)
        phase.mesh.mesh_section_sizes = sizes / sizes.sum()
        phase.mesh.number_mesh_section_nodes = n
    else:
        _, K, n, _ = rung
        phase.mesh.number_mesh_sections = K
        phase.mesh.number_mesh_section_nodes = n


def _describe(rung, n_phases: int) -> str:
    pre = f"{n_phases} phases x " if n_phases > 1 else ""
    quad = (rung[-1] or "lobatto").capitalize()
    if rung[0] == "refine":
        return f"{pre}{quad}, pycollo mesh refinement to {rung[1]:g} from 10 sections x 4 nodes"
    if rung[0] == "graded":
        _, n, first, ratio, _ = rung
        return (f"{quad} {len(graded_mesh(HYPER['tf'], first, ratio))} graded sections (first {first:g}, "
                f"ratio {ratio:g}) x {n} nodes")
    return f"{pre}{quad} {rung[1]} sections x {rung[2]} nodes"


def solve(problem: str, rung: tuple, tol: float = 1e-8) -> dict:
    t0 = time.perf_counter()
    prob = pycollo.OptimalControlProblem(name=problem)
    if problem == "miser3":
        phases, value = _miser3(prob)
    elif problem == "finite-burn-orbit-raise":
        phases, value = _fbor(prob)
    else:
        phase = prob.new_phase(name="A")
        value = SINGLE[problem](phase, prob)
        phase.auxiliary_data = {}
        phases = [phase]
    for ph in phases:
        _mesh(ph, rung)
    s = prob.settings
    s.display_mesh_result_graph = False
    s.display_mesh_result_info = False
    s.display_mesh_refinement_info = False
    s.console_out_progress = False
    s.nlp_tolerance = tol
    if rung[-1]:
        s.quadrature_method = rung[-1]
    if rung[0] == "refine":
        s.mesh_tolerance = rung[1]
        s.max_mesh_iterations = 10
    else:
        s.max_mesh_iterations = 1
        # its post-solve mesh-error pass proposes more nodes than collocation_points_max (default 10)
        # allows and then fails ("'Mesh' object has no attribute 'ocp'"): lift the cap on fixed meshes
        s.collocation_points_max = 20   # its upper limit
    stats: list[dict] = []
    with contextlib.redirect_stdout(io.StringIO()):
        prob.initialise()
        backend = prob._backend
        inner = backend.solve_nlp

        def solve_nlp():            # instrumentation only: IPOPT's stats of every mesh iteration
            res = inner()
            stats.append(dict(backend.nlp_solver.stats()))
            return res
        backend.solve_nlp = solve_nlp
        prob.solve()
    wall = time.perf_counter() - t0
    sol = prob.solution
    last = stats[-1] if stats else {}
    out = {"value": value(sol), "wall_time_s": wall,
           "iterations": int(sum(st.get("iter_count", 0) for st in stats)),
           "n_variables": int(sol.it.num_x), "n_constraints": int(sol.it.num_c),
           "method": _describe(rung, len(phases)) + ", IPOPT",
           "status": "optimal" if last.get("success") else f"failed: {last.get('return_status')}"}
    if rung[0] == "refine":
        out["mesh_iterations"] = len(stats)
        out["method"] += (f" ({len(stats)} meshes, "
                          + ("converged" if getattr(prob, "mesh_tolerance_met", False) else "not converged") + ")")
    return out
