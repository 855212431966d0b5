"""The backend-neutral nonlinear program and the normalised result.

This module is the contract between transcriptions and backends:

* a transcription produces an :class:`NLP` (CasADi SX expressions in scaled
  variables, bounds, initial point, and the scaling used);
* a backend solves it and returns an :class:`NLPResult` whose ``status`` is one
  of :data:`STATUSES`.

Neither side knows about the other.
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

    @property
    def n(self) -> int:
        """Number of variables."""
        return int(self.x.shape[0])

    @property
    def m(self) -> int:
        """Number of constraints."""
        return int(self.g.shape[0])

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
            fun = ca.Function("nlp", [self.x], [self.f, self.g]).expand()
            xs = ca.SX.sym("x", self.n)
            f, g = fun(xs)
            shared["expanded"] = (xs, f, g, {})
        xs, f, g, cache = shared["expanded"]
        out = dataclasses.replace(self, x=xs, f=f, g=g)
        out.__dict__["_structure"] = cache
        return out

    @property
    def derivatives(self) -> dict[str, ca.Function] | None:
        """Exact derivative functions of this NLP in ``x`` (scaled), or None.

        ``f(x)``, ``g(x)``, ``grad_f(x) -> (f, grad_f)``, ``jac_g(x) -> (g, jac_g)``,
        ``hess_lag(x, sigma, lam_g) -> H`` (the full symmetric Hessian of
        ``sigma f + lam_g^T g``) and ``hess_lag_triu`` (its upper triangle, what
        IPOPT takes): what CasADi's AD would give, built from the
        structure of the transcription instead of the expression graph (much
        cheaper to evaluate; see :mod:`transcriptions.structure`).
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
    def functions(self) -> "NLPFunctions":
        """CasADi functions for the objective, constraints and their derivatives (built once
        per structure; shared by the copies of :meth:`with_values`)."""
        shared = self._shared()
        if "functions" not in shared:
            shared["functions"] = NLPFunctions(self)
        return shared["functions"]

    def with_values(self, **values: Any) -> "NLP":
        """A copy with new numerical data and the same structure.

        ``values`` may replace ``lbx, ubx, lbg, ubg, x0, lam_g0, lam_x0`` (scaled units,
        like the fields) and ``meta``; ``x``, ``f``, ``g`` and the scaling stay.  The copy
        shares the derivative functions and the SX expansion, so a backend that builds
        them from the NLP does so once for all copies (prepared re-solves,
        :func:`ocp.prepare`).
        """
        import dataclasses

        allowed = {"lbx", "ubx", "lbg", "ubg", "x0", "lam_g0", "lam_x0", "meta"}
        bad = sorted(set(values) - allowed)
        if bad:
            raise ValueError(f"NLP.with_values: {', '.join(bad)} cannot change (only {', '.join(sorted(allowed))})")
        for k in ("lbx", "ubx", "x0", "lam_x0"):
            if values.get(k) is not None and np.shape(values[k]) != (self.n,):
                raise ValueError(f"NLP.with_values: {k} must have shape ({self.n},), got {np.shape(values[k])}")
        for k in ("lbg", "ubg", "lam_g0"):
            if values.get(k) is not None and np.shape(values[k]) != (self.m,):
                raise ValueError(f"NLP.with_values: {k} must have shape ({self.m},), got {np.shape(values[k])}")
        out = dataclasses.replace(self, **values)
        out.__dict__["_structure"] = self._shared()
        return out

    def same_structure(self, other: "NLP") -> bool:
        """Whether ``other`` is this NLP with other numbers (:meth:`with_values`)."""
        return other._shared() is self._shared()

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
    """Numerical CasADi functions of an :class:`NLP`, for backends that need callbacks.

    All take and return numpy arrays (scaled units).  The Hessian is of the
    Lagrangian ``sigma * f + lam_g^T g`` (lower triangle not assumed: full).
    """

    def __init__(self, nlp: NLP):
        x = nlp.x
        S = ca.MX if isinstance(x, ca.MX) else ca.SX
        lam = S.sym("lam_g", nlp.m)
        sigma = S.sym("sigma")
        self._f = ca.Function("f", [x], [nlp.f])
        self._g = ca.Function("g", [x], [nlp.g])
        d = nlp.derivatives
        if d:      # the transcription's exact derivatives (cheaper than AD of the graph)
            grad = d["grad_f"](x)[1]
            jac = d["jac_g"](x)[1]
            hess = d["hess_lag"](x, sigma, lam)
        else:
            grad = ca.gradient(nlp.f, x)
            jac = ca.jacobian(nlp.g, x)
            hess = ca.hessian(sigma * nlp.f + ca.dot(lam, nlp.g), x)[0]
        self._grad = ca.Function("grad_f", [x], [grad])
        self._jac = ca.Function("jac_g", [x], [jac])
        self._hess = ca.Function("hess_lag", [x, lam, sigma], [hess])
        self.jac_sparsity = jac.sparsity()
        self.hess_sparsity = hess.sparsity()

    def f(self, x: np.ndarray) -> float:
        return float(self._f(x))

    def g(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(self._g(x)).reshape(-1)

    def grad_f(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(self._grad(x)).reshape(-1)

    def jac_g(self, x: np.ndarray):
        """Sparse Jacobian as a ``scipy.sparse.csc_matrix``."""
        return _to_csc(self._jac(x))

    def hess_lag(self, x: np.ndarray, lam_g: np.ndarray, sigma: float = 1.0):
        """Sparse Hessian of the Lagrangian as a ``scipy.sparse.csc_matrix``."""
        return _to_csc(self._hess(x, lam_g, sigma))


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
