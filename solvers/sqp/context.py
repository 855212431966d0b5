"""What the phases of one solve share: the evaluations, the scaled bounds, the KKT matrix and
its factorisation, the wall-time limit, the log and the progress callback.

:class:`Point` is an iterate with everything evaluated at it (one CasADi call,
:meth:`Context.point`); :class:`Stop` ends the solve with a status from anywhere inside a phase.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ocp.nlp import NLP, NLPResult

from .convergence import kkt_error
from .evaluator import Evaluator
from .kkt import KKT
from .linesearch import finite_or_none, l1_violation
from .working_set import WorkingSetSolver


class Stop(Exception):
    """Ends the solve with a status (raised inside a phase, caught by the driver)."""

    def __init__(self, status: str, native: str, message: str):
        super().__init__(message)
        self.status, self.native, self.message = status, native, message


@dataclass
class Point:
    """An iterate and what one evaluation gives at it (rows and multipliers scaled)."""

    x: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
    f: float
    g: np.ndarray
    grad: np.ndarray
    jv: np.ndarray
    hv: np.ndarray


def _row_scaling(jv, j_rows, m, gmax):
    """IPOPT's gradient-based row scaling with threshold ``gmax``: rows whose Jacobian has
    max|entry| above ``gmax`` are multiplied by ``gmax / max|entry|`` (None when no row is)."""
    if gmax <= 0 or m == 0:
        return None
    rmax = np.zeros(m)
    np.maximum.at(rmax, j_rows, np.abs(jv))
    sg = np.maximum(np.where(rmax > gmax, gmax / np.maximum(rmax, 1e-300), 1.0), 1e-8)
    return sg if np.any(sg < 1.0) else None


class Context:
    """Set-up and shared state of one solve (see the module docstring)."""

    def __init__(self, backend, nlp: NLP, progress, t_start: float, built: dict | None = None):
        o = self.o = backend.options
        self.backend, self.nlp, self.progress, self.t_start = backend, nlp, progress, t_start
        self.n, self.m = nlp.n, nlp.m
        self.lbx, self.ubx = np.asarray(nlp.lbx, float), np.asarray(nlp.ubx, float)
        self.lbg, self.ubg = np.asarray(nlp.lbg, float), np.asarray(nlp.ubg, float)
        self.eq_g, self.fixed_x = self.lbg == self.ubg, self.lbx == self.ubx
        self.deadline = None if o["max_wall_time"] is None else t_start + float(o["max_wall_time"])
        self.log: list[str] = []
        self.it = 0
        self.stats: dict = {}
        self.warm = nlp.lam_g0 is not None or nlp.lam_x0 is not None
        self.x = np.clip(np.asarray(nlp.x0, float), self.lbx, self.ubx)
        self.lam_g = None
        self.lam_x = None
        self.ev: Evaluator | None = None
        self.kkt: KKT | None = None
        self.osqp = None
        # what a prepared session built for this structure before (evaluator, KKT, OSQP)
        self.built = {} if built is None else built

    def setup(self) -> Point:
        """Evaluator, row scaling, KKT pattern; the start point evaluated."""
        o, n, m = self.o, self.n, self.m
        nlp = self.nlp
        ev = self.built.get("ev")
        if ev is None:
            ev = self.built["ev"] = Evaluator(nlp, bool(o["expand"]), self.backend.uses_structure(nlp),
                                              compile=lambda functions: self.backend.compiled_plan(nlp, functions))
        self.stats.update(ev.compiled_stats)
        ev.set_row_scaling(None)
        ev.set_parameters(nlp.p_value)
        self.ev = ev
        lam_g = np.zeros(m) if nlp.lam_g0 is None else np.asarray(nlp.lam_g0, float).copy()
        lam_x = np.zeros(n) if nlp.lam_x0 is None else np.asarray(nlp.lam_x0, float).copy()
        x = self.x
        f, g, grad, jv, hv = ev.all(x, lam_g)
        if not finite_or_none(f, g):
            raise Stop("numerical_error", "nan_at_start", "f or g is NaN/inf at the initial point")
        if not (np.all(np.isfinite(grad)) and np.all(np.isfinite(jv))):
            raise Stop("numerical_error", "nan_at_start", "a derivative is NaN/inf at the initial point")
        sg = _row_scaling(jv, ev.j_rows, m, float(o["scale_max_gradient"] or 0.0))
        if sg is not None:
            ev.set_row_scaling(sg)
            self.lbg, self.ubg, g = self.lbg * sg, self.ubg * sg, g * sg
            jv = jv * sg[ev.j_rows]
            lam_g = lam_g / sg
        kkt = self.built.get("kkt")
        if kkt is None:
            kkt = self.built["kkt"] = KKT(n, m, ev.h_rows, ev.h_cols, ev.j_rows, ev.j_cols)
        else:
            kkt.reset()          # the pattern and MUMPS' analysis stay, the solve's state goes
        self.kkt = kkt
        self.osqp = self.built.get("osqp")
        self.wss = WorkingSetSolver(self.kkt)
        self.lam_g, self.lam_x = lam_g, lam_x
        return Point(x, lam_g, lam_x, f, g, grad, jv, hv)

    # -- evaluations ---------------------------------------------------------------------
    def point(self, x: np.ndarray, lam_g: np.ndarray, lam_x: np.ndarray) -> Point:
        """Everything at ``x`` (Hessian with ``lam_g``); a NaN derivative ends the solve."""
        f, g, grad, jv, hv = self.ev.all(x, lam_g)
        if not (np.all(np.isfinite(grad)) and np.all(np.isfinite(jv))):
            raise Stop("numerical_error", "nan_derivative",
                       "a derivative (gradient or Jacobian) is NaN/inf at the accepted iterate")
        return Point(x, lam_g, lam_x, f, g, grad, jv, hv)

    def fg(self, x: np.ndarray):
        """``(f, g)`` at a trial point, None for NaN/inf; checks the wall-time limit."""
        self.check_deadline()
        f, g = self.ev.fg(x)
        return (f, g) if finite_or_none(f, g) else None

    def theta(self, g: np.ndarray) -> float:
        return l1_violation(g, self.lbg, self.ubg)

    def kkt_error(self, p: Point):
        return kkt_error(p.x, p.g, p.grad, self.kkt.jac_t_times(p.jv, p.lam_g), p.lam_g, p.lam_x,
                         self.lbx, self.ubx, self.lbg, self.ubg)

    def clip(self, v: np.ndarray) -> np.ndarray:
        return np.minimum(np.maximum(v, self.lbx), self.ubx)

    def check_deadline(self) -> None:
        from .deadline import check_deadline

        check_deadline(self.deadline)

    def out_of_time(self) -> bool:
        return self.deadline is not None and time.perf_counter() > self.deadline

    # -- reporting -----------------------------------------------------------------------
    def accepted(self, p: Point, line: str, prim: float, extras: dict) -> None:
        """Record an accepted iterate: the log line, ``print_level``, the progress callback."""
        self.it += 1
        self.x, self.lam_g, self.lam_x = p.x, p.lam_g, p.lam_x
        self.log.append(f"{self.it:4d} {line}")
        if int(self.o["print_level"]) > 0:
            print(self.log[-1])
        if self.progress is not None:
            self.progress(self.it, p.f * self.nlp.f_scale, prim, extras)

    def result(self, status: str, message: str, native: str) -> NLPResult:
        nlp = self.nlp
        lam_g, lam_x = self.lam_g, self.lam_x
        sg = None if self.ev is None else self.ev.sg
        if lam_g is not None and sg is not None:
            lam_g = lam_g * sg                # multipliers of the NLP's (unscaled) rows
        try:
            f, g = self.ev.fg_raw(self.x)
        except Exception:  # noqa: BLE001 - no evaluator (failure before set-up)
            f, g = math.nan, np.full(nlp.m, math.nan)
        stats = dict(self.stats)
        if self.kkt is not None:
            stats["factorizations"] = int(self.kkt.factorizations)
        if self.ev is not None:
            stats["evaluations"] = dict(self.ev.evaluations)
        if self.osqp is not None:
            stats["qp_iterations"] = int(self.osqp.iterations)
        stats.setdefault("qp_iterations", 0)
        return NLPResult(x=np.asarray(self.x, float), f=float(f), g=np.asarray(g, float), status=status,
                         message=message, native_status=native, lam_g=lam_g, lam_x=lam_x,
                         iterations=int(self.it), solve_time=time.perf_counter() - self.t_start,
                         backend=self.backend.name, log="\n".join(self.log), stats=stats)
