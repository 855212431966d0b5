"""Tests of ocp.transforms: terminal-conversion (seed paper Eq. 22-23), exact-penalty, time-normalisation.

Analytic references (double integrator x'' = u from rest to rest over distance d in time T):
min int u^2 dt = 12 d^2 / T^3, and d J*/d d = 24 d / T^3 (the multiplier of the final value).
"""

import json
import math

import casadi as ca
import numpy as np
import pytest

import ocp
from ocp import registry
from ocp.transforms import (
    Chain,
    ExactPenaltyConversion,
    TerminalConstraintConversion,
    TimeNormalisation,
    penalty_parameters,
)
from problems.quadrotor import CONDITION_I, CONDITION_II, Quadrotor


class TwoChannel(ocp.OptimalControlProblem):
    """Two independent double integrators, rest to rest over d1 and d2 in T = 1, min int u1^2 + u2^2."""

    name = "two-channel"

    def __init__(self, d1=1.0, d2=20.0, free_time=False, weight_l1=False, path=False):
        self.path = path
        self.states = [ocp.Variable("x1"), ocp.Variable("v1"), ocp.Variable("x2"), ocp.Variable("v2")]
        self.controls = [ocp.Variable("u1"), ocp.Variable("u2")]
        self.initial = {"x1": 0.0, "v1": 0.0, "x2": 0.0, "v2": 0.0}
        self.final = {"x1": d1, "v1": 0.0, "x2": d2, "v2": 0.0}
        self.free_time = free_time
        self.weight_l1 = weight_l1
        if free_time:
            self.tf = ocp.FreeTime(lower=0.5, upper=20.0, guess=3.0)
        else:
            self.tf = 1.0

    def dynamics(self, x, u, t, p):
        return ca.vertcat(x[1], u[0], x[3], u[1])

    def running_cost(self, x, u, t, p):
        return u[0] ** 2 + u[1] ** 2

    def path_constraints(self, x, u, t, p):
        # a time-dependent speed limit (active at the optimum): checks the time mapping of a transform
        return [(x[3] + 0.1 * t, -math.inf, 0.55)] if self.path else []

    def terminal_cost(self, t0, x0, tf, xf, p):
        out = tf if self.free_time else 0
        if self.weight_l1:                      # a deliberately non-smooth objective (positive control)
            out = out + ca.fabs(xf[0] - 1.0)
        return out


class FreeBoth(ocp.OptimalControlProblem):
    """Rest to rest over distance 1, free t0 and tf: J = (tf - t0) + int u^2 + (t0 - 0.5)^2.

    Optimum: t0 = 0.5, T = tf - t0 = sqrt(6), J = 8 / sqrt(6).
    """

    name = "free-both"
    states = [ocp.Variable("x"), ocp.Variable("v")]
    controls = [ocp.Variable("u")]
    initial = {"x": 0.0, "v": 0.0}
    final = {"x": 1.0, "v": 0.0}
    t0 = ocp.FreeTime(lower=-1.0, upper=2.0, guess=0.0)
    tf = ocp.FreeTime(lower=0.5, upper=10.0, guess=3.0)

    def dynamics(self, x, u, t, p):
        return ca.vertcat(x[1], u[0])

    def running_cost(self, x, u, t, p):
        return u[0] ** 2

    def terminal_cost(self, t0, x0, tf, xf, p):
        return (tf - t0) + (t0 - 0.5) ** 2


def has_fabs(nlp) -> bool:
    """Whether the expanded SX graph of the NLP's f and g contains an OP_FABS instruction."""
    e = nlp.expanded()
    f = ca.Function("fg", [e.x], [e.f, e.g])
    return any(f.instruction_id(k) == ca.OP_FABS for k in range(f.n_instructions()))


# -- Eq. 22: which constraints move, with which rho ----------------------------------------------

@pytest.mark.parametrize("target, rho", [(CONDITION_I, 2.0 / 100.0), (CONDITION_II, 2.0 / 300.0)])
def test_case2_picks_y_and_z_of_the_paper_conditions(target, rho):
    q = Quadrotor(target=target, position_bound=400.0)
    choice = penalty_parameters(q)
    assert choice.reference == "x" and choice.reference_value == 2.0
    assert set(choice.rho) == {"y", "z"}              # the zero velocity targets are never candidates
    assert choice.converted == pytest.approx({"y": rho, "z": rho}, rel=1e-15)
    new, data = TerminalConstraintConversion().apply(q)
    assert set(new.final) == {"x", "vx", "vy", "vz"}  # y and z left the fixed final values
    assert new.parameter_names == ["tc.y.plus", "tc.y.minus", "tc.z.plus", "tc.z.minus"]
    assert [(c["state"], c["weight"]) for c in data["converted"]] == [("y", rho), ("z", rho)]
    assert q.final["y"] == target[1] and q.parameter_names == []   # the original is untouched


def test_case1_leaves_the_problem_unchanged():
    q = Quadrotor(target=(20.0, 100.0, 100.0))          # rho = 0.2 >= 0.1
    assert penalty_parameters(q).converted == {}
    new, data = TerminalConstraintConversion().apply(q)
    assert new is q and data["case"] == 1
    p = TwoChannel(d1=5.0, d2=20.0)                      # rho = 0.25
    new, _ = TerminalConstraintConversion().apply(p)
    assert new is p
    # a threshold is an option: 0.3 makes the same problem Case 2
    new, data = TerminalConstraintConversion(threshold=0.3).apply(p)
    assert [c["state"] for c in data["converted"]] == ["x2"] and data["converted"][0]["rho"] == 0.25


def test_options_weights_and_errors():
    q = Quadrotor(target=CONDITION_I)
    _, data = TerminalConstraintConversion(weights={"z": 0.5}, scale=2.0).apply(q)
    assert {c["state"]: c["weight"] for c in data["converted"]} == {"y": 0.04, "z": 1.0}
    with pytest.raises(ocp.MethodOptionError, match="'vx'"):
        TerminalConstraintConversion(weights={"vx": 1.0}).apply(q)
    with pytest.raises(ocp.ProblemDefinitionError, match="'phi'"):
        penalty_parameters(q, states=["x", "phi"])
    with pytest.raises(ocp.MethodOptionError, match="factor must be > 1"):
        ExactPenaltyConversion(factor=1.0)
    assert registry.get("transforms", "terminal-conversion") is TerminalConstraintConversion
    assert set(registry.available("transforms")) >= {"terminal-conversion", "exact-penalty",
                                                     "time-normalisation"}


# -- smoothness -------------------------------------------------------------------------------------

def test_converted_nlp_is_smooth():
    from transcriptions.lg import LG

    new, _ = TerminalConstraintConversion().apply(Quadrotor(target=CONDITION_I))
    tp = LG(nodes=8).transcribe(ocp.compile_problem(new))
    assert not has_fabs(tp.nlp)
    # the check does see a fabs when there is one
    tp = LG(nodes=8).transcribe(ocp.compile_problem(TwoChannel(weight_l1=True)))
    assert has_fabs(tp.nlp)


# -- apply then invert: a solution of the original problem ----------------------------------------

def test_conversion_round_trip_analytic(tmp_path):
    p = TwoChannel(d1=1.0, d2=20.0)                      # rho_x2 = 1/20 = 0.05 < 0.1
    base = ocp.solve(p, nodes=10)
    assert base.objective == pytest.approx(12 * (1 + 400), rel=1e-10)
    lam = base.extras["lam_x_final"]
    assert abs(lam[2]) == pytest.approx(24 * 20, rel=1e-8)   # dJ*/dd2 = 24 d2
    assert abs(lam[0]) == pytest.approx(24 * 1, rel=1e-8)

    sol = ocp.solve(p, nodes=10, transforms=["terminal-conversion"])
    # penalised problem: min 12 + 12 d^2 + 0.05 |20 - d| -> d = 0.05 / 24
    d = 0.05 / 24
    assert sol.success
    assert sol.states["x2"][-1] == pytest.approx(d, rel=1e-6)
    assert sol.extras["penalised_objective"] == pytest.approx(13 - 0.05 ** 2 / 48, rel=1e-9)
    assert sol.objective == pytest.approx(12 + 12 * d ** 2, rel=1e-9)   # the ORIGINAL objective
    # the solution refers to the original problem
    assert sol.problem_name == "two-channel"
    assert sol.parameter_names == [] and sol.parameter_values.size == 0
    assert sol.state_names == ["x1", "v1", "x2", "v2"]
    assert sol.model.final_index.tolist() == [0, 1, 2, 3]
    v = sol.verify()
    assert v["boundary_errors"]["final:x2"] == pytest.approx(20 - d, rel=1e-6)
    assert v["terminal_error"] == pytest.approx(20 - d, rel=1e-6)      # the miss distance
    assert v["boundary_errors"]["final:x1"] < 1e-9
    rec = sol.transforms[0]
    assert rec["name"] == "terminal-conversion" and rec["case"] == 2
    c = rec["converted"][0]
    assert (c["state"], c["rho"], c["weight"]) == ("x2", 0.05, 0.05)
    assert c["miss"] == pytest.approx(d - 20, rel=1e-6)
    # the record survives save/load
    sol.save(tmp_path / "s.json")
    back = ocp.load_solution(tmp_path / "s.json")
    assert back.transforms == json.loads(json.dumps(sol.transforms))


def test_exact_penalty_recovers_the_constrained_optimum():
    p = TwoChannel(d1=1.0, d2=20.0)
    sol = ocp.solve(p, nodes=10, transforms=[ExactPenaltyConversion(solve_options={"nodes": 10})])
    rec = sol.transforms[0]
    assert rec["name"] == "exact-penalty"
    assert abs(rec["multipliers"]["x2"]) == pytest.approx(480, rel=1e-8)
    assert rec["converted"][0]["weight"] == pytest.approx(960, rel=1e-8)
    assert sol.objective == pytest.approx(4812, rel=1e-9)
    assert sol.verify()["terminal_error"] <= 1e-6
    c = rec["converted"][0]
    assert abs(c["s_plus"]) < 1e-7 and abs(c["s_minus"]) < 1e-7       # both slacks at 0 (bound relaxation)
    # the same weights without the factor margin (weight = rho = 0.05) are not exact
    conv = ocp.solve(p, nodes=10, transforms=["terminal-conversion"])
    assert conv.verify()["terminal_error"] > 19


def test_time_normalisation_round_trip():
    p = TwoChannel(d1=1.0, d2=1.0, free_time=True)
    # J = T + 24 / T^3 -> T = 72^(1/4), J = T + 24 / T^3
    T = 72 ** 0.25
    ref = ocp.solve(p, nodes=10)
    sol = ocp.solve(p, nodes=10, transforms=["time-normalisation"])
    assert sol.success and ref.tf == pytest.approx(T, rel=1e-8)
    assert sol.tf == pytest.approx(T, rel=1e-8) and sol.t0 == 0.0
    assert sol.objective == pytest.approx(T + 24 / T ** 3, rel=1e-9)
    assert sol.t[0] == 0.0 and sol.t[-1] == pytest.approx(sol.tf, rel=1e-14)
    np.testing.assert_allclose(sol.t, ref.t, rtol=1e-7)
    np.testing.assert_allclose(sol.state_values, ref.state_values, atol=1e-7)
    np.testing.assert_allclose(sol.interpolate([0.3, 1.7])["states_array"],
                               ref.interpolate([0.3, 1.7])["states_array"], atol=1e-7)
    assert sol.parameter_names == [] and sol.transforms[0]["free"] == ["tf"]
    assert sol.verify()["terminal_error"] < 1e-9
    assert sol.verify()["propagation_error"] < 1e-8
    # free t0 and tf
    fb = ocp.solve(FreeBoth(), nodes=10, transforms=[TimeNormalisation()])
    assert fb.t0 == pytest.approx(0.5, abs=1e-7)
    assert fb.tf - fb.t0 == pytest.approx(math.sqrt(6), rel=1e-8)
    assert fb.objective == pytest.approx(8 / math.sqrt(6), rel=1e-9)
    assert fb.segments[0].t_start == pytest.approx(fb.t0) and fb.segments[-1].t_end == pytest.approx(fb.tf)


def test_time_normalisation_maps_path_constraints():
    p = TwoChannel(d1=1.0, d2=1.0, free_time=True, path=True)
    ref = ocp.solve(p, nodes=15)
    sol = ocp.solve(p, nodes=15, transforms=["time-normalisation"])
    free = ocp.solve(TwoChannel(d1=1.0, d2=1.0, free_time=True), nodes=15)
    assert ref.success and sol.success
    assert ref.tf > free.tf + 1e-3                      # the constraint is active
    assert sol.tf == pytest.approx(ref.tf, rel=1e-8)
    assert sol.objective == pytest.approx(ref.objective, rel=1e-9)
    np.testing.assert_allclose(sol.state_values, ref.state_values, atol=1e-7)
    assert sol.verify()["max_path_violation_nodes"] < 1e-7      # enforced at the nodes
    # between the nodes the transformed and the direct solution cut the constraint alike
    assert sol.verify()["max_path_violation"] == pytest.approx(ref.verify()["max_path_violation"], rel=1e-4)


def test_cli_unknown_transform_is_a_one_line_error(capsys):
    from ocp.cli import main

    assert main(["solve", "quadrotor", "--transform", "terminal-convertion", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "terminal-convertion" in err and "terminal-conversion" in err


def test_protocol_by_hand():
    """apply -> solve the new problem -> invert, without the solve front end."""
    p = TwoChannel(d1=1.0, d2=20.0, free_time=True)
    t = TimeNormalisation()
    assert t.accepts(p)
    new, data = t.apply(p)
    assert isinstance(p.tf, ocp.FreeTime) and p.parameter_names == []     # the original is untouched
    raw = ocp.solve(new, nodes=10)
    assert raw.tf == 1.0 and raw.parameter_names == ["time.tf"]
    sol = t.invert(raw, data)
    assert sol.model.tf.free and sol.model.parameter_names == []           # linked to the original
    assert sol.tf == pytest.approx(raw.parameters["time.tf"], rel=1e-15)
    assert sol.verify()["terminal_error"] < 1e-9
    assert raw.parameter_names == ["time.tf"] and raw.tf == 1.0            # invert does not modify its input
    # Case 1 keeps the model link too
    q = TwoChannel(d1=5.0, d2=20.0)
    new, data = TerminalConstraintConversion().apply(q)
    s1 = TerminalConstraintConversion().invert(ocp.solve(new, nodes=10), data)
    assert s1.transforms[0]["case"] == 1 and s1.transforms[0]["converted"] == []
    assert s1.verify()["terminal_error"] < 1e-9


def test_chain_inverts_in_reverse_order():
    p = TwoChannel(d1=1.0, d2=20.0, free_time=True)
    chain = Chain([TerminalConstraintConversion(), TimeNormalisation()])
    new, data = chain.apply(p)
    assert new.tf == 1.0 and new.parameter_names == ["tc.x2.plus", "tc.x2.minus", "time.tf"]
    both = ocp.solve(p, nodes=10, transforms=[chain])
    one = ocp.solve(p, nodes=10, transforms=["terminal-conversion"])
    assert [r["name"] for r in both.transforms] == ["terminal-conversion", "time-normalisation"]
    assert both.parameter_names == []
    assert both.objective == pytest.approx(one.objective, rel=1e-7)
    assert both.tf == pytest.approx(one.tf, rel=1e-7)
    assert both.verify()["terminal_error"] == pytest.approx(one.verify()["terminal_error"], rel=1e-6)


# -- the quadrotor of the paper ---------------------------------------------------------------------

def test_quadrotor_conversion_via_cli(tmp_path):
    from ocp.cli import main

    out = tmp_path / "r.json"
    rc = main(["solve", "quadrotor", "--nodes", "30", "--transform", "terminal-conversion",
               "--json", str(out), "--quiet", "--save", str(tmp_path / "s.json")])
    assert rc == 0
    r = json.loads(out.read_text())
    sol = ocp.load_solution(tmp_path / "s.json")
    miss = {c["state"]: c["miss"] for c in sol.transforms[0]["converted"]}
    assert set(miss) == {"y", "z"}
    # rho = 0.02 is below the terminal multiplier of z (~0.084 s/m), so the penalty is not exact:
    # the vehicle stops short and the terminal error reports the miss
    assert r["terminal_error"] == pytest.approx(max(abs(m) for m in miss.values()), rel=1e-9)
    assert r["terminal_error"] > 10
    assert r["objective"] == pytest.approx(r["final_time"], rel=1e-12)   # the original J = tf
    assert sol.extras["penalised_objective"] < 12.5507                   # below the constrained optimum


def test_quadrotor_exact_penalty_is_exact():
    q = Quadrotor(target=CONDITION_I)
    sol = ocp.solve(q, nodes=30, transforms=[ExactPenaltyConversion(warm_start=True,
                                                                    solve_options={"nodes": 30})])
    rec = sol.transforms[0]
    assert rec["first_solve"]["objective"] == pytest.approx(12.5507, abs=1e-4)
    assert all(c["weight"] > abs(c["multiplier"]) for c in rec["converted"])
    assert sol.verify()["terminal_error"] <= 1e-6
    assert sol.objective == pytest.approx(rec["first_solve"]["objective"], rel=1e-7)
