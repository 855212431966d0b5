"""The integrators of multiple shooting: one interval's flow as a CasADi function.

On interval ``k`` of the mesh (normalised times ``tau_a = b_k``, ``tau_b = b_{k+1}``) the
time is ``t = t_a + h s`` with ``s`` in [0, 1], ``h = (t_f - t_0)(tau_b - tau_a)/2`` and
``t_a = t_0 + (t_f - t_0)(tau_a + 1)/2``; the controls are ``u(s) = u_a`` (constant) or
``u_a + s (u_b - u_a)`` (linear), a varying :class:`ocp.Parameter` is linear between its
values at the two ends (as :func:`ocp.parameters.bind_model` makes it after the solve).  The
states and the quadratures (the running cost, then the integrands of the integral
constraints) obey::

    dx/ds = h f(x, u(s), t, p),     dq/ds = h [L(x, u(s), t, p); q(x, u(s), t, p)],   q(0) = 0

and a DAE's algebraic states ``z`` (``model.nz > 0``) the algebraic equations
``0 = a(x, u(s), t, p, z)`` as well (every function then of ``(x, u, t, p, z)``).
:func:`interval_function` makes one function of one column ``z`` (:func:`argument_rows`)::

    z = [x_a, u_a, (u_b), p_decision, p_static, v_a, v_b, t_0, t_f, tau_a, tau_b, (z_a)]  ->  [x(1); q(1)]

``z_a`` (a DAE's only) is the algebraic states' start, IDAS's guess of the consistent values
(it computes them from ``x_a`` itself, so ``x(1)`` does not depend on ``z_a``).  The same
function over a part of an interval is the function at other ``tau_b``, ``u_b`` and ``v_b``
(a measurement between two boundaries: :mod:`transcriptions.shooting_measurements`).

``"rk4"``: ``steps`` classical Runge-Kutta steps, an SX function (exact derivatives from the
NLP's structure, :mod:`transcriptions.structure`); ``"cvodes"`` (BDF, adaptive) for an ODE and
``"idas"`` for a DAE: the SUNDIALS integrators of :func:`casadi.integrator`, MX functions whose
derivatives are the integrators' forward and adjoint sensitivities.  :func:`sample_function`
gives the states (and a DAE's algebraic states) at points ``0 < s_j <= 1`` of an interval
(the solution's polynomials).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ocp.model import ProblemModel

#: the integrators a multiple-shooting transcription takes
INTEGRATORS = ("rk4", "cvodes", "idas")
#: the SUNDIALS integrators
SUNDIALS = ("cvodes", "idas")


@dataclass(frozen=True)
class IntegratorSpec:
    """How an interval is integrated: ``integrator`` (:data:`INTEGRATORS`), ``steps`` (rk4),
    ``linear`` controls, SUNDIALS ``rtol``/``atol``."""

    integrator: str
    steps: int
    linear: bool
    rtol: float
    atol: float

    @property
    def expandable(self) -> bool:
        """Whether the interval function is SX (rk4): the structure's exact derivatives apply."""
        return self.integrator not in SUNDIALS


def quadratures(model: ProblemModel) -> int:
    """The number of quadrature states: the running cost (if any), then the integrands."""
    return int(model.running_cost is not None) + (model.n_integral if model.integral is not None else 0)


def argument_rows(model: ProblemModel, linear: bool) -> dict[str, slice]:
    """Where each part of the interval function's argument ``z`` sits (see the module docstring)."""
    nx, nu = model.nx, model.nu
    sizes = [("x", nx), ("ua", nu), ("ub", nu if linear else 0), ("p", model.np_ + model.n_static),
             ("va", model.n_varying), ("vb", model.n_varying), ("t0", 1), ("tf", 1), ("ta", 1), ("tb", 1),
             ("za", model.nz)]
    out, at = {}, 0
    for name, size in sizes:
        out[name] = slice(at, at + size)
        at += size
    out["all"] = slice(0, at)
    return out


def right_hand_side(model: ProblemModel, linear: bool) -> ca.Function:
    """``(x, w, s) -> (dx/ds, dq/ds)`` with ``w = z[nx:]`` (the interval's parameters); a DAE's
    ``(x, w, s, z) -> (dx/ds, dq/ds, a)`` with ``w`` the rows between ``x`` and ``z_a``."""
    rows = argument_rows(model, linear)
    nx, na = model.nx, model.nz
    x = ca.SX.sym("x", nx)
    w = ca.SX.sym("w", rows["all"].stop - nx - na)
    s = ca.SX.sym("s")
    alg = (ca.SX.sym("z", na),) if na else ()

    def part(name):
        sl = rows[name]
        return w[sl.start - nx:sl.stop - nx]
    ua, ub = part("ua"), part("ub")
    u = ua + s * (ub - ua) if linear else ua
    va, vb = part("va"), part("vb")
    p = ca.vertcat(part("p"), va + s * (vb - va))
    t0, tf, ta, tb = part("t0"), part("tf"), part("ta"), part("tb")
    h = (tf - t0) * (tb - ta) * 0.5
    t = t0 + (tf - t0) * (ta + 1.0) * 0.5 + h * s
    dq = []
    if model.running_cost is not None:
        dq.append(h * model.running_cost(x, u, t, p, *alg))
    if model.integral is not None:
        dq.append(h * model.integral(x, u, t, p, *alg))
    outs = [h * model.dynamics(x, u, t, p, *alg), ca.vertcat(*dq)]
    if na:
        outs.append(model.algebraic(x, u, t, p, *alg))
    return ca.Function("shooting_rhs", [x, w, s, *alg], outs)


def rk4(rhs: ca.Function, x, w, span, steps: int, nq: int):
    """``steps`` classical Runge-Kutta steps of ``rhs`` over ``s`` in [0, span]: (x, q) at the end."""
    d = span / steps
    q = ca.SX.zeros(nq)
    for i in range(steps):
        s = i * d
        k1, q1 = rhs(x, w, s)
        k2, q2 = rhs(x + 0.5 * d * k1, w, s + 0.5 * d)
        k3, q3 = rhs(x + 0.5 * d * k2, w, s + 0.5 * d)
        k4, q4 = rhs(x + d * k3, w, s + d)
        x = x + d / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        q = q + d / 6.0 * (q1 + 2.0 * q2 + 2.0 * q3 + q4)
    return x, q


def sundials(model: ProblemModel, spec: IntegratorSpec, grid) -> ca.Function:
    """The CVODES integrator of the interval ODE, or IDAS's of the interval DAE, on ``s`` in
    [0, grid] (a number or the increasing output times)."""
    rhs = right_hand_side(model, spec.linear)
    syms = [ca.SX.sym(rhs.name_in(i), rhs.sparsity_in(i)) for i in range(rhs.n_in())]
    x, w, s = syms[:3]
    outs = rhs(*syms)
    dae = {"x": x, "p": w, "t": s, "ode": outs[0]}
    dq = outs[1]
    if dq.numel():
        dae["quad"] = dq
    if model.nz:
        dae["z"], dae["alg"] = syms[3], outs[2]
    # the quadratures (the running cost, the integrands) take part in the step-size control
    opts = {"abstol": spec.atol, "reltol": spec.rtol, "max_num_steps": 100_000, "quad_err_con": bool(dq.numel())}
    return ca.integrator(f"shooting_{spec.integrator}", spec.integrator, dae, 0.0, grid, opts)


def integrator_call(F: ca.Function, model: ProblemModel, z: ca.MX) -> dict:
    """``F``'s outputs from one interval argument ``z`` (a DAE's ``z_a`` as the algebraic start)."""
    nx, na = model.nx, model.nz
    if na:
        return F(x0=z[:nx], p=z[nx:z.numel() - na], z0=z[z.numel() - na:])
    return F(x0=z[:nx], p=z[nx:])


def interval_function(model: ProblemModel, spec: IntegratorSpec) -> ca.Function:
    """``z -> [x(1); q(1)]`` of one interval (see the module docstring)."""
    nx, nq = model.nx, quadratures(model)
    nz = argument_rows(model, spec.linear)["all"].stop
    if spec.expandable:
        z = ca.SX.sym("z", nz)
        x, q = rk4(right_hand_side(model, spec.linear), z[:nx], z[nx:], 1.0, spec.steps, nq)
        return ca.Function("shooting_interval", [z], [ca.vertcat(x, q)])
    F = sundials(model, spec, 1.0)
    z = ca.MX.sym("z", nz)
    r = integrator_call(F, model, z)
    return ca.Function("shooting_interval", [z], [ca.vertcat(r["xf"], r["qf"]) if nq else r["xf"]])


def sample_function(model: ProblemModel, spec: IntegratorSpec, s: np.ndarray) -> ca.Function:
    """``z -> X`` (nx x len(s)): the states at the interval's points ``0 < s_j <= 1``, integrated
    as the NLP integrates (rk4: ``steps`` steps over [0, s_j]; SUNDIALS: one run with output
    times); a DAE's ``z -> [X; Z]`` ((nx + nz) x len(s)), the algebraic states IDAS reaches there."""
    nx, nq = model.nx, quadratures(model)
    nz = argument_rows(model, spec.linear)["all"].stop
    if spec.expandable:
        z = ca.SX.sym("z", nz)
        rhs = right_hand_side(model, spec.linear)
        cols = [rk4(rhs, z[:nx], z[nx:], float(sj), spec.steps, nq)[0] for sj in s]
        return ca.Function("shooting_samples", [z], [ca.horzcat(*cols)])
    F = sundials(model, spec, [float(sj) for sj in s])
    z = ca.MX.sym("z", nz)
    r = integrator_call(F, model, z)
    return ca.Function("shooting_samples", [z], [ca.vertcat(r["xf"], r["zf"]) if model.nz else r["xf"]])


def state_jacobian(fun: ca.Function, nx: int) -> ca.Function:
    """``z -> d fun / d x`` (the first ``nx`` entries of ``z``): for the costate at ``t0``."""
    z = (ca.SX if fun.is_a("SXFunction") else ca.MX).sym("z", fun.size1_in(0))
    return ca.Function("shooting_state_jacobian", [z], [ca.jacobian(fun(z), z)[:, :nx]])
