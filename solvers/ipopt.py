"""IPOPT through ``casadi.nlpsol`` with exact sparse derivatives (MUMPS, bundled with CasADi)."""

from __future__ import annotations

import math
import os
import re
import signal
import tempfile
import threading
import time
from contextlib import contextmanager
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np

from ocp.nlp import NLP, NLPResult, ProgressCallback

from .base import STRUCTURE_MIN_VARIABLES, Backend, uses_structure  # noqa: F401 - the constant is documented here too
from .compiled import CompiledPlan, compiled_problem
from .threads import blas_threads

#: IPOPT's ``return_status`` strings (as CasADi reports them) -> normalised status.
STATUS_MAP = {
    "Solve_Succeeded": "optimal",
    "Solved_To_Acceptable_Level": "acceptable",
    "Feasible_Point_Found": "acceptable",
    "Infeasible_Problem_Detected": "infeasible",
    "Search_Direction_Becomes_Too_Small": "numerical_error",
    "Diverging_Iterates": "unbounded",
    "User_Requested_Stop": "interrupted",
    "Maximum_Iterations_Exceeded": "max_iterations",
    "Maximum_CpuTime_Exceeded": "max_time",
    "Maximum_WallTime_Exceeded": "max_time",
    "Restoration_Failed": "numerical_error",
    "Error_In_Step_Computation": "numerical_error",
    "Invalid_Number_Detected": "numerical_error",
    "Not_Enough_Degrees_Of_Freedom": "error",
    "Invalid_Problem_Definition": "error",
    "Invalid_Option": "error",
    "Unrecoverable_Exception": "error",
    "NonIpopt_Exception_Thrown": "error",
    "Insufficient_Memory": "error",
    "Internal_Error": "error",
}


#: MUMPS ordering of a mesh refinement's NLPs (QAMD: the free final time couples every node; measured
#: in benchmarks/mesh_scaling.py, the KKT factorisation then grows more slowly with the mesh).
QAMD = 6
#: MUMPS pivot tolerance of a mesh refinement's NLPs: less numerical pivoting (at 2000 quadrotor
#: points IPOPT's 1e-6 made the later iterations ~10x dearer through fill-in, 1e-8 keeps the cost
#: per iteration ~linear, benchmarks/mesh_scaling.py --pivtol); IPOPT raises it itself when needed.
PIVTOL = 1e-8

#: The barrier rule's switch (option ``mu_stall_iterations``): a solve under IPOPT's adaptive rule
#: that has stayed at its smallest barrier parameter (IPOPT's ``mu_min``) for this many consecutive
#: iterations without converging continues under the monotone rule from its last iterate.
#: Measured (docs/benchmarks.md, "The barrier rule"): over the 29 library problems at their default
#: methods the longest such run is 9 iterations (orbit raising, which converges there, and the
#: waypoints mission, which leaves ``mu_min`` again), so none of them switches; on the quadrotor's
#: ladders the adaptive rule stalls there for up to several hundred iterations (LGR 4 x 24: 435
#: iterations without the switch, 93 with it).  5 switches on three library problems, 20 takes
#: 3000 iterations on the quadrotor at LG 4 x 48.
MU_STALL_ITERATIONS = 10

#: IPOPT's default ``mu_min`` (the adaptive rule's smallest barrier parameter)
IPOPT_MU_MIN = 1e-11

#: the smallest barrier parameter a continued solve starts from (the barrier rule's switch): the
#: stalled one, IPOPT's ``mu_min``.  Measured on the quadrotor: from 1e-9 the monotone rule stops at
#: that barrier parameter (complementarity 1e-9 passes ``tol`` 1e-8) with the objective 5e-7 above
#: the unswitched solve's (LGR 4 x 24); from 1e-11 both agree to 4e-11.
CONTINUE_MU_MIN = IPOPT_MU_MIN

#: IPOPT's warm-start pushes of a continued solve (the barrier rule's switch): the iterate is
#: interior already and its multipliers belong to the barrier parameter it carries.
CONTINUE_PUSH = 1e-9

#: IPOPT's ``warm_start_bound_push`` and ``warm_start_bound_frac`` of a prepared re-plan from a
#: previous solution and its multipliers (:meth:`Ipopt.replan_options`): the primal point is moved
#: this far inside its bounds (the warm-start mode of mesh refinement and grid sequencing keeps it
#: at 1e-9, where the old solution's active bounds pin it).  Measured (docs/benchmarks.md, "Prepared
#: re-solves (replanning)"): 8 moved quadrotor targets take 298 / 326 IPOPT iterations at LG 30 x 1 /
#: 20 x 2 (cold 471 / 453; with 1e-9: 666 / 888; 1e-3, IPOPT's default: 361 / 351), the
#: brachistochrone's 8 moved end points 23 (1e-9: 22), the 5 parameter re-solves 144 (1e-9: 175).
REPLAN_BOUND_PUSH = 1e-2

#: Options IPOPT accepts that its documentation does not list (``sb``: no banner).
UNDOCUMENTED_OPTIONS = {"sb": ("string", ("yes", "no"))}

_OPTION_LINE = re.compile(r"^([a-z][a-z0-9_]*)\s+(\(|[-+]?inf\b|[-+]?\d)", re.M)


@lru_cache(maxsize=1)
def ipopt_options() -> dict[str, tuple[str, tuple[str, ...] | None]]:
    """IPOPT's own options: name -> (kind, allowed string values or None).

    Read from IPOPT itself (the version bundled with CasADi): a one-variable NLP solved
    with ``print_options_documentation=yes`` and ``print_advanced_options=yes`` prints
    every option, its type and, for string options, the possible values (291 options
    with CasADi 3.6's IPOPT 3.14; about 40 ms, once per process).  ``kind`` is
    ``"string"`` or ``"number"``.
    """
    x = ca.SX.sym("x")
    log = IpoptLog()
    s = ca.nlpsol("ocpkit_ipopt_options", "ipopt", {"x": x, "f": x * x},
                  {"ipopt": {"print_options_documentation": "yes", "print_advanced_options": "yes",
                             "max_iter": 0, "print_level": 0, "sb": "yes", **log.options({})},
                   "print_time": False, "error_on_fail": False})
    log.opened()             # IPOPT wrote the documentation when it was set up
    s(x0=1.0)
    text = log.since(0)
    out: dict[str, tuple[str, tuple[str, ...] | None]] = dict(UNDOCUMENTED_OPTIONS)
    matches = list(_OPTION_LINE.finditer(text))
    for i, m in enumerate(matches):
        name, kind = m.group(1), "string" if m.group(2) == "(" else "number"
        values = None
        if kind == "string":
            end = matches[i + 1].start() if i + 1 < len(matches) else len(text)
            block = text[m.end():end]
            if "Possible values:" in block:
                values = tuple(re.findall(r"^\s+- (\S+)", block.split("Possible values:", 1)[1], re.M))
        out[name] = (kind, values or None)
    return out


#: IPOPT's ``file_print_level`` of the log a solve keeps (``NLPResult.log``): 5 is IPOPT's usual
#: console output (the iteration table, the warnings and the final statistics).
FILE_PRINT_LEVEL = 5

#: An ``acceptable`` stop (``Solved_To_Acceptable_Level``) is a success only when IPOPT's final
#: scaled KKT residuals -- primal infeasibility, dual infeasibility and complementarity, each as
#: IPOPT prints it in its final statistics ("(scaled)") -- are at most this factor times the
#: requested ``tol`` (IPOPT's own ``acceptable_tol`` is 100 x its default ``tol``).  Otherwise the
#: status is ``not_converged`` and the message names the residual that is too large.
ACCEPTABLE_FACTOR = 100.0


class IpoptLog:
    """IPOPT's output of one built solver, read per solve, without touching ``sys.stdout``.

    IPOPT writes its log to a file of its own (its ``output_file`` option, at
    :data:`FILE_PRINT_LEVEL`): a temporary file that is unlinked as soon as IPOPT has opened it,
    so nothing is left behind on any exit path (the open handles keep it readable).  Each solve
    reads what IPOPT appended (:meth:`mark`, :meth:`since`).  No process-global redirection,
    so solves in several threads keep their own logs and the program's own output.  When the
    caller set ``output_file`` the log goes there only (and the result's log is empty).
    """

    def __init__(self):
        self.path: str | None = None
        self.handle = None

    def options(self, native: dict) -> dict:
        """The IPOPT options that send the log to a new temporary file (none when the caller set
        ``output_file`` or no temporary file can be made)."""
        if "output_file" in native:
            return {}
        try:
            fd, self.path = tempfile.mkstemp(prefix="ocpkit-ipopt-", suffix=".log")
            os.close(fd)
        except OSError:
            self.path = None
            return {}
        return {"output_file": self.path, "file_print_level": int(native.get("file_print_level", FILE_PRINT_LEVEL))}

    def opened(self) -> None:
        """IPOPT has opened the file (``nlpsol`` is built): keep a handle, remove the name."""
        if self.path is None:
            return
        try:
            self.handle = open(self.path, "rb")
        except OSError:
            self.handle = None
        self.discard()

    def discard(self) -> None:
        """Remove the temporary file's name (also when building the solver failed)."""
        if self.path is not None:
            try:
                os.unlink(self.path)
            except OSError:
                pass
            self.path = None

    def close(self) -> None:
        """Close the handle (the file goes with it)."""
        if self.handle is not None:
            self.handle.close()
            self.handle = None

    def __del__(self):
        self.close()
        self.discard()

    def mark(self) -> int:
        """Where the next solve's output starts."""
        return self.handle.seek(0, os.SEEK_END) if self.handle is not None else 0

    def since(self, offset: int) -> str:
        """What IPOPT wrote from ``offset`` on."""
        if self.handle is None:
            return ""
        self.handle.seek(offset)
        return self.handle.read().decode("utf-8", "replace")


_SUMMARY_LINE = re.compile(r"^(Dual infeasibility|Constraint violation|Complementarity|Overall NLP error)"
                           r"\.*:\s+(\S+)\s+(\S+)\s*$", re.M)
_SUMMARY_KEYS = {"Dual infeasibility": "dual", "Constraint violation": "primal",
                 "Complementarity": "complementarity", "Overall NLP error": "overall"}


def final_residuals(stats: dict, log: str, nlp: NLP, x, g, lam_x, lam_g) -> dict[str, float]:
    """IPOPT's KKT residuals at its final iterate, scaled as IPOPT scales them (in the result's and
    the solution's ``stats`` as ``kkt_primal``, ``kkt_dual``, ``kkt_complementarity``, ``kkt_overall``,
    ``kkt_source``).

    From the final statistics of IPOPT's log (the "(scaled)" column: ``primal`` = constraint
    violation, ``dual`` = dual infeasibility, ``complementarity``, ``overall`` = the NLP error
    IPOPT tests against ``tol``); without a log, ``primal`` and ``dual`` are the last entries of
    ``inf_pr`` and ``inf_du`` in ``stats["iterations"]`` (the same numbers) and ``complementarity``
    is computed at the final point (:func:`complementarity`).  ``source`` says which.
    """
    head = log.rfind("Number of Iterations")
    found = {_SUMMARY_KEYS[m.group(1)]: m.group(2) for m in _SUMMARY_LINE.finditer(log[head:])} if head >= 0 else {}
    try:
        if {"primal", "dual", "complementarity"} <= set(found):
            return {**{k: float(v) for k, v in found.items()}, "source": "IPOPT's final statistics"}
    except ValueError:
        pass
    it = stats.get("iterations") or {}
    if not it.get("inf_pr") or not it.get("inf_du"):
        return {}
    return {"primal": float(it["inf_pr"][-1]), "dual": float(it["inf_du"][-1]),
            "complementarity": complementarity(nlp, x, g, lam_x, lam_g),
            "source": "IPOPT's iterations (inf_pr, inf_du); complementarity at the final point"}


def complementarity(nlp: NLP, x, g, lam_x, lam_g) -> float:
    """The largest product of a bound's or an inequality's multiplier and its distance from that
    bound, at the final point, in the NLP as IPOPT sees it (scaled variables)."""
    worst = 0.0
    for value, lam, lo, up in ((x, lam_x, nlp.lbx, nlp.ubx), (g, lam_g, nlp.lbg, nlp.ubg)):
        value, lam = np.asarray(value, float).reshape(-1), np.asarray(lam, float).reshape(-1)
        free = np.asarray(lo) < np.asarray(up)
        upper = np.where(np.isfinite(up), np.abs(np.asarray(up) - value), 0.0)
        lower = np.where(np.isfinite(lo), np.abs(value - np.asarray(lo)), 0.0)
        prod = np.maximum(lam, 0.0) * upper + np.maximum(-lam, 0.0) * lower
        worst = max(worst, float(np.max(prod[free], initial=0.0)))
    return worst


def judged_acceptable(residuals: dict, tol: float) -> tuple[str, str]:
    """The status and message of an ``acceptable`` stop: ``acceptable`` when every residual of
    :func:`final_residuals` is at most :data:`ACCEPTABLE_FACTOR` x ``tol``, else ``not_converged``
    with the residuals that are too large."""
    limit = ACCEPTABLE_FACTOR * float(tol)
    names = ("primal", "dual", "complementarity")
    figures = ", ".join(f"{k} {residuals[k]:.3g}" for k in names if k in residuals)
    if not residuals:
        return "not_converged", ("IPOPT stopped at its acceptable level (Solved_To_Acceptable_Level) and reported "
                                 "no final KKT residuals, so the point cannot be confirmed as a solution")
    over = [k for k in names if not residuals.get(k, math.inf) <= limit]
    if not over:
        return "acceptable", (f"Solved_To_Acceptable_Level (final scaled KKT residuals {figures}, within "
                              f"{ACCEPTABLE_FACTOR:g} x tol = {limit:.3g})")
    return "not_converged", (
        f"IPOPT stopped at its acceptable level (Solved_To_Acceptable_Level), but its final scaled "
        f"{' and '.join(k + ' infeasibility' if k != 'complementarity' else k for k in over)} "
        f"{' and '.join(f'{residuals[k]:.3g}' for k in over)} exceed{'s' if len(over) == 1 else ''} "
        f"{ACCEPTABLE_FACTOR:g} x tol = {limit:.3g} ({figures}): not a solution to the requested tolerance "
        "(redundant constraints, e.g. fixed final values the dynamics already imply, or a degenerate "
        "problem; refine the mesh or remove the dependent condition)")


def map_status(native: str) -> str:
    """Normalised status of an IPOPT return status (unknown codes map to ``"error"``)."""
    return STATUS_MAP.get(str(native), "error")


class IterationCallback(ca.Callback):
    """An nlpsol iteration callback forwarding (iteration, objective, infeasibility)."""

    def __init__(self, nlp: NLP, report: ProgressCallback | None):
        ca.Callback.__init__(self)
        self._nx, self._ng = nlp.n, nlp.m
        self._watch: tuple[Any, int, float] | None = None
        self.reset(nlp, report)
        self.construct("ocpkit_progress", {"enable_fd": False})

    def reset(self, nlp: NLP, report: ProgressCallback | None) -> None:
        """Start a new solve (of an NLP of the same structure) reporting to ``report``."""
        self._lbg, self._ubg, self._fs = nlp.lbg, nlp.ubg, nlp.f_scale
        self._report = report
        self._it = 0
        self._skip = False
        self.stalled = False
        self.last_x = None
        self.exception: BaseException | None = None
        self.sigint: str | bool = False        # the name of the stop signal that arrived

    def watch(self, solver, window: int, mu_min: float) -> None:
        """Stop the solve (``stalled``) once ``solver``'s barrier parameter has been at ``mu_min``
        for ``window`` consecutive iterations (the barrier rule's switch; IPOPT's iteration record,
        ``solver.stats()["iterations"]``, is read while it runs)."""
        self._watch = (solver, int(window), float(mu_min) * (1.0 + 1e-6))

    def _stalls(self) -> bool:
        solver, window, floor = self._watch
        mus = solver.stats().get("iterations", {}).get("mu") or []
        return len(mus) >= window and max(mus[-window:]) <= floor

    def continuing(self) -> tuple[Any, int, float] | None:
        """The next solve continues this one (the barrier rule's switch): its iteration 0 is this
        solve's last iterate, not reported again, the count goes on and nothing is watched.
        Returns the watch, for :meth:`watch` after the continued solve."""
        self._skip, self.stalled = True, False
        watched, self._watch = self._watch, None
        return watched

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        n = ca.nlpsol_out(i)
        if n in ("f",):
            return ca.Sparsity.dense(1)
        if n in ("x", "lam_x"):
            return ca.Sparsity.dense(self._nx)
        if n in ("g", "lam_g"):
            return ca.Sparsity.dense(self._ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        x = np.asarray(arg[0]).reshape(-1)
        self.last_x = x.copy()
        if self._skip:
            self._skip = False
            return [1] if self.sigint else [0]
        self._it += 1
        if self.sigint:
            return [1]
        if self._report is not None:
            f = float(arg[1]) * self._fs
            g = np.asarray(arg[2]).reshape(-1)
            inf = float(np.max(np.maximum(0, np.maximum(self._lbg - g, g - self._ubg)), initial=0.0))
            try:
                self._report(self._it - 1, f, inf, {})
            except BaseException as exc:  # noqa: BLE001 - ends the solve with a status, never a traceback
                self.exception = exc
                return [1]  # non-zero asks IPOPT to stop
        if self._watch is not None and self._stalls():
            self.stalled = True
            return [1]      # the session continues the solve under the monotone rule
        return [0]


@contextmanager
def stop_signals_to_flag(cb: "IterationCallback"):
    """During the solve, Ctrl-C (SIGINT) sets a flag that the iteration callback turns into a clean
    stop; so does SIGTERM when the program handles SIGTERM itself (the ``ocp`` command does: a
    terminated run still returns, and saves, its last iterate).  In the main thread only."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        cb.sigint = signal.Signals(signum).name

    caught = [signal.SIGINT]
    if signal.getsignal(signal.SIGTERM) not in (signal.SIG_DFL, signal.SIG_IGN, None):
        caught.append(signal.SIGTERM)
    old = {sig: signal.signal(sig, handler) for sig in caught}
    try:
        yield
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)


class Ipopt(Backend):
    """IPOPT via CasADi (``"ipopt"``).

    Options
    -------
    tol : float
        IPOPT's convergence tolerance (default 1e-8).
    max_iter : int
        Iteration limit (default 3000).
    print_level : int
        IPOPT's print level on standard output (default 0). Whatever it is, IPOPT's log at
        ``file_print_level`` (default :data:`FILE_PRINT_LEVEL`) is kept in the result's ``log``
        (:class:`IpoptLog`, through IPOPT's ``output_file``; standard output is never redirected).
    hessian : {"exact", "limited-memory"}
    warm_start : bool
        Use the multipliers in the NLP (``lam_g0``/``lam_x0``) and IPOPT's warm-start options.
    mu_strategy : {"adaptive", "monotone"}
        IPOPT's barrier rule (default ``"adaptive"``, with the switch of ``mu_stall_iterations``).
    mu_stall_iterations : int or None
        The barrier rule's fallback (default :data:`MU_STALL_ITERATIONS`): a solve under IPOPT's
        adaptive rule that stays at its smallest barrier parameter (``mu_min``) for this many
        consecutive iterations without converging continues from its last iterate (primal point
        and multipliers) under the monotone rule, from ``mu_init`` :data:`CONTINUE_MU_MIN`.  It
        applies when ``mu_strategy`` is ``"adaptive"`` and was not set by the caller (or
        ``mu_stall_iterations`` was); ``None`` turns it off.  ``sol.stats["mu_switch_iteration"]``
        records a switch.
    derivatives : {"auto", "structure", "ad"}
        Where IPOPT's gradient, Jacobian and Hessian come from: the transcription's exact
        structured derivatives (:attr:`ocp.NLP.derivatives`) or CasADi's AD of the NLP's
        graph. ``"auto"`` (default): the structure from :data:`STRUCTURE_MIN_VARIABLES`
        variables on, AD below (there its cheaper set-up outweighs the slower iterations).
    blas_threads : int or None
        BLAS threads during the solve, in CasADi's OpenBLAS (MUMPS') and numpy's
        (:mod:`solvers.threads`; default 1: more threads cost CPU time and no wall time on
        these small kernels; None leaves the libraries' own setting).
    compiled : {False, True, "auto"}
        Compiled derivatives (:mod:`solvers.compiled`): the structured functions IPOPT calls
        (objective, constraints, gradient, Jacobian, Lagrangian Hessian) generated as C code,
        compiled once by the system C compiler and cached on disk (``$OCPKIT_CACHE/compiled``,
        else ``~/.cache/ocpkit/compiled``) under a hash of the functions (the problem and the
        mesh), CasADi's and the compiler's versions and the flags.  Default False.  ``True``
        without a C compiler raises :class:`ocp.MethodOptionError` when the backend is created;
        ``"auto"`` compiles where a compiler is found, otherwise it solves uncompiled and says
        why in ``sol.stats["compiled_derivatives"]``.  Measured on the library's problems
        (docs/benchmarks.md, "Compiled derivatives"): the same iterations and objectives, 0-8 %
        less time per iteration, a compile of 0.1-7 s (``-O1``) that pays after hundreds to
        thousands of solves of one NLP (a prepared plan, an MPC loop).  A compile that fails warns
        (:class:`ocp.CompiledDerivativesWarning`) and the solve runs uncompiled.  ``sol.stats``
        records ``compiled_derivatives`` (``"compiled"``, ``"cache"`` or ``"off: <why>"``),
        ``compile_time_s`` and ``compiled_cache_hit``.  Only the structured derivatives are
        compiled (option ``derivatives``).
    compiler : str or None
        The C compiler of ``compiled`` (a command on ``PATH`` or a path; default None:
        ``$OCPKIT_CC``, else the first of ``cc``, ``gcc``, ``clang`` found).
    compile_flags : str or None
        Its optimisation flags (default None: :data:`solvers.compiled.DEFAULT_FLAGS`, ``-O1``).

    On large meshes MUMPS' weighted matching (IPOPT's ``mumps_permuting_scaling``, default 7)
    can dominate the solve; ``mumps_permuting_scaling=0`` is then worth a try, but it is not
    better everywhere (docs/benchmarks.md, "MUMPS' weighted matching at scale": orbit raising
    2.6x faster without it, the quadrotor's refined meshes 2.5x slower).

    Any other option is passed to IPOPT as ``ipopt.<name>`` when it is one of IPOPT's own
    options (:func:`ipopt_options`, read from IPOPT; a string option's value must be one
    of its possible values); anything else raises :class:`ocp.MethodOptionError` when the
    backend is created.
    """

    name = "ipopt"
    needs_hessian = True
    handles_bounds = True
    returns_multipliers = True
    passthrough_options = True
    time_limit_option = "max_wall_time"
    handles_parameters = True
    option_defaults = {"tol": 1e-8, "max_iter": 3000, "print_level": 0, "hessian": "exact",
                       "warm_start": False, "mu_strategy": "adaptive", "max_wall_time": None,
                       "derivatives": "auto", "blas_threads": 1, "mu_stall_iterations": MU_STALL_ITERATIONS,
                       "compiled": False, "compiler": None, "compile_flags": None}
    option_texts = {"compiled": ("auto",)}

    def __init__(self, **options: Any):
        super().__init__(**options)
        from ocp.errors import MethodOptionError

        if self.options["hessian"] not in ("exact", "limited-memory"):
            raise MethodOptionError(f"solver 'ipopt': option hessian={self.options['hessian']!r} is not "
                                    "one of: exact, limited-memory")
        if self.options["derivatives"] not in ("auto", "structure", "ad"):
            raise MethodOptionError(f"solver 'ipopt': option derivatives={self.options['derivatives']!r} is "
                                    "not one of: auto, structure, ad")
        # the wrapper's own options that are IPOPT's go through IPOPT's list too
        self.check_native_options({k: self.options[k] for k in ("mu_strategy",)})
        stall = self.options["mu_stall_iterations"]
        if stall is not None and (isinstance(stall, bool) or not isinstance(stall, (int, np.integer)) or stall < 1):
            raise MethodOptionError(f"solver 'ipopt': option mu_stall_iterations={stall!r} is not a positive "
                                    "integer or None")
        bt = self.options["blas_threads"]
        if bt is not None and (isinstance(bt, bool) or not isinstance(bt, (int, np.integer)) or bt < 1):
            raise MethodOptionError(f"solver 'ipopt': option blas_threads={bt!r} is not a positive "
                                    "integer or None")
        from .compiled import checked_compiler

        self.compiler = checked_compiler(self.options["compiled"], self.options["compiler"],
                                         self.options["compile_flags"])

    @classmethod
    def check_native_options(cls, options: dict[str, Any]) -> None:
        """IPOPT's own options against IPOPT's list (:func:`ipopt_options`)."""
        from ocp.errors import MethodOptionError, unknown_option

        table = ipopt_options()
        for key, value in options.items():
            if key not in table:
                import difflib

                close = list(dict.fromkeys(difflib.get_close_matches(key, list(table), n=3)))
                raise unknown_option(
                    "solver 'ipopt'", key, cls.option_defaults,
                    f"; nor is it one of IPOPT's {len(table)} options"
                    + (f" (close: {', '.join(close)})" if close else "")
                    + " (the list: solvers.ipopt.ipopt_options(), or IPOPT's documentation)")
            kind, allowed = table[key]
            if kind == "string" and allowed and "*" not in allowed and str(value) not in allowed:
                raise MethodOptionError(
                    f"solver 'ipopt': IPOPT's option {key!r} = {value!r} is not one of its values: "
                    f"{', '.join(allowed)}")
            if kind == "number" and (isinstance(value, (bool, str)) or not isinstance(value, (int, float))):
                try:
                    float(value)
                    if isinstance(value, bool):
                        raise TypeError
                except (TypeError, ValueError):
                    raise MethodOptionError(
                        f"solver 'ipopt': IPOPT's option {key!r} takes a number, got {value!r}") from None

    def _ipopt_options(self) -> dict[str, Any]:
        o = self.options
        opts = {"tol": float(o["tol"]), "max_iter": int(o["max_iter"]),
                "print_level": int(o["print_level"]), "sb": "yes",
                "mu_strategy": o["mu_strategy"], "linear_solver": "mumps"}
        if o["hessian"] != "exact":
            opts["hessian_approximation"] = "limited-memory"
        if o["max_wall_time"] is not None:
            opts["max_wall_time"] = float(o["max_wall_time"])
        if o["warm_start"]:
            opts.update({"warm_start_init_point": "yes", "warm_start_bound_push": 1e-9,
                         "warm_start_mult_bound_push": 1e-9, "mu_init": 1e-6})
        opts.update(self.native_options)
        return opts

    def session_options(self, warm: bool) -> dict[str, Any]:
        """IPOPT's options of a cold solve or of one in IPOPT's warm-start mode."""
        o = dict(self._ipopt_options())
        if not warm:
            for k in ("warm_start_init_point", "warm_start_bound_push", "warm_start_mult_bound_push"):
                o.pop(k, None)
            if "mu_init" not in self.native_options:
                o.pop("mu_init", None)
        return o

    def stall_rule(self) -> tuple[int, float] | None:
        """``(iterations, mu_min)`` of the barrier rule's switch (option ``mu_stall_iterations``):
        a solve at IPOPT's smallest barrier parameter ``mu_min`` for that many iterations continues
        under the monotone rule; None when the rule is the caller's for the whole solve."""
        stall = self.options["mu_stall_iterations"]
        if stall is None or self.options["mu_strategy"] != "adaptive":
            return None
        if "mu_strategy" in self.explicit_options and "mu_stall_iterations" not in self.explicit_options:
            return None
        return int(stall), float(self.native_options.get("mu_min", IPOPT_MU_MIN))

    def continue_options(self, mu: float, iterations_left: int, time_left: float | None) -> dict[str, Any]:
        """IPOPT's options of a solve continued under the monotone rule from an iterate with barrier
        parameter ``mu`` (the barrier rule's switch)."""
        o = dict(self._ipopt_options())
        o.update({"mu_strategy": "monotone", "mu_init": max(float(mu), CONTINUE_MU_MIN),
                  "max_iter": int(iterations_left),
                  "warm_start_init_point": "yes"})
        o.update({k: CONTINUE_PUSH for k in ("warm_start_bound_push", "warm_start_mult_bound_push",
                                             "warm_start_slack_bound_push", "warm_start_bound_frac",
                                             "warm_start_slack_bound_frac")})
        if time_left is not None:
            o["max_wall_time"] = max(float(time_left), 1e-3)
        return o

    def replan_options(self) -> dict[str, Any]:
        """A prepared re-plan's IPOPT settings (warm from a previous solution and its multipliers):
        the primal point pushed :data:`REPLAN_BOUND_PUSH` inside its bounds
        (``warm_start_bound_push`` and ``warm_start_bound_frac``); the barrier rule, ``mu_init`` and
        the multipliers' push stay those of the warm-start mode (the plan applies what the caller
        did not set)."""
        return {"warm_start_bound_push": REPLAN_BOUND_PUSH, "warm_start_bound_frac": REPLAN_BOUND_PUSH}

    def mesh_loop_options(self, tolerance: float) -> dict[str, Any]:
        """A mesh refinement's IPOPT settings: MUMPS' QAMD ordering and pivot tolerance
        :data:`PIVTOL` (cheaper factorisations on growing meshes), and ``tol = min(1e-8, tolerance
        / 100)`` (the error estimate cannot see below the NLP's own accuracy)."""
        return {"mumps_pivot_order": QAMD, "mumps_pivtol": PIVTOL, "tol": min(1e-8, 1e-2 * float(tolerance))}

    def uses_structure(self, nlp: NLP) -> bool:
        """Whether IPOPT gets the NLP's structured derivatives (option ``derivatives``)."""
        return uses_structure(self.options["derivatives"], nlp)

    def compiled_plan(self, nlp: NLP) -> CompiledPlan:
        """The NLP's compiled functions under the option ``compiled`` (:func:`solvers.compiled.plan`)."""
        from .compiled import plan

        return plan(self.options["compiled"], nlp, self.uses_structure(nlp), lambda: exact_derivatives(nlp),
                    self.compiler, self.options["compiler"])

    def prepare(self, nlp: NLP) -> "IpoptSession":
        """IPOPT built once for NLPs of ``nlp``'s structure (see :class:`IpoptSession`)."""
        return IpoptSession(self, nlp)

    def solve(self, nlp: NLP, progress: ProgressCallback | None = None) -> NLPResult:
        return IpoptSession(self, nlp).solve(nlp, progress)


def exact_derivatives(nlp: NLP) -> dict[str, ca.Function]:
    """nlpsol's ``grad_f``, ``jac_g`` and ``hess_lag`` options from the NLP's exact derivative
    functions (:attr:`ocp.NLP.derivatives`), in the signatures CasADi's IPOPT interface
    expects; empty when the NLP has none (CasADi then differentiates ``f`` and ``g``)."""
    d = nlp.derivatives
    if not d:
        return {}
    x = ca.MX.sym("x", nlp.n)
    p = ca.MX.sym("p", nlp.n_p)
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", nlp.m)
    f, grad = d["grad_f"](x, p)
    grad = ca.densify(grad)           # the interface copies a dense gradient
    g, jac = d["jac_g"](x, p)
    hess = d["hess_lag_triu"](x, lam_f, lam_g, p)
    return {
        "grad_f": ca.Function("nlp_grad_f", [x, p], [f, grad], ["x", "p"], ["f", "grad_f_x"]),
        "jac_g": ca.Function("nlp_jac_g", [x, p], [g, jac], ["x", "p"], ["g", "jac_g_x"]),
        "hess_lag": ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [hess],
                                ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]),
    }


def exact_problem(nlp: NLP) -> dict[str, ca.MX]:
    """nlpsol's problem ``{x, p, f, g}``: with exact derivative functions, f and g are their values
    (the same numbers as the expression graph's to rounding, evaluated by the same compact code
    as the derivatives); otherwise the NLP's graph."""
    d = nlp.derivatives
    if not d:
        return {"x": nlp.x, "p": nlp.p, "f": nlp.f, "g": nlp.g}
    return {"x": nlp.x, "p": nlp.p, "f": d["f"](nlp.x, nlp.p), "g": d["g"](nlp.x, nlp.p)}


class IpoptSession:
    """``casadi.nlpsol`` (IPOPT and its derivative functions) built once, solved many times.

    The backend capability ``prepare(nlp)`` (:class:`solvers.base.Session`): every
    :meth:`solve` takes an NLP of the same structure (:meth:`ocp.nlp.NLP.with_values`:
    new bounds, start point, multipliers) and calls the built solver with its numbers.
    Two solvers at most are built, lazily: the cold one and, when the option
    ``warm_start`` is set and the NLP carries initial multipliers, the one in IPOPT's
    warm-start mode (its options are fixed when it is built).  With ``warm_start`` but no
    multipliers in the NLP the cold solver runs (IPOPT's warm-start mode from zero
    multipliers is worse than a cold start; the front end warns).

    One session solves one NLP at a time: :meth:`solve` holds a lock of the session (solves in
    several threads on one session run one after the other; separate sessions, e.g. separate
    ``ocp.solve`` calls, run in parallel).

    The barrier rule's switch (option ``mu_stall_iterations``): the iteration callback stops a
    solve whose adaptive barrier parameter has stalled at ``mu_min``; it then continues under the
    monotone rule from its last iterate and multipliers, in a solver built for it (its time and
    iteration limits are what the first part left).
    """

    def __init__(self, backend: "Ipopt", nlp: NLP):
        self.backend = backend
        self.nlp = nlp
        self._built: dict[bool, tuple[Any, IterationCallback, IpoptLog]] = {}
        self.build_time = 0.0
        self.lock = threading.Lock()
        self.compiled: CompiledPlan | None = None      # the option ``compiled``'s, at the first build

    def _nlpsol(self, nlp: NLP, ipopt: dict[str, Any], cb: "IterationCallback"):
        """``casadi.nlpsol`` of ``nlp`` with IPOPT options ``ipopt``, reporting to ``cb``, and the
        :class:`IpoptLog` it writes to."""
        log = IpoptLog()
        ipopt = dict(ipopt, **log.options(self.backend.native_options))
        opts: dict[str, Any] = {"ipopt": ipopt, "print_time": False, "error_on_fail": False,
                                "show_eval_warnings": False, "iteration_callback": cb}
        t0 = time.perf_counter()
        try:
            if self.compiled is None:
                self.compiled = self.backend.compiled_plan(nlp)
            if self.compiled.compiled is not None:
                problem, extra = compiled_problem(self.compiled.compiled, nlp.n, nlp.n_p)
                opts.update(extra)
            elif self.backend.uses_structure(nlp):
                opts.update(exact_derivatives(nlp))
                problem = exact_problem(nlp)
            else:
                problem = {"x": nlp.x, "p": nlp.p, "f": nlp.f, "g": nlp.g}
            solver = ca.nlpsol("ocpkit_ipopt", "ipopt", problem, opts)
        finally:
            log.opened()
        self.build_time += time.perf_counter() - t0
        return solver, log

    def _solver(self, nlp: NLP, warm: bool):
        if warm not in self._built:
            # always installed: it keeps the last iterate for interruptions and callback errors
            cb = IterationCallback(nlp, None)
            solver, log = self._nlpsol(nlp, self.backend.session_options(warm), cb)
            rule = self.backend.stall_rule()
            if rule is not None:
                cb.watch(solver, *rule)
            self._built[warm] = (solver, cb, log)
        return self._built[warm]

    def solve(self, nlp: NLP, progress: ProgressCallback | None = None) -> NLPResult:
        if nlp is not self.nlp and not self.nlp.same_structure(nlp):
            from ocp.errors import SolverError

            raise SolverError("IpoptSession.solve: the NLP is not of the prepared structure "
                              "(make it with NLP.with_values)")
        has_lam = nlp.lam_g0 is not None or nlp.lam_x0 is not None
        warm = bool(self.backend.options["warm_start"]) and has_lam
        with self.lock:
            t_start = time.perf_counter()
            try:
                solver, cb, log = self._solver(nlp, warm)
            except RuntimeError as exc:
                return NLPResult(x=np.asarray(nlp.x0, float), f=math.nan, g=np.full(nlp.m, math.nan),
                                 status="error", message=f"IPOPT could not be set up: {exc}",
                                 native_status="setup_failed", backend=self.backend.name,
                                 solve_time=time.perf_counter() - t_start)
            cb.reset(nlp, progress)
            args = {"x0": nlp.x0, "lbx": nlp.lbx, "ubx": nlp.ubx, "lbg": nlp.lbg, "ubg": nlp.ubg,
                    "p": nlp.p_value}
            if warm:
                if nlp.lam_g0 is not None:
                    args["lam_g0"] = nlp.lam_g0
                if nlp.lam_x0 is not None:
                    args["lam_x0"] = nlp.lam_x0
            result = self._run(solver, cb, log, nlp, args, t_start)
            if cb.stalled and not cb.sigint and cb.exception is None and result.lam_g is not None:
                result = self._continue(nlp, solver, cb, args, result, t_start)
            result.stats.update(self.compiled.stats if self.compiled is not None else {})
            return result

    def _continue(self, nlp: NLP, first, cb: "IterationCallback", args: dict, result: NLPResult,
                  t_start: float) -> NLPResult:
        """The barrier rule's switch: ``result`` (stopped by the stall) continued under the monotone
        rule from its iterate and multipliers, in a solver built for it (its build time counts in
        :attr:`build_time`); the log is both parts'."""
        switch = result.iterations
        mus = first.stats().get("iterations", {}).get("mu") or []
        if not mus:
            return result
        mu = float(mus[-1])
        limit = self.backend.options["max_wall_time"]
        time_left = None if limit is None else float(limit) - (time.perf_counter() - t_start)
        o = self.backend.continue_options(mu, int(self.backend.options["max_iter"]) - switch, time_left)
        try:
            solver, log = self._nlpsol(nlp, o, cb)
        except RuntimeError as exc:
            result.status, result.message = "error", f"IPOPT's monotone continuation could not be set up: {exc}"
            return result
        more = dict(args, x0=result.x, lam_g0=result.lam_g, lam_x0=result.lam_x)
        watched = cb.continuing()
        try:
            out = self._run(solver, cb, log, nlp, more, t_start)
        finally:
            log.close()
            if watched is not None:
                cb.watch(*watched)
        out.iterations += switch
        out.log = result.log + out.log
        out.stats.update({"mu_switch_iteration": switch, "mu_at_switch": mu,
                          "t_wall_total": float(result.stats.get("t_wall_total", 0.0))
                          + float(out.stats.get("t_wall_total", 0.0))})
        return out

    def _run(self, solver, cb: "IterationCallback", log: IpoptLog, nlp: NLP, args: dict,
             t_start: float) -> NLPResult:
        interrupted, err, start = False, "", log.mark()
        try:
            with stop_signals_to_flag(cb), blas_threads(self.backend.options["blas_threads"]):
                res = solver(**args)
        except KeyboardInterrupt:
            interrupted, res = True, None
        except RuntimeError as exc:  # e.g. an exception inside a callback
            res, err = None, str(exc)
        interrupted = interrupted or bool(cb.sigint)
        elapsed = time.perf_counter() - t_start
        stats, text = solver.stats(), log.since(start)
        native = stats.get("return_status", "unknown")
        base = {"native_status": native, "backend": self.backend.name, "solve_time": elapsed,
                "iterations": int(stats.get("iter_count", 0)), "log": text}
        if res is None or (interrupted and cb.last_x is not None):
            return self._stopped(cb, nlp, interrupted or native == "User_Requested_Stop", err, base)
        x = np.asarray(res["x"]).reshape(-1)
        lam_g, lam_x = np.asarray(res["lam_g"]).reshape(-1), np.asarray(res["lam_x"]).reshape(-1)
        g = np.asarray(res["g"]).reshape(-1)
        status, msg = self._judged(map_status(native), native, interrupted, cb)
        residuals = final_residuals(stats, text, nlp, x, g, lam_x, lam_g)
        if status == "acceptable":
            status, msg = judged_acceptable(residuals, self.backend.session_options(False)["tol"])
        f = float(res["f"]) if status in ("optimal", "acceptable") else objective_at(nlp, x)
        return NLPResult(x=x, f=f, g=g, lam_g=lam_g, lam_x=lam_x, status=status, message=msg,
                         stats={"t_wall_total": float(stats.get("t_wall_total", elapsed)),
                                **{f"kkt_{k}": v for k, v in residuals.items()}},
                         **base)

    def _stopped(self, cb: "IterationCallback", nlp: NLP, interrupted: bool, err: str, base: dict) -> NLPResult:
        """The result of a solve that IPOPT did not finish (interrupted, or an exception in a
        callback): the last iterate the callback saw, or the start."""
        x = cb.last_x if cb.last_x is not None else np.asarray(nlp.x0, float)
        if interrupted:
            status = "interrupted"
            how = f"{cb.sigint}" if isinstance(cb.sigint, str) else "KeyboardInterrupt"
            msg = f"interrupted by the user ({how}{' / Ctrl-C' if how == 'SIGINT' else ''})"
        else:
            from ocp.errors import callback_failure

            status, msg = "error", f"IPOPT failed: {callback_failure(err) or err}"
        return NLPResult(x=x, f=objective_at(nlp, x), g=nlp.functions.g(x), status=status, message=msg, **base)

    @staticmethod
    def _judged(status: str, native: str, interrupted: bool, cb: "IterationCallback") -> tuple[str, str]:
        """The status and message of a finished IPOPT run (before the acceptable check)."""
        if interrupted:
            return "interrupted", "interrupted by the user (SIGINT / Ctrl-C)"
        if cb.exception is not None:
            if isinstance(cb.exception, KeyboardInterrupt):
                return "interrupted", "interrupted by the user (KeyboardInterrupt)"
            return "error", f"the progress callback raised {type(cb.exception).__name__}: {cb.exception}"
        if status == "numerical_error" and native == "Invalid_Number_Detected":
            return status, "IPOPT met NaN/inf in a function or derivative (Invalid_Number_Detected)"
        return status, str(native)


def objective_at(nlp: NLP, x) -> float:
    """The (scaled) objective of ``nlp`` at ``x``, NaN when it is not finite there: what a failed
    solve reports (IPOPT's own ``f`` is 0 when it stopped before evaluating it)."""
    try:
        value = float(nlp.functions.f(x))
    except Exception:  # noqa: BLE001 - a point where the objective cannot be evaluated reports NaN
        return math.nan
    return value if math.isfinite(value) else math.nan
