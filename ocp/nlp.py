"""The backend-neutral nonlinear program and the normalised result.

This module is the contract between transcriptions and backends:

* a transcription produces an :class:`NLP`: ``min f(x, p) s.t. lbg <= g(x, p) <= ubg,
  lbx <= x <= ubx`` as CasADi expressions in the scaled variables ``x`` and the
  parameters ``p`` (values that are not optimised: :class:`ocp.Parameter`), with bounds,
  an initial point, the parameter values ``p_value`` and the scaling used;
* a backend solves it for the given ``p_value`` and returns an :class:`NLPResult` whose
  ``status`` is one of :data:`STATUSES`.

``p`` is an input, never a variable: :meth:`NLP.with_values` makes a copy with other numbers
(bounds, start, multipliers, parameter values) and the same expressions, so a prepared
backend re-solves it without rebuilding anything.  A backend that declares
``handles_parameters`` reads ``p_value`` itself (IPOPT: ``nlpsol``'s ``p``); for one that
does not, :meth:`NLP.with_parameters_substituted` gives the parameter-free NLP of the values.
``nlp.functions`` (and :attr:`NLP.derivatives`, :meth:`NLP.expanded`) are evaluated at the
NLP's own ``p_value``.  Neither side knows about the other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import casadi as ca
import numpy as np

#: The fixed set of normalised statuses every backend maps onto.
STATUSES = (
    "optimal",          # converged to the requested tolerance
    "acceptable",       # converged to a looser, "acceptable" tolerance
    "infeasible",       # the solver detected (local) infeasibility
    "unbounded",        # the objective diverged
    "max_iterations",   # iteration limit reached
    "max_time",         # time limit reached
    "interrupted",      # stopped by the user (Ctrl-C, callback)
    "numerical_error",  # NaN/inf, restoration failure, line-search failure, singular systems
    "error",            # anything else: the backend failed
    "not_converged",    # stopped at a point the backend calls acceptable whose final KKT residuals
                        # exceed the documented factor of the requested tolerance (IPOPT:
                        # solvers.ipopt.ACCEPTABLE_FACTOR)
    "mesh_not_converged",  # mesh refinement stopped at a cap (mesh iterations, intervals, nodes)
                           # with interval errors above the mesh tolerance; the last solved mesh
)
SUCCESS_STATUSES = ("optimal", "acceptable")

#: Progress callback: (iteration, objective, infeasibility, extras) -> None.
ProgressCallback = Callable[[int, float, float, dict], None]


@dataclass
class NLP:
    """min f(x) s.t. lbg <= g(x) <= ubg, lbx <= x <= ubx, in scaled variables.

    Attributes
    ----------
    x : casadi.MX or casadi.SX
        Decision vector (scaled), a column symbol.
    f : casadi.MX or casadi.SX
        Objective (scaled by ``f_scale``).
    g : casadi.MX or casadi.SX
        Constraint vector (each row divided by ``g_scale``).  The built-in
        transcriptions build an MX skeleton around SX functions of the problem;
        :meth:`NLP.expanded` gives the all-SX version for backends that walk
        the expression graph.
    lbx, ubx, lbg, ubg, x0 : numpy.ndarray
        Bounds and initial point, in scaled units.
    x_scale, g_scale : numpy.ndarray
        Physical = scale * scaled, for variables; scaled = physical / scale
        for constraint rows.
    f_scale : float
        Objective scaled = physical / f_scale.
    equality : numpy.ndarray of bool
        Rows with lbg == ubg.
    labels : list of str, optional
        Human-readable names of the variables (debugging, error messages).
    g_labels : list of str, optional
        Human-readable names of the constraint rows.
    p : casadi.MX or casadi.SX
        The parameters (a column symbol, empty when the problem has none): inputs of ``f``
        and ``g`` that are not optimised.
    p_value : numpy.ndarray
        Their values for this NLP (physical units; ``p`` is never scaled).
    """

    x: ca.SX
    f: ca.SX
    g: ca.SX
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    x0: np.ndarray
    x_scale: np.ndarray
    g_scale: np.ndarray
    f_scale: float = 1.0
    labels: list[str] | None = None
    g_labels: list[str] | None = None
    lam_g0: np.ndarray | None = None
    lam_x0: np.ndarray | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    #: () -> exact derivative functions (see :attr:`derivatives`), from a transcription that
    #: knows its NLP's structure; None: derivatives by CasADi's AD of ``f`` and ``g``
    derivative_functions: Callable[[], dict] | None = None
    p: Any = None
    p_value: np.ndarray | None = None

    def __post_init__(self):
        if self.p is None:
            self.p = (ca.MX if isinstance(self.x, ca.MX) else ca.SX).sym("p", 0)
        self.p_value = np.zeros(self.n_p) if self.p_value is None else np.asarray(self.p_value, float).reshape(-1)
        if self.p_value.shape != (self.n_p,):
            raise ValueError(f"NLP: p_value has {self.p_value.size} entries, p has {self.n_p}")

    @property
    def n(self) -> int:
        """Number of variables."""
        return int(self.x.shape[0])

    @property
    def m(self) -> int:
        """Number of constraints."""
        return int(self.g.shape[0])

    @property
    def n_p(self) -> int:
        """Number of parameter entries (0: the NLP has no parameters)."""
        return int(self.p.shape[0])

    @property
    def equality(self) -> np.ndarray:
        return np.asarray(self.lbg == self.ubg)

    def expanded(self) -> "NLP":
        """The same NLP with ``x``, ``f``, ``g`` as SX (the MX graph expanded).

        The expansion is built once per structure: copies made by :meth:`with_values`
        share it (and its derivative functions).
        """
        if isinstance(self.x, ca.SX):
            return self
        import dataclasses

        shared = self._shared()
        if "expanded" not in shared:
            fun = ca.Function("nlp", [self.x, self.p], [self.f, self.g]).expand()
            xs, ps = ca.SX.sym("x", self.n), ca.SX.sym("p", self.n_p)
            f, g = fun(xs, ps)
            shared["expanded"] = (xs, ps, f, g, {})
        xs, ps, f, g, cache = shared["expanded"]
        out = dataclasses.replace(self, x=xs, p=ps, f=f, g=g)
        out.__dict__["_structure"] = cache
        return out

    @property
    def derivatives(self) -> dict[str, ca.Function] | None:
        """Exact derivative functions of this NLP in ``x`` (scaled), or None.

        ``f(x, p)``, ``g(x, p)``, ``grad_f(x, p) -> (f, grad_f)``, ``jac_g(x, p) -> (g, jac_g)``,
        ``hess_lag(x, sigma, lam_g, p) -> H`` (the full symmetric Hessian of
        ``sigma f + lam_g^T g``) and ``hess_lag_triu`` (its upper triangle, what
        IPOPT takes): what CasADi's AD would give, built from the
        structure of the transcription instead of the expression graph (much
        cheaper to evaluate; see :mod:`transcriptions.structure`).  ``p`` is the last
        input (the parameter values, :attr:`p_value`).
        """
        if self.derivative_functions is None:
            return None
        shared = self._shared()
        if "derivatives" not in shared:
            shared["derivatives"] = self.derivative_functions()
        return shared["derivatives"]

    # -- derivative functions (built lazily, cached) --------------------------------------
    def _shared(self) -> dict:
        """The cache of everything that depends on the structure (x, f, g) only."""
        return self.__dict__.setdefault("_structure", {})

    @property
    def functions(self) -> "BoundFunctions":
        """The objective, constraints and their derivatives as numerical functions of ``x`` at
        this NLP's parameter values (:class:`BoundFunctions`; the CasADi functions of ``(x, p)``,
        :class:`NLPFunctions`, are built once per structure and shared by the copies of
        :meth:`with_values`)."""
        shared = self._shared()
        if "functions" not in shared:
            shared["functions"] = NLPFunctions(self)
        return BoundFunctions(shared["functions"], self.p_value)

    def with_values(self, **values: Any) -> "NLP":
        """A copy with new numerical data and the same structure.

        ``values`` may replace ``lbx, ubx, lbg, ubg, x0, lam_g0, lam_x0`` (scaled units,
        like the fields), ``p_value`` (the parameter values) and ``meta``; ``x``, ``p``,
        ``f``, ``g`` and the scaling stay.  The copy shares the derivative functions and the
        SX expansion, so a backend that builds them from the NLP does so once for all copies
        (prepared re-solves, :func:`ocp.prepare`).
        """
        import dataclasses

        allowed = {"lbx", "ubx", "lbg", "ubg", "x0", "lam_g0", "lam_x0", "meta", "p_value"}
        bad = sorted(set(values) - allowed)
        if bad:
            raise ValueError(f"NLP.with_values: {', '.join(bad)} cannot change (only {', '.join(sorted(allowed))})")
        for k in ("lbx", "ubx", "x0", "lam_x0"):
            if values.get(k) is not None and np.shape(values[k]) != (self.n,):
                raise ValueError(f"NLP.with_values: {k} must have shape ({self.n},), got {np.shape(values[k])}")
        for k in ("lbg", "ubg", "lam_g0"):
            if values.get(k) is not None and np.shape(values[k]) != (self.m,):
                raise ValueError(f"NLP.with_values: {k} must have shape ({self.m},), got {np.shape(values[k])}")
        if values.get("p_value") is not None and np.size(values["p_value"]) != self.n_p:
            raise ValueError(f"NLP.with_values: p_value must have {self.n_p} entries, got {np.size(values['p_value'])}")
        out = dataclasses.replace(self, **values)
        out.__dict__["_structure"] = self._shared()
        return out

    def same_structure(self, other: "NLP") -> bool:
        """Whether ``other`` is this NLP with other numbers (:meth:`with_values`)."""
        return other._shared() is self._shared()

    def with_parameters_substituted(self) -> "NLP":
        """The NLP without parameters: ``p`` replaced by :attr:`p_value` in ``f`` and ``g``
        (a new structure; for a backend that does not declare ``handles_parameters``)."""
        import dataclasses

        if not self.n_p:
            return self
        value = ca.DM(self.p_value)
        f, g = ca.substitute([self.f, self.g], [self.p], [value])
        derivatives = None
        if self.derivative_functions is not None:
            def derivatives():
                return bind_parameters(self.derivatives, value)
        out = dataclasses.replace(self, f=f, g=g, p=None, p_value=None, derivative_functions=derivatives)
        out.__dict__["_structure"] = {}
        return out

    # -- scaling -------------------------------------------------------------------------
    def unscale_x(self, xs: np.ndarray) -> np.ndarray:
        return np.asarray(xs, float) * self.x_scale

    def scale_x(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x, float) / self.x_scale

    def unscale_multipliers(self, lam_g: np.ndarray | None, lam_x: np.ndarray | None):
        """Multipliers of the physical (unscaled) problem with the physical objective."""
        lg = None if lam_g is None else np.asarray(lam_g, float) * self.f_scale / self.g_scale
        lx = None if lam_x is None else np.asarray(lam_x, float) * self.f_scale / self.x_scale
        return lg, lx

    def violation(self, xs: np.ndarray, g: np.ndarray | None = None) -> float:
        """Largest bound or constraint violation at the scaled point ``xs`` (scaled units)."""
        xs = np.asarray(xs, float)
        if g is None:
            g = self.functions.g(xs)
        vx = np.maximum(0.0, np.maximum(self.lbx - xs, xs - self.ubx))
        vg = np.maximum(0.0, np.maximum(self.lbg - g, g - self.ubg))
        parts = [a.max() for a in (vx, vg) if a.size]
        return float(max(parts)) if parts else 0.0


class NLPFunctions:
    """CasADi functions of ``(x, p)`` for the objective, constraints and their derivatives (built
    once per structure); :class:`BoundFunctions` evaluates them at given parameter values.

    The Hessian is of the Lagrangian ``sigma * f + lam_g^T g`` (lower triangle not assumed: full).
    """

    def __init__(self, nlp: NLP):
        x, p = nlp.x, nlp.p
        S = ca.MX if isinstance(x, ca.MX) else ca.SX
        lam = S.sym("lam_g", nlp.m)
        sigma = S.sym("sigma")
        self._f = ca.Function("f", [x, p], [nlp.f])
        self._g = ca.Function("g", [x, p], [nlp.g])
        d = nlp.derivatives
        if d:      # the transcription's exact derivatives (cheaper than AD of the graph)
            grad = d["grad_f"](x, p)[1]
            jac = d["jac_g"](x, p)[1]
            hess = d["hess_lag"](x, sigma, lam, p)
        else:
            grad = ca.gradient(nlp.f, x)
            jac = ca.jacobian(nlp.g, x)
            hess = ca.hessian(sigma * nlp.f + ca.dot(lam, nlp.g), x)[0]
        self._grad = ca.Function("grad_f", [x, p], [grad])
        self._jac = ca.Function("jac_g", [x, p], [jac])
        self._hess = ca.Function("hess_lag", [x, lam, sigma, p], [hess])
        self.jac_sparsity = jac.sparsity()
        self.hess_sparsity = hess.sparsity()
        self._expressions = (x, p, lam, nlp.f, nlp.g)
        self._parameter_derivatives = None

    def parameter_derivatives(self) -> ca.Function:
        """``(x, lam_g, p, dp) -> (d grad_x L, dg, df)``: the changes of the Lagrangian's gradient
        ``grad_x (f + lam_g^T g)``, of ``g`` and of ``f`` along the parameter direction ``dp``
        (forward over reverse AD of the expressions; built on first use, once per structure)."""
        if self._parameter_derivatives is None:
            x, p, lam, f, g = self._expressions
            S = ca.MX if isinstance(x, ca.MX) else ca.SX
            dp = S.sym("dp", p.shape[0])
            grad_lag = ca.gradient(f + ca.dot(lam, g), x)
            self._parameter_derivatives = ca.Function(
                "parameter_derivatives", [x, lam, p, dp],
                [ca.jtimes(grad_lag, p, dp), ca.jtimes(g, p, dp), ca.jtimes(f, p, dp)])
        return self._parameter_derivatives


class BoundFunctions:
    """Numerical functions of the NLP at fixed parameter values ``p`` (numpy in and out,
    scaled units): what a backend that works with callbacks evaluates."""

    def __init__(self, functions: NLPFunctions, p: np.ndarray):
        self.raw = functions
        self.p = np.asarray(p, float)
        self.jac_sparsity = functions.jac_sparsity
        self.hess_sparsity = functions.hess_sparsity

    def f(self, x: np.ndarray) -> float:
        return float(self.raw._f(x, self.p))

    def g(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(self.raw._g(x, self.p)).reshape(-1)

    def grad_f(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(self.raw._grad(x, self.p)).reshape(-1)

    def jac_g(self, x: np.ndarray):
        """Sparse Jacobian as a ``scipy.sparse.csc_matrix``."""
        return _to_csc(self.raw._jac(x, self.p))

    def hess_lag(self, x: np.ndarray, lam_g: np.ndarray, sigma: float = 1.0):
        """Sparse Hessian of the Lagrangian as a ``scipy.sparse.csc_matrix``."""
        return _to_csc(self.raw._hess(x, lam_g, sigma, self.p))

    def parameter_derivatives(self, x: np.ndarray, lam_g: np.ndarray, dp: np.ndarray):
        """``(d grad_x L, dg, df)`` along the parameter direction ``dp`` at these parameter values
        (:meth:`NLPFunctions.parameter_derivatives`; numpy arrays and a float)."""
        dl, dg, df = self.raw.parameter_derivatives()(x, lam_g, self.p, dp)
        return np.asarray(dl).reshape(-1), np.asarray(dg).reshape(-1), float(df)


def bind_parameters(functions: dict[str, ca.Function], value) -> dict[str, ca.Function]:
    """Derivative functions of ``(..., p)`` (:attr:`NLP.derivatives`) with ``p`` fixed to ``value``
    (their last input an empty ``p``)."""
    out = {}
    for name, fun in functions.items():
        args = [ca.MX.sym(fun.name_in(i), fun.sparsity_in(i)) for i in range(fun.n_in() - 1)]
        out[name] = ca.Function(name, args + [ca.MX.sym("p", 0)], fun.call(args + [value]))
    return out


def _to_csc(dm: ca.DM):
    import scipy.sparse as sp

    sparsity = dm.sparsity()
    rows, cols = sparsity.shape
    colind = np.asarray(sparsity.colind(), dtype=np.int64)
    row = np.asarray(sparsity.row(), dtype=np.int64)
    data = np.asarray(dm.nonzeros(), dtype=float)
    return sp.csc_matrix((data, row, colind), shape=(rows, cols))


@dataclass
class NLPResult:
    """The normalised result of a backend (scaled units, as the NLP).

    Attributes
    ----------
    x : numpy.ndarray
        Last (or best) iterate; always present, also on failure.
    f : float
        Objective at ``x`` (scaled).
    g : numpy.ndarray
        Constraints at ``x`` (scaled).
    lam_g, lam_x : numpy.ndarray or None
        Multipliers of the constraints and of the bounds (``None`` if the
        backend gives none).  Sign convention: the Lagrangian is
        ``f + lam_g^T g + lam_x^T x`` (as CasADi / IPOPT).
    status : str
        One of :data:`STATUSES`.
    message : str
        Human-readable message (the native status text).
    native_status : Any
        The backend's own code.
    iterations : int
    solve_time : float
        Wall time in the backend, seconds.
    """

    x: np.ndarray
    f: float
    g: np.ndarray
    status: str
    message: str = ""
    native_status: Any = None
    lam_g: np.ndarray | None = None
    lam_x: np.ndarray | None = None
    iterations: int = 0
    solve_time: float = 0.0
    backend: str = ""
    log: str = ""
    stats: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        if self.status not in STATUSES:
            raise ValueError(f"status {self.status!r} is not one of {STATUSES}")

    @property
    def success(self) -> bool:
        return self.status in SUCCESS_STATUSES


def finite_or_nan(value: float) -> float:
    """``value`` as a float, NaN if it is not a finite number."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return math.nan
    return v if math.isfinite(v) else math.nan
