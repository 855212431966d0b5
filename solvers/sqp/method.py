"""ocpkit's own SQP method (backend ``"sqp"``): the backend class, its options, and the driver
that runs the phases of a solve.

Phases (``bounds``):

* ``"auto"`` (default): an interior-point start (:mod:`solvers.sqp.interior`) with the
  crossover to the active-set SQP (:mod:`solvers.sqp.active_set`) once the barrier's active set
  gives an exact QP step; a warm start (start multipliers given) starts the barrier as IPOPT's
  warm start does (the multipliers, ``mu = warm_mu``, bound push ``warm_push``) and falls back to
  the cold start from the last iterate when its line search fails; when the barrier's line
  search fails, the active-set phase (with its least-squares relaxation and infeasibility test)
  takes over.
* ``"active-set"``: the active-set SQP from the start (OSQP proposes the active set when the
  working-set rounds do not settle).
* ``"barrier"``: the interior-point phase without the crossover (whatever ``crossover_mu``);
  a failed line search hands over to the active-set phase as in ``"auto"`` (its infeasibility
  test).

All phases share one fixed-pattern KKT matrix and its MUMPS factorisation
(:mod:`solvers.sqp.kkt`, :mod:`solvers.sqp.mumps`), the CasADi evaluations
(:mod:`solvers.sqp.evaluator`) and the filter line search (:mod:`solvers.sqp.linesearch`).
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

from ocp.nlp import NLP, NLPResult, ProgressCallback

from ..base import Backend, uses_structure
from ..threads import blas_threads

if TYPE_CHECKING:
    from .rti import RealTimeIteration


class Sqp(Backend):
    """Sequential quadratic programming on one inertia-revealing factorisation per step.

    Options
    -------
    tol : float
        Scaled KKT tolerance (default 1e-8).
    acceptable_tol : float
        KKT error accepted when the line search cannot make progress (default 1e-6).
    max_iter : int
        Iteration limit over all phases (default 500).
    max_wall_time : float or None
        Wall-time limit in seconds, also checked inside an iteration.
    bounds : {"auto", "active-set", "barrier"}
        The phases of a solve (module docstring of :mod:`solvers.sqp.method`; default "auto").
    crossover_mu : float
        Barrier parameter below which ``"auto"`` tries the active-set step (default 1e-3).
    mu_init : float
        Initial barrier parameter (default 0.1).
    mu_strategy : {"adaptive", "monotone"}
        Barrier parameter update (:class:`solvers.sqp.interior.MuRule`; default "adaptive").
    warm_mu_strategy : {"adaptive", "monotone"}
        The same for a warm start (default "adaptive", as IPOPT's warm start; measured with
        ``benchmarks/sqp_warm_start.py --library``, docs/backends.md: over 11 warm-started
        re-solve cases 287 iterations against IPOPT's 289, time ratio 1.02 geometric mean,
        against 352 and 1.11 with "monotone"; "monotone" is better on the quadrotor's
        mesh-refinement sequence, 109 against 151 iterations, and its prepared replans, 340
        against 413).
    warm_mu, warm_push : float
        Initial barrier parameter (1e-6) and bound push (1e-9) of a warm start, IPOPT's.
    globalization : {"filter", "merit"}
        Line search of the active-set phase: filter (Waechter & Biegler, default) or Armijo on
        the l1 merit function.  The interior-point phase always uses the filter.
    soc : bool
        Second-order correction when the full step is rejected (default True).
    qp_rounds : int
        Working-set rounds per QP before OSQP is asked for the active set (default 10).
    qp_max_iter : int
        OSQP iterations per QP step (default 400).
    lm_init, lm_decrease : float
        Levenberg-Marquardt term of the active-set phase after an OSQP step (default 1e-2) and
        its factor after a full step (default 0.1).
    scale_max_gradient : float
        Gradient-based row scaling as IPOPT's: a row whose Jacobian at the start has
        max|entry| above this is scaled down to it (default 1000; 0 = off).
    expand : bool
        Build the derivative functions on the SX-expanded NLP (slower set-up, faster
        evaluation; default False; with the structure, not used).
    derivatives : {"auto", "structure", "ad"}
        Where the gradient, Jacobian and Hessian come from, as for IPOPT: the transcription's
        exact structured derivatives (:attr:`ocp.NLP.derivatives`) or CasADi's AD of the
        NLP's graph; ``"auto"`` (default): the structure from
        :data:`solvers.base.STRUCTURE_MIN_VARIABLES` variables on.
    nan_limit : int
        Stop with ``numerical_error`` after this many consecutive iterations whose line search
        met NaN/inf (default 8).
    print_level : int
        0 silent, 1 one line per iteration.
    rti_hessian : {"exact", "gauss-newton"}
        The Hessian of the real-time iteration (:meth:`real_time_iteration`,
        :mod:`solvers.sqp.rti`): the Lagrangian's, or the objective's alone (default "exact").
    compiled, compiler, compile_flags
        Compiled derivatives, as for IPOPT (:class:`solvers.ipopt.Ipopt`, :mod:`solvers.compiled`):
        the evaluator's structured functions (f and g; f, g, gradient and Jacobian; the
        Lagrangian Hessian) compiled to C once and cached on disk (default False; ``"auto"``
        where a C compiler is found; ``True`` without one raises :class:`ocp.MethodOptionError`).
        The real-time iteration does not compile its functions.
    """

    name = "sqp"
    needs_hessian = True
    handles_bounds = True
    returns_multipliers = True
    time_limit_option = "max_wall_time"
    handles_parameters = True
    option_defaults = {"tol": 1e-8, "acceptable_tol": 1e-6, "max_iter": 500, "max_wall_time": None,
                       "bounds": "auto", "crossover_mu": 0.0, "mu_init": 0.1, "warm_mu": 1e-6, "warm_push": 1e-9, "mu_strategy": "adaptive", "warm_mu_strategy": "adaptive", "globalization": "filter",
                       "soc": True, "qp_rounds": 10, "qp_max_iter": 400, "lm_init": 1e-2, "lm_decrease": 0.1,
                       "scale_max_gradient": 1000.0, "expand": False, "derivatives": "auto", "nan_limit": 8, "print_level": 0,
                       "rti_hessian": "exact", "compiled": False, "compiler": None, "compile_flags": None}
    option_texts = {"compiled": ("auto",)}

    #: options with a fixed set of values
    option_choices = {"globalization": ("filter", "merit"), "bounds": ("auto", "active-set", "barrier"),
                      "mu_strategy": ("adaptive", "monotone"), "warm_mu_strategy": ("adaptive", "monotone"),
                      "derivatives": ("auto", "structure", "ad"), "rti_hessian": ("exact", "gauss-newton")}

    def __init__(self, **options: Any):
        super().__init__(**options)
        from ocp.errors import MethodOptionError

        for key, allowed in self.option_choices.items():
            if self.options[key] not in allowed:
                raise MethodOptionError(
                    f"solver 'sqp': option {key}={self.options[key]!r} is not one of "
                    f"{', '.join(repr(a) for a in allowed)}")
        from ..compiled import checked_compiler

        self.compiler = checked_compiler(self.options["compiled"], self.options["compiler"],
                                         self.options["compile_flags"], "sqp")

    def uses_structure(self, nlp: NLP) -> bool:
        """Whether the evaluations take the NLP's structured derivatives (option ``derivatives``)."""
        return uses_structure(self.options["derivatives"], nlp)

    def compiled_plan(self, nlp: NLP, functions):
        """``functions()`` (the evaluator's structured functions) under the option ``compiled``
        (:func:`solvers.compiled.compiled_or_note`)."""
        from ..compiled import compiled_or_note

        return compiled_or_note(self.options["compiled"], functions, self.uses_structure(nlp), self.compiler,
                                self.options["compiler"], "sqp")

    def prepare(self, nlp: NLP) -> "SqpSession":
        """The evaluator, the KKT pattern with MUMPS' analysis and OSQP built once for NLPs of
        ``nlp``'s structure (:func:`ocp.prepare`'s re-solves; :class:`SqpSession`)."""
        return SqpSession(self, nlp)

    def real_time_iteration(self, nlp: NLP) -> "RealTimeIteration":
        """The real-time iteration on ``nlp``'s structure (:mod:`solvers.sqp.rti`): the evaluator,
        the KKT pattern with MUMPS' analysis and the prepared QP, built once; per sample
        ``rti.prepare(x, lam_g, lam_x, nlp=None)`` between samples and
        ``rti.feedback(lbx, ubx) -> NLPResult`` when the state is measured."""
        from .rti import RealTimeIteration

        self.check(nlp)
        return RealTimeIteration(self, nlp)

    def solve(self, nlp: NLP, progress: ProgressCallback | None = None, _built: dict | None = None) -> NLPResult:
        from .context import Context

        t_start = time.perf_counter()
        ctx = Context(self, nlp, progress, t_start, _built)
        try:
            with blas_threads(1):
                status, native, message = _drive(ctx)
        except KeyboardInterrupt:
            status, native, message = "interrupted", "interrupted", "interrupted by the user"
        ctx.log.append(f"status {status}: {message}")
        return ctx.result(status, message, native)


class SqpSession:
    """A prepared ``sqp`` (the backend capability ``prepare(nlp)``, :class:`solvers.base.Session`):
    every :meth:`solve` takes an NLP of the same structure (:meth:`ocp.nlp.NLP.with_values`) and
    reuses the CasADi functions, the KKT matrix's pattern and MUMPS' analysis, and OSQP's set-up
    of the first solve."""

    def __init__(self, backend: Sqp, nlp: NLP):
        self.backend = backend
        self.nlp = nlp
        self.built: dict = {}

    def solve(self, nlp: NLP, progress: ProgressCallback | None = None) -> NLPResult:
        if nlp is not self.nlp and not self.nlp.same_structure(nlp):
            from ocp.errors import SolverError

            raise SolverError("solver 'sqp': this session was prepared for another NLP structure; "
                              "prepare a new one (ocp.prepare) for it")
        return self.backend.solve(nlp, progress, _built=self.built)


def _drive(ctx) -> tuple[str, str, str]:
    """Run the phases ``ctx.o["bounds"]`` asks for; the final ``(status, native, message)``."""
    from .active_set import HEADER, ActiveSetPhase
    from .context import Stop
    from .deadline import DeadlineReached
    from .interior import HEADER as IP_HEADER, InteriorPhase

    mode = ctx.o["bounds"]
    phase = None
    try:
        p = ctx.setup()
        err0 = ctx.kkt_error(p)
        if ctx.progress is not None:
            ctx.progress(0, p.f * ctx.nlp.f_scale, err0[2], {"kkt": err0[0]})
        if mode == "active-set":
            ctx.log.append(HEADER)
            phase = ActiveSetPhase(ctx, ctx.theta(p.g))
            return _finish(ctx, phase, phase.run(p, None))
        if err0[0] <= float(ctx.o["tol"]):
            # a warm start at a KKT point (the given multipliers): nothing to do
            ctx.stats.update(kkt_error=float(err0[0]), stationarity=float(err0[1]),
                             primal_infeasibility=float(err0[2]), complementarity=float(err0[3]))
            return "optimal", "converged", f"KKT error {err0[0]:.2e} <= tol {ctx.o['tol']:g} at the start"
        warm = ctx.warm
        while True:
            ctx.log.append(IP_HEADER)
            phase = InteriorPhase(ctx, crossover=mode == "auto", warm=warm)
            try:
                out = phase.run(p)
                break
            except Stop as s:
                if s.native not in ("line_search_failed", "nan_in_line_search") or (
                        s.native == "nan_in_line_search" and not warm):
                    raise
                if warm:
                    # a warm start the barrier cannot use (IPOPT's warm start close to bounds that
                    # the new problem moves): the cold interior-point start from the last iterate
                    ctx.log.append(f"interior-point phase (warm start): {s.message}; cold start from the last iterate")
                    warm = False
                    p = ctx.point(ctx.x, ctx.lam_g, ctx.lam_x)
                    continue
                # no step the filter accepts (IPOPT would restore feasibility): the active-set
                # phase, with its least-squares relaxation and infeasibility test, from the last
                # iterate
                ctx.log.append(f"interior-point phase: {s.message}; active-set phase from the last iterate\n{HEADER}")
                ctx.stats["crossover_iteration"] = ctx.it
                p = ctx.point(ctx.x, ctx.lam_g, ctx.lam_x)
                phase = ActiveSetPhase(ctx, ctx.theta(p.g))
                return _finish(ctx, phase, phase.run(p, None))
        if out[0] != "switch":
            return _finish(ctx, phase, out)
        point, ws, active = out[1]
        ctx.log.append(f"crossover at mu = {phase.bar.mu:.1e}\n{HEADER}")
        ctx.stats["crossover_iteration"] = ctx.it
        phase = active
        return _finish(ctx, phase, phase.run(point, ws))
    except Stop as s:
        return _finish(ctx, phase, (s.status, s.native, s.message))
    except DeadlineReached:
        return _finish(ctx, phase, ("max_time", "max_time",
                                    f"wall-time limit {ctx.o['max_wall_time']} s (inside iteration {ctx.it + 1})"))


def _finish(ctx, phase, out):
    last = getattr(phase, "last", None)
    if last is not None:
        err, stat, prim, comp = last
        ctx.stats.update(kkt_error=float(err), stationarity=float(stat), primal_infeasibility=float(prim),
                         complementarity=float(comp))
    if phase is not None and hasattr(phase, "bar"):
        ctx.stats["mu"] = float(phase.bar.mu)
    return out
