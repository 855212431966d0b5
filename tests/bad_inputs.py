"""The catalogue of bad input: each case is rejected before any solver runs.

Every entry: an id, what the input is, a callable that triggers it, the exception type and
key words of the message.  ``tests/test_bad_inputs.py`` runs them; ``docs/gen_error_catalogue.py``
writes the table in ``docs/error-catalogue.md`` from the same list.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any, Callable

import casadi as ca
import numpy as np

import ocp
from ocp.errors import (AlgebraicIndexError, BoundsError, EvaluationError, MethodOptionError, ProblemDefinitionError,
                        SolutionFileError, UnknownNameError, UnreachableTargetError)
from ocp.named import UnknownEntryError
from ocp.nlp import NLPResult
from ocp.params import ParamError
from solvers.base import Backend


class Tripwire(Backend):
    """A backend that fails loudly if it is ever called."""

    name = "tripwire"

    def solve(self, nlp, progress=None) -> NLPResult:  # pragma: no cover - must not run
        raise AssertionError("a solver ran although the input was invalid")


def make(**overrides):
    """A valid minimum-time double integrator with some attributes replaced."""
    attrs = dict(
        name="di",
        states=[ocp.Variable("x", lower=-10, upper=10), ocp.Variable("v")],
        controls=[ocp.Variable("u", lower=-1, upper=1)],
        initial={"x": 0.0, "v": 0.0},
        final={"x": 1.0, "v": 0.0},
        tf=ocp.FreeTime(lower=0.5, upper=10.0, guess=3.0),
        dynamics=lambda self, x, u, t, p: ca.vertcat(x[1], u[0]),
        terminal_cost=lambda self, t0, x0, tf, xf, p: tf,
    )
    attrs.update(overrides)
    return type("P", (ocp.OptimalControlProblem,), attrs)()


def dae(**overrides):
    """:func:`make` with the acceleration an algebraic state ``a`` (``0 = a - u``)."""
    attrs = dict(algebraics=[ocp.Variable("a")],
                 dynamics=lambda self, x, u, t, p, z: ca.vertcat(x[1], z.a),
                 algebraic_equations=lambda self, x, u, t, p, z: z.a - u.u)
    attrs.update(overrides)
    return make(**attrs)


def _pendulum(**attributes):
    from problems.cartesian_pendulum import CartesianPendulum

    p = CartesianPendulum()
    for k, v in attributes.items():
        setattr(p, k, v)
    return p


def solve(problem=None, **kw) -> Callable[[], Any]:
    kw.setdefault("solver", Tripwire())
    return lambda: ocp.solve(make() if problem is None else problem, **kw)


def _raise(exc):
    raise exc


def _file(tmp: str, text: str):
    def run():
        import pathlib
        p = pathlib.Path(tmp)
        p.write_text(text)
        return ocp.load_solution(p)
    return run


def _params(items):
    from problems.quadrotor import Quadrotor
    return lambda: ocp.params.parse_params(items, Quadrotor)


@dataclass
class Case:
    id: str
    input: str
    run: Callable[[], Any]
    error: type
    words: tuple[str, ...]


def _raiser(msg):
    def dyn(self, x, u, t, p):
        raise ZeroDivisionError(msg)
    return dyn


def cases(tmpdir: str = "/tmp") -> list[Case]:
    """All catalogue cases (``tmpdir`` for the solution-file cases)."""
    from problems.quadrotor import CONDITION_II, Quadrotor

    C = Case
    return [
        # -- problem definition: shapes, names -----------------------------------------------
        C("dyn-dim", "dynamics returns 1 component for 2 states",
          solve(make(dynamics=lambda s, x, u, t, p: x[1])), EvaluationError,
          ("dynamics()", "1 components", "2 states")),
        C("dyn-matrix", "dynamics returns a matrix",
          solve(make(dynamics=lambda s, x, u, t, p: ca.repmat(x, 1, 2))), EvaluationError,
          ("dynamics()", "column vector")),
        C("dyn-type", "dynamics returns a string",
          solve(make(dynamics=lambda s, x, u, t, p: "x")), EvaluationError, ("dynamics()", "str")),
        C("no-states", "no states declared", solve(make(states=[], initial={}, final={})),
          ProblemDefinitionError, ("no states",)),
        C("not-variable", "a control declared as a tuple", solve(make(controls=[("u", -1, 1)])),
          ProblemDefinitionError, ("controls[0]", "ocp.Variable")),
        C("bad-name", "a variable named '1u'", solve(make(controls=[ocp.Variable("1u", -1, 1)])),
          ProblemDefinitionError, ("invalid name '1u'",)),
        C("reserved-name", "a variable named 'get' (CasADi reads x.get from every vector)",
          solve(make(controls=[ocp.Variable("get", -1, 1)])), ProblemDefinitionError,
          ("cannot be named 'get'", "CasADi's own code reads x.get")),
        C("dup-name", "a control with a state's name", solve(make(controls=[ocp.Variable("x", -1, 1)])),
          ProblemDefinitionError, ("'x'", "declared twice")),
        C("states-not-list", "states given as a string", solve(make(states="xv")),
          ProblemDefinitionError, ("states must be a list",)),
        C("unknown-initial", "initial names a non-state", solve(make(initial={"position": 0.0})),
          ProblemDefinitionError, ("'position'", "not a state", "x, v")),
        C("unknown-final", "final names a non-state", solve(make(final={"speed": 0.0})),
          ProblemDefinitionError, ("'speed'", "not a state")),
        C("final-not-dict", "final given as a list", solve(make(final=[1.0, 0.0])),
          ProblemDefinitionError, ("final must be a dict",)),
        # -- bounds and fixed values ---------------------------------------------------------
        C("lo-gt-up", "state bounds lower > upper",
          solve(make(states=[ocp.Variable("x", lower=5, upper=-5), ocp.Variable("v")])), BoundsError,
          ("'x'", "lower bound 5", "upper bound -5")),
        C("nan-bound", "a NaN control bound", solve(make(controls=[ocp.Variable("u", math.nan, 1)])),
          BoundsError, ("'u'", "NaN")),
        C("text-bound", "a bound given as text", solve(make(controls=[ocp.Variable("u", "low", 1)])),
          BoundsError, ("'u'", "not a number")),
        C("initial-outside", "fixed initial value outside its bounds",
          solve(make(initial={"x": 20.0, "v": 0.0})), UnreachableTargetError, ("initial", "x = 20")),
        C("final-outside", "fixed final value outside its bounds", solve(make(final={"x": -11.0})),
          UnreachableTargetError, ("final", "x = -11")),
        C("final-nan", "fixed final value NaN", solve(make(final={"x": math.nan})),
          ProblemDefinitionError, ("final['x']", "not finite")),
        C("initial-inf", "fixed initial value inf", solve(make(initial={"x": math.inf})),
          ProblemDefinitionError, ("initial['x']", "not finite")),
        C("target-box", "quadrotor condition II under the 120 m box",
          solve(Quadrotor(target=CONDITION_II)), UnreachableTargetError,
          ("position_bound = 120", "position_bound=400")),
        C("rotor-too-weak", "quadrotor rotor bound below hover", solve(Quadrotor(omega_max=600)),
          BoundsError, ("omega_max = 600", "hover")),
        # -- times ---------------------------------------------------------------------------
        C("tf-inverted", "free tf with lower > upper", solve(make(tf=ocp.FreeTime(lower=5.0, upper=1.0))),
          BoundsError, ("tf", "lower bound 5.0 > upper bound 1.0")),
        C("tf-guess-outside", "free tf guess outside its bounds",
          solve(make(tf=ocp.FreeTime(lower=1.0, upper=2.0, guess=7.0))), BoundsError, ("guess 7.0",)),
        C("tf-unbounded", "free tf with no finite bound",
          solve(make(tf=ocp.FreeTime(lower=-math.inf, upper=math.inf, guess=1.0))), BoundsError,
          ("at least one finite bound",)),
        C("tf-before-t0", "fixed tf before t0", solve(make(t0=2.0, tf=1.0)), BoundsError,
          ("final time", "initial")),
        C("tf-text", "tf given as text", solve(make(tf="ten")), ProblemDefinitionError,
          ("tf must be a float or ocp.FreeTime",)),
        # -- functions -----------------------------------------------------------------------
        C("dyn-raises", "dynamics raises", solve(make(dynamics=_raiser("boom"))), EvaluationError,
          ("dynamics() raised ZeroDivisionError", "boom")),
        C("math-on-symbol", "math.cos applied to a CasADi symbol (silently NaN)",
          solve(make(dynamics=lambda s, x, u, t, p: ca.vertcat(x[1], u[0] * math.cos(x[0])))),
          EvaluationError, ("NaN constant", "ca.cos")),
        C("cost-vector", "running cost is a vector",
          solve(make(running_cost=lambda s, x, u, t, p: ca.vertcat(u[0], u[0]))), EvaluationError,
          ("running_cost()", "scalar")),
        C("path-tuple", "path constraint without upper bound",
          solve(make(path_constraints=lambda s, x, u, t, p: [(x[0], 0.0)])), ProblemDefinitionError,
          ("path_constraints()", "(expression, lower, upper)")),
        C("path-inverted", "path constraint lower > upper",
          solve(make(path_constraints=lambda s, x, u, t, p: [(x[0] + x[1], 1.0, -1.0)])), BoundsError,
          ("path_constraints()", "lower bound")),
        C("boundary-shape", "boundary constraint bounds of the wrong length",
          solve(make(boundary_constraints=lambda s, t0, x0, tf, xf, p: [(xf, [0, 0, 0], 1.0)])),
          ProblemDefinitionError, ("boundary_constraints()", "2 expressions")),
        C("nan-at-guess", "dynamics NaN at the initial guess",
          solve(make(dynamics=lambda s, x, u, t, p: ca.vertcat(x[1], ca.sqrt(x[1] - 1) + u[0]))),
          EvaluationError, ("dynamics()", "nan", "initial guess")),
        C("cost-inf-at-guess", "objective infinite at the initial guess",
          solve(make(terminal_cost=lambda s, t0, x0, tf, xf, p: 1 / (xf[0] - 1))), EvaluationError,
          ("objective is inf", "initial guess")),
        C("mx-symbol", "dynamics builds its own MX symbol",
          solve(make(dynamics=lambda s, x, u, t, p: ca.MX.sym("y", 2))), EvaluationError, ("MX",)),
        C("wrong-name", "dynamics reads x['speed'], not a state name",
          solve(make(dynamics=lambda s, x, u, t, p: ca.vertcat(x["speed"], u.u))), UnknownEntryError,
          ("problem 'di', dynamics()", "'speed' is not one of the states", "the names are: x, v")),
        C("typo-hook", "a method path_constraint (the hook is path_constraints)",
          solve(make(path_constraint=lambda s, x, u, t, p: [(x.x, 0, 1)])), ProblemDefinitionError,
          ("defines path_constraint()", "did you mean path_constraints()?", "_path_constraint")),
        C("integral-inverted", "integral constraint lower > upper",
          solve(make(integral_constraints=lambda s, x, u, t, p: [(u.u ** 2, 1.0, 0.0)])), BoundsError,
          ("integral_constraints()", "lower bound")),
        C("not-a-problem", "solve(object())", solve(object()), ProblemDefinitionError,
          ("expected an ocp.OptimalControlProblem",)),
        # -- algebraic states ------------------------------------------------------------------
        C("dae-no-z", "algebraics declared, dynamics(self, x, u, t, p) without z",
          solve(make(algebraics=[ocp.Variable("a")], algebraic_equations=lambda s, x, u, t, p, z: z.a - u.u)),
          ProblemDefinitionError, ("declares algebraics (a)", "dynamics() receives them as a fifth argument")),
        C("dae-no-algebraics", "algebraic_equations defined, no algebraics declared",
          solve(make(algebraic_equations=lambda s, x, u, t, p, z: z)), ProblemDefinitionError,
          ("defines algebraic_equations()", "declares no algebraics")),
        C("dae-not-index-1", "an algebraic equation without the algebraic state (0 = x - 1)",
          solve(dae(algebraic_equations=lambda s, x, u, t, p, z: x.x - 1.0)), AlgebraicIndexError,
          ("not of index 1", "algebraic_equations[0] depend(s) on no algebraic state")),
        C("dae-singular-guess", "an algebraic equation singular at the guess (0 = x a - u, x(0) = 0)",
          solve(dae(algebraic_equations=lambda s, x, u, t, p, z: x.x * z.a - u.u), transcription="lgr"),
          AlgebraicIndexError, ("singular at the initial guess", "t = 0", "algebraic_equations[0]")),
        C("dae-dependent-final", "the pendulum with all four final states fixed (two are dependent)",
          solve(_pendulum(final={"x": 0.0, "y": 1.0, "vx": 0.0, "vy": 0.0})), BoundsError,
          ("fixed final values of y, vy are dependent", "invariants[0], invariants[1]", "leave 2 of y, vy free")),
        # -- method options and solve arguments ------------------------------------------------
        C("nodes-zero", "nodes = 0", solve(nodes=0), MethodOptionError, ("nodes", ">= 1")),
        C("nodes-float", "nodes = 2.5", solve(nodes=2.5), MethodOptionError, ("nodes", "whole number")),
        C("intervals-zero", "intervals = 0", solve(intervals=0), MethodOptionError, ("intervals",)),
        C("mesh-negative", "mesh with a negative fraction", solve(mesh=[0.5, -0.5]), MethodOptionError,
          ("mesh fractions must be positive",)),
        C("nodes-list-length", "per-interval nodes of the wrong length", solve(nodes=[4, 4], intervals=3),
          MethodOptionError, ("2 values", "3 intervals")),
        C("unknown-transcription", "transcription 'gauss'", solve(transcription="gauss"),
          UnknownNameError, ("unknown transcription 'gauss'", "lg")),
        C("unknown-solver", "solver 'snopt'", lambda: ocp.solve(make(), solver="snopt"),
          UnknownNameError, ("unknown solver 'snopt'", "ipopt")),
        C("unknown-transform", "transform 'magic'", solve(transforms=["magic"]), UnknownNameError,
          ("unknown transform 'magic'",)),
        C("guess-mismatch", "a guess array without matching times",
          solve(guess={"t": [0, 1, 2], "states": {"x": [0, 1]}}), MethodOptionError,
          ("guess of 'x'", "2 values", "3")),
        C("unknown-option", "solver option max_iters for sqp (its option is max_iter)",
          solve(solver="sqp", max_iters=5), MethodOptionError,
          ("solver 'sqp' has no option 'max_iters'", "did you mean 'max_iter'?", "its options are:")),
        C("ipopt-unknown-option", "IPOPT option tolerance (IPOPT's is tol)",
          solve(solver="ipopt", tolerance=1e-9), MethodOptionError,
          ("solver 'ipopt' has no option 'tolerance'", "nor is it one of IPOPT's")),
        C("ipopt-compiled-value", "IPOPT option compiled='yes' (it takes False, True or 'auto')",
          solve(solver="ipopt", compiled="yes"), MethodOptionError,
          ("option compiled takes true or false, 'auto'", "'yes'")),
        C("ipopt-compiled-no-compiler", "IPOPT option compiled=True with a compiler that does not exist",
          solve(solver="ipopt", compiled=True, compiler="/nonexistent/cc"), MethodOptionError,
          ("compiled=True", "'/nonexistent/cc' is not found", "compiled='auto'")),
        C("guess-unknown-key", "a guess dict with the key 'state' (for 'states')",
          solve(guess={"state": {"x": 0.0}}), MethodOptionError,
          ("unknown key(s) 'state'", "states, controls")),
        C("guess-unknown-name", "a guess of a state 'speed' that the problem does not have",
          solve(guess={"states": {"speed": 1.0}}), MethodOptionError,
          ("'speed' under 'states'", "the states are: x, v")),
        # -- CLI input ------------------------------------------------------------------------
        C("param-syntax", "--param without '='", _params(["noequals"]), ParamError, ("NAME=VALUE",)),
        C("param-unknown", "--param bogus=1", _params(["bogus=1"]), ParamError,
          ("no setting 'bogus'", "omega_max=")),
        C("param-type", "--param omega_max=fast", _params(["omega_max=fast"]), ParamError,
          ("expects a number",)),
        C("param-length", "--param target=1,2", _params(["target=1,2"]), ParamError, ("expects 3 values",)),
        C("param-empty", "--param omega_max=", _params(["omega_max="]), ParamError, ("has no value",)),
        C("unknown-problem", "ocp solve no-such-problem",
          lambda: ocp.registry.get("problems", "no-such-problem"), UnknownNameError,
          ("unknown problem 'no-such-problem'", "quadrotor")),
        # -- solution files -------------------------------------------------------------------
        C("file-truncated", "a truncated solution file", _file(f"{tmpdir}/trunc.json", '{"format": "ocp'),
          SolutionFileError, ("truncated or corrupt",)),
        C("file-foreign", "a JSON file that is not a solution", _file(f"{tmpdir}/foreign.json", "[1, 2]"),
          SolutionFileError, ("not an ocpkit solution file",)),
        C("file-newer", "a solution file of a newer format version",
          _file(f"{tmpdir}/newer.json", json.dumps({"format": "ocpkit-solution", "format_version": 99})),
          SolutionFileError, ("format version 99", "upgrade")),
        C("file-missing-field", "a solution file with a field missing",
          _file(f"{tmpdir}/partial.json", json.dumps({"format": "ocpkit-solution", "format_version": 1})),
          SolutionFileError, ("missing or has a malformed field",)),
        C("file-absent", "a solution file that does not exist",
          lambda: ocp.load_solution(f"{tmpdir}/does-not-exist.json"), SolutionFileError,
          ("no solution file",)),
    ] + _capability_cases() + _mission_cases() + _measurement_cases() + _robustness_cases(tmpdir)


class _Leg(ocp.OptimalControlProblem):
    """A leg of a minimum-time double integrator (for the multi-phase cases)."""

    def __init__(self, name, initial=None, final=None, t0=None, tf=None, position="x"):
        self.name = name
        self.states = [ocp.Variable(position, -10, 10), ocp.Variable("v", -10, 10)]
        self.controls = [ocp.Variable("u", -1, 1)]
        self.initial, self.final = dict(initial or {}), dict(final or {})
        self.t0 = ocp.FreeTime(0.0, 20.0, 1.0) if t0 is None else t0
        self.tf = ocp.FreeTime(0.1, 40.0, 2.0) if tf is None else tf

    def dynamics(self, x, u, t, p):
        return ca.vertcat(x[1], u[0])

    def terminal_cost(self, t0, x0, tf, xf, p):
        return tf


def mission(phases=None, links=None, **attrs):
    """A valid two-phase mission (accelerate to x = 0.5, then brake to rest at x = 1), or
    one with some parts replaced."""
    if phases is None:
        phases = {"acc": _Leg("acc", {"x": 0, "v": 0}, {"x": 0.5}, t0=0.0),
                  "brake": _Leg("brake", {}, {"x": 1, "v": 0})}
    if links is None:
        links = [ocp.Link("acc", "brake")]
    cls = type("M", (ocp.MultiPhaseProblem,), attrs)
    return cls(phases=phases, links=links)


def _mission_cases():
    C = Case
    two = {"acc": _Leg("acc", {"x": 0, "v": 0}, {"x": 0.5}, t0=0.0), "brake": _Leg("brake", {}, {"x": 1, "v": 0})}
    three = dict(two, coast=_Leg("coast"))
    return [
        C("mp-no-phases", "a multi-phase problem without phases", solve(mission(phases={})),
          ProblemDefinitionError, ("has no phases",)),
        C("mp-duplicate-phase", "two phases with the same name",
          solve(mission(phases=[("acc", _Leg("acc")), ("acc", _Leg("acc2"))])), ProblemDefinitionError,
          ("'acc'", "used twice")),
        C("mp-phase-class", "a phase given as a class", solve(mission(phases={"acc": _Leg})),
          ProblemDefinitionError, ("phase 'acc'", "not an instance")),
        C("mp-phase-error", "a phase with inverted bounds names the phase",
          solve(mission(phases={"acc": _Leg("acc", tf=ocp.FreeTime(5.0, 1.0)), "brake": _Leg("brake")})),
          BoundsError, ("phase 'acc'", "lower bound 5.0 > upper bound 1.0")),
        C("mp-link-unknown-phase", "a link to an unknown phase",
          solve(mission(links=[ocp.Link("acc", "brakes")])), ProblemDefinitionError,
          ("'brakes' is not a phase", "acc, brake")),
        C("mp-link-self", "a link from a phase to itself", solve(mission(links=[ocp.Link("acc", "acc")])),
          ProblemDefinitionError, ("links a phase to itself",)),
        C("mp-link-cycle", "links that form a cycle",
          solve(mission(phases=three, links=[ocp.Link("acc", "brake"), ocp.Link("brake", "coast"),
                                             ocp.Link("coast", "acc", time=False)])),
          ProblemDefinitionError, ("cycle", "acc -> brake -> coast -> acc")),
        C("mp-link-unknown-state", "a link naming a state one phase lacks",
          solve(mission(links=[ocp.Link("acc", "brake", states=["x", "y"])])), ProblemDefinitionError,
          ("'y' is not a state of phase 'acc'", "x, v")),
        C("mp-jump-unlinked", "a jump on a state the link does not make continuous",
          solve(mission(links=[ocp.Link("acc", "brake", states=["x"], jump={"v": 1.0})])),
          ProblemDefinitionError, ("jump names 'v'", "states=[...]")),
        C("mp-link-unmatched-state", "a state named differently in the two phases, neither mapped nor excluded",
          solve(mission(phases={"acc": two["acc"], "brake": _Leg("brake", {}, {"X": 1, "v": 0}, position="X")})),
          ProblemDefinitionError, ("link 'acc' -> 'brake'", "'x' of phase 'acc'", "'X' of phase 'brake'",
                                   "states={'x': 'X'}", "exclude=['x', 'X']")),
        C("mp-link-mapping-unknown", "a state mapping naming a state the phase lacks",
          solve(mission(phases={"acc": two["acc"], "brake": _Leg("brake", {}, {"X": 1, "v": 0}, position="X")},
                        links=[ocp.Link("acc", "brake", states={"x": "x"})])),
          ProblemDefinitionError, ("names 'x'", "not a state of phase 'brake'", "did you mean 'X'?")),
        C("mp-jump-unknown-state", "a jump on a name that is no state",
          solve(mission(links=[ocp.Link("acc", "brake", jump={"vel": 1.0})])), ProblemDefinitionError,
          ("jump names 'vel'", "not a state of phase 'acc' or 'brake'", "did you mean 'v'?")),
        C("mp-jump-not-dict", "a jump given as a number",
          solve(mission(links=[ocp.Link("acc", "brake", jump=-2000.0)])), ProblemDefinitionError,
          ("jump must be a dict", "got -2000.0")),
        C("mp-over-constrained", "a linked state fixed on both sides to different values",
          solve(mission(phases={"acc": _Leg("acc", {"x": 0, "v": 0}, {"x": 0.5}, t0=0.0),
                                "brake": _Leg("brake", {"x": 0.6}, {"x": 1, "v": 0})})),
          ProblemDefinitionError, ("'x' is over-constrained", "0.6 = 0.5")),
        C("mp-times-unordered", "a later phase with a fixed start before its predecessor can end",
          solve(mission(phases={"acc": _Leg("acc", {"x": 0, "v": 0}, {"x": 0.5}, t0=0.0),
                                "brake": _Leg("brake", {}, {"x": 1, "v": 0}, t0=0.0)})),
          BoundsError, ("cannot be ordered in time", "t0 = ocp.FreeTime")),
        C("mp-times-fixed-mismatch", "linked fixed times that differ",
          solve(mission(phases={"acc": _Leg("acc", {"x": 0, "v": 0}, {}, t0=0.0, tf=1.0),
                                "brake": _Leg("brake", {}, {"x": 1, "v": 0}, t0=2.0, tf=3.0)})),
          ProblemDefinitionError, ("times cannot be continuous", "tf = 1", "t0 = 2")),
        C("mp-objective-shape", "a mission objective that returns a vector",
          solve(mission(objective=lambda self, e: ca.vertcat(e["acc"].tf, e["brake"].tf))),
          EvaluationError, ("objective()", "scalar")),
        C("mp-events-shape", "an event without its upper bound",
          solve(mission(events=lambda self, e: [(e["brake"].tf - e["acc"].tf, 0.0)])),
          ProblemDefinitionError, ("events()", "(expression, lower, upper)")),
        C("mp-events-unknown-phase", "an event on a phase the mission lacks",
          solve(mission(events=lambda self, e: [(e["coast"].tf, 0.0, 1.0)])), ProblemDefinitionError,
          ("'coast' is not a phase",)),
        C("mp-transcription-dict", "a dict of transcriptions naming an unknown phase",
          solve(mission(), transcription={"acc": "lg", "brak": "lgr"}), MethodOptionError,
          ("transcription names 'brak'", "not a phase", "acc, brake")),
        C("mp-guess-dict", "a guess for an unknown phase", solve(mission(), guess={"coast": {}}),
          MethodOptionError, ("guess names 'coast'",)),
        C("mp-exact-penalty", "the exact-penalty transform on a multi-phase problem",
          solve(mission(), transforms=["exact-penalty"]), ProblemDefinitionError,
          ("cannot be applied to a multi-phase problem",)),
    ]


def _measured(**measurement):
    """The double integrator on a fixed horizon [0, 3] with one measurement of x."""
    spec = dict(t=[0.5, 1.5, 2.5], values=[0.1, 0.5, 0.9], output="x", sigma=0.1)
    spec.update(measurement)
    return make(tf=3.0, final={}, terminal_cost=lambda self, t0, x0, tf, xf, p: 0,
                measurements=[ocp.Measurement(**spec)])


def _measurement_cases():
    return [
        Case("meas-time-outside", "a measurement time after tf", solve(_measured(t=[0.5, 1.5, 3.5])),
             ProblemDefinitionError, ("measurement[0]", "t[2] = 3.5 lies outside the horizon [0, 3]")),
        Case("meas-free-horizon", "measurements on a free final time",
             solve(make(measurements=[ocp.Measurement(t=[0.5], values=[0.1], output="x")])),
             ProblemDefinitionError, ("t0 and tf must be fixed",)),
        Case("meas-shape", "two values for three measurement times", solve(_measured(values=[0.1, 0.5])),
             ProblemDefinitionError, ("values has shape (2,)", "shape (3,)")),
        Case("meas-sigma", "a standard deviation of zero", solve(_measured(sigma=0.0)),
             ProblemDefinitionError, ("sigma[0, 0] = 0", "positive finite")),
        Case("meas-output", "a measured output that is no state or control", solve(_measured(output="position")),
             ProblemDefinitionError, ("output 'position' is not a state or a control", "x, v")),
    ]


def _capability_cases():
    from problems.quadrotor import Quadrotor
    from ocp.errors import SolverError

    class NoBounds(Tripwire):
        name = "no-bounds"
        handles_bounds = False

    return [
        Case("backend-no-bounds", "a backend without bound handling on a bounded NLP",
             lambda: ocp.solve(make(), solver=NoBounds(), nodes=4), SolverError,
             ("'no-bounds' does not handle variable bounds",)),
        Case("slsqp-too-large", "SLSQP (dense) on an NLP above its size limit",
             lambda: ocp.solve(Quadrotor(), solver="slsqp", nodes=10, intervals=20), SolverError,
             ("'slsqp'", "at most 3000", "max_variables")),
    ]


# -- files, outputs, resources and the command line's inputs ---------------------------------
def _saved(tmpdir: str) -> dict:
    """A valid solution file's content (the double integrator, 4 nodes; solved once per folder)."""
    import pathlib

    path = pathlib.Path(tmpdir) / "valid.json"
    if not path.exists():
        ocp.solve(make(), nodes=4, verify=False).save(path)
    d = json.loads(path.read_text())
    d.pop("checksum")
    return d


def _edited(tmpdir: str, name: str, change, checksum: bool = True):
    """Load a copy of the valid file with ``change(d)`` applied and its checksum made to match
    (so the field checks find the edit), or the checksum of the original left (``checksum=False``)."""
    def run():
        import pathlib

        from ocp.files import content_checksum

        d = _saved(tmpdir)
        given = content_checksum(d)
        change(d)
        d["checksum"] = content_checksum(d) if checksum else given
        p = pathlib.Path(tmpdir) / name
        p.write_text(json.dumps(d, allow_nan=True))
        return ocp.load_solution(p)
    return run


class _RaisingCallback(ca.Callback):
    """A casadi.Callback whose evaluation raises (a table lookup out of range)."""

    def __init__(self):
        ca.Callback.__init__(self)
        self.construct("drag", {"enable_fd": True})

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def eval(self, arg):
        raise ValueError("drag table lookup out of range")


def _with_limit(limit: str, run):
    def limited():
        import os

        old = os.environ.get("OCPKIT_MEMORY_LIMIT")
        os.environ["OCPKIT_MEMORY_LIMIT"] = limit
        try:
            return run()
        finally:
            os.environ.pop("OCPKIT_MEMORY_LIMIT") if old is None else os.environ.__setitem__("OCPKIT_MEMORY_LIMIT", old)
    return limited


def _robustness_cases(tmpdir: str):
    import pathlib

    from ocp.bench import Selection, build_cases
    from ocp.bench.report import load_json
    from ocp.bench.runner import scheduler_address
    from ocp.errors import OutputPathError, PluginError, ResourceLimitError
    from ocp.files import check_file_target, check_folder_target
    from ocp.request import resolve_problem
    from problems.quadrotor_waypoints import QuadrotorWaypoints

    drag = _RaisingCallback()
    a_file = pathlib.Path(tmpdir) / "a-file.txt"
    deep = pathlib.Path(tmpdir) / "deep.json"

    def write_then(path, text, run):
        def go():
            path.write_text(text)
            return run()
        return go

    def digit(d):
        d["objective_min"] = d["objective_min"] * (1 + 1e-12)

    C = Case
    return [
        C("file-edited", "a solution file with one digit changed after it was written",
          _edited(tmpdir, "edited.json", digit, checksum=False), SolutionFileError,
          ("does not match its checksum",)),
        C("file-nan-tf", "a solution file with tf = NaN", _edited(tmpdir, "nan-tf.json", lambda d: d.update(tf=math.nan)),
          SolutionFileError, ("'tf' is nan, not a finite number",)),
        C("file-reversed-time", "a solution file whose node times run backwards",
          _edited(tmpdir, "reversed.json", lambda d: d["t"].update(__array__=d["t"]["__array__"][::-1])),
          SolutionFileError, ("'t' is not an increasing grid",)),
        C("file-bogus-status", "a solution file with status 'bogus'",
          _edited(tmpdir, "bogus.json", lambda d: d.update(status="bogus")), SolutionFileError,
          ("'status' is 'bogus'", "not one of optimal")),
        C("file-null-stats", "a solution file with stats null", _edited(tmpdir, "stats.json", lambda d: d.update(stats=None)),
          SolutionFileError, ("'stats' is NoneType, not a mapping",)),
        C("file-deep", "a 100,000-deep JSON file as a solution",
          write_then(deep, "[" * 100_000 + "]" * 100_000, lambda: ocp.load_solution(deep)), SolutionFileError,
          ("nested too deeply",)),
        C("file-other-problem", "a solution file loaded with another problem",
          lambda: (_saved(tmpdir), ocp.load_solution(pathlib.Path(tmpdir) / "valid.json",
                                                       problem=make(name="another")))[1],
          SolutionFileError, ("solution of problem 'di', but the problem given is 'another'",)),
        C("option-kind", "a number option given as text (--option tol=abc)",
          lambda: ocp.solve(make(), nodes=4, tol="abc"), MethodOptionError,
          ("option tol takes a number, got 'abc'",)),
        C("setting-raises", "a problem setting its constructor cannot take (speed_bound=0)",
          lambda: resolve_problem(QuadrotorWaypoints, speed_bound=0.0), ProblemDefinitionError,
          ("cannot create problem 'quadrotor-waypoints' with speed_bound=0.0", "ZeroDivisionError")),
        C("callback-raises", "a casadi.Callback in the dynamics that raises",
          solve(make(dynamics=lambda s, x, u, t, p: ca.vertcat(x[1], u[0] - drag(x[1]))), nodes=4),
          EvaluationError, ("problem 'di'", "the CasADi Callback 'drag' in dynamics() raised: drag table lookup out of range")),
        C("too-large", "10^6 LG intervals of 10 nodes (memory limit 16 GB)",
          _with_limit("16G", solve(nodes=10, intervals=1_000_000)), ResourceLimitError,
          ("32,000,004 variables", "167 GB", "16 GB of OCPKIT_MEMORY_LIMIT=16G")),
        C("bench-param-problem", "a bench --param for a problem the run does not have (nosuch.x=1)",
          lambda: build_cases(Selection(problems=["brachistochrone"], params={"nosuch": {"x": 1}})), ParamError,
          ("'nosuch' is not a problem of this run", "brachistochrone")),
        C("bench-param-setting", "a bench --param naming no setting of its problem",
          lambda: build_cases(Selection(problems=["quadrotor"], params={"quadrotor": {"speedbound": 1}})), ParamError,
          ("has no setting 'speedbound'", "did you mean 'speed_bound'?")),
        C("bench-compare-malformed", "a bench --compare file whose cases are not bench cases",
          write_then(pathlib.Path(tmpdir) / "cmp.json", '{"cases": [{"id": 1}]}',
                     lambda: load_json(pathlib.Path(tmpdir) / "cmp.json")), SolutionFileError,
          ("case 0 is not a bench case", "problem, transcription")),
        C("scheduler-malformed", "a --scheduler address without a port",
          lambda: scheduler_address("tcp://cluster"), MethodOptionError,
          ("is not the address of a Dask scheduler", "PROTOCOL://HOST:PORT")),
        C("json-to-folder", "--json naming a folder", lambda: check_file_target(tmpdir, "--json"),
          OutputPathError, ("is a folder; give a file path",)),
        C("plot-onto-file", "--plot naming a file",
          write_then(a_file, "x", lambda: check_folder_target(a_file, "--plot")), OutputPathError,
          ("is a file, not a folder",)),
        C("save-under-file", "--save below a file",
          write_then(a_file, "x", lambda: check_file_target(a_file / "s.json", "--save")), OutputPathError,
          ("cannot write --save", "choose a writable place")),
        C("module-off-path", "a problem module:Class whose module is not on the Python path",
          lambda: ocp.registry.get("problems", "no_such_module_here:Problem"), PluginError,
          ("No module named 'no_such_module_here'", "not on the Python path", "PYTHONPATH=.")),
    ]
