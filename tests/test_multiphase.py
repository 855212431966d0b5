"""Multi-phase problems: composition of single-phase blocks, links, events, per-phase methods."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import ocp


class Leg(ocp.OptimalControlProblem):
    """One leg of the rest-to-rest minimum-time double integrator (|u| <= 1)."""

    def __init__(self, name, initial, final, t0=0.0, minimum_time=False):
        self.name = name
        self.states = [ocp.Variable("x", -10, 10), ocp.Variable("v", -10, 10)]
        self.controls = [ocp.Variable("u", -1, 1)]
        self.initial, self.final, self.t0 = dict(initial), dict(final), t0
        self.tf = ocp.FreeTime(0.1, 20.0, 2.0)
        self.minimum_time = minimum_time

    def dynamics(self, x, u, t, p):
        return ca.vertcat(x[1], u[0])

    def terminal_cost(self, t0, x0, tf, xf, p):
        return tf if self.minimum_time else 0


def two_legs() -> ocp.MultiPhaseProblem:
    """0 -> 1 at rest in minimum time (tf* = 2), split where x = 0.5 (the switch, t = 1)."""
    return ocp.MultiPhaseProblem(
        phases={"accelerate": Leg("accelerate", {"x": 0, "v": 0}, {"x": 0.5}),
                "brake": Leg("brake", {}, {"x": 1, "v": 0}, ocp.FreeTime(0, 20, 1.0), minimum_time=True)},
        links=[ocp.Link("accelerate", "brake")])


@pytest.mark.parametrize("transcription", ["lg", "lgr", "trapezoidal", "hermite-simpson"])
def test_two_legs_reach_the_analytic_minimum_time(transcription):
    sol = ocp.solve(two_legs(), transcription=transcription, nodes=6, intervals=4)
    assert sol.success, sol.message
    assert isinstance(sol, ocp.MultiPhaseSolution)
    assert sol.final_time == pytest.approx(2.0, rel=1e-6)
    assert sol.objective == pytest.approx(2.0, rel=1e-6)
    assert sol.phases["accelerate"].tf == pytest.approx(1.0, rel=1e-6)
    v = sol.verify()
    assert max(v["link_errors"].values()) < 1e-9
    assert v["terminal_error"] < 1e-9
    assert set(v["link_errors"]) == {"accelerate->brake:x", "accelerate->brake:v", "accelerate->brake:time"}


def test_mixed_transcriptions_per_phase():
    sol = ocp.solve(two_legs(), transcription={"accelerate": "lg", "brake": "hermite-simpson"},
                    nodes={"accelerate": 5, "brake": 10}, intervals=4)
    assert sol.success
    assert sol.phases["accelerate"].transcription == "lg"
    assert sol.phases["brake"].transcription == "hermite-simpson"
    assert sol.final_time == pytest.approx(2.0, rel=1e-6)


def test_save_load_plot_round_trip(tmp_path):
    mission = two_legs()
    sol = ocp.solve(mission, transcription="lgr", nodes=5, intervals=3)
    sol.save(tmp_path / "m.json")
    back = ocp.load_solution(tmp_path / "m.json", mission)
    assert isinstance(back, ocp.MultiPhaseSolution)
    assert back.objective == sol.objective and back.phase_names == ["accelerate", "brake"]
    np.testing.assert_array_equal(back.phases["brake"].state_values, sol.phases["brake"].state_values)
    assert back.verify(refresh=True)["terminal_error"] == pytest.approx(sol.verify()["terminal_error"], abs=1e-12)
    figs = sol.plot(tmp_path / "fig")
    assert set(figs) == {"states", "controls"}
    assert {p.rsplit("/", 1)[-1] for p in figs.paths} == {"states.png", "controls.png"}
    assert figs["states"].axes[0].get_title() == "x"      # matplotlib figures, not only files
    assert sol.plot()["controls"].axes and not sol.plot().paths
    with pytest.raises(ocp.SolutionFileError, match="multi-phase"):
        ocp.load_solution(tmp_path / "m.json", Leg("x", {}, {}))


class BangLeg(Leg):
    """A leg of the minimum-time double integrator 0 -> 2 with the switch inside the second leg."""


def bang_mission():
    # phase 1: 0 -> 0.5 (all acceleration); phase 2: 0.5 -> 2 at rest, the switch at x = 1 inside it
    return ocp.MultiPhaseProblem(
        phases={"first": Leg("first", {"x": 0, "v": 0}, {"x": 0.5}),
                "second": Leg("second", {}, {"x": 2, "v": 0}, ocp.FreeTime(0, 20, 1.0), minimum_time=True)})


def test_per_phase_mesh_refinement_converges_on_a_bang_bang_mission():
    sol = ocp.solve(bang_mission(), transcription="lgr", mesh_tolerance=1e-7)
    assert sol.success and sol.stats["mesh_converged"], sol.message
    # tf* = 2 sqrt(2): accelerate to x = 1, brake to x = 2
    assert sol.final_time == pytest.approx(2 * np.sqrt(2), rel=1e-7)
    hist = sol.mesh_history
    assert len(hist) >= 2 and set(hist[-1]["phases"]) == {"first", "second"}
    # the second phase (with the switch) was refined, each phase has its own history
    assert sol.phases["second"].mesh_history[-1]["max_error"] <= 1e-7
    assert len(sol.phases["first"].mesh_history) == len(hist)


@pytest.mark.parametrize("solver", ["slsqp", "sqp", "pyomo", "scp"])
@pytest.mark.parametrize("problem", ["miser3", "two-legs"])
def test_every_backend_reaches_ipopts_optimum(solver, problem):
    prob = two_legs() if problem == "two-legs" else "miser3"
    kw = dict(transcription="lgr", nodes=5, intervals=3) if problem == "two-legs" else \
        dict(transcription="lgr", nodes=8)
    ref = ocp.solve(prob, solver="ipopt", **kw)
    sol = ocp.solve(prob, solver=solver, **kw)
    assert ref.success and sol.success, (solver, sol.status, sol.message)
    assert abs(sol.objective - ref.objective) <= 1e-6 * abs(ref.objective)
    assert sol.verify()["terminal_error"] < 1e-6


@pytest.mark.parametrize("transcription, nodes", [("lg", 6), ("lgr", 6), ("hermite-simpson", 10),
                                                  ("trapezoidal", 40)])
@pytest.mark.parametrize("name", ["orbit-raising", "brachistochrone"])
def test_a_three_phase_split_has_the_unsplit_optimum(name, transcription, nodes):
    """Cut at 1/3 and 2/3 with 2 intervals per phase against 6 intervals unsplit: the same mesh
    points.  The pseudospectral and Hermite-Simpson NLPs are then the same problem (measured
    equal to 1e-12); trapezoidal has one more control at each cut (each phase its own), which
    changes the NLP by O(h^3): 2.8e-8 at 40 segments per interval."""
    from ocp.multiphase.split import split

    base = ocp.registry.get("problems", name)()
    whole = ocp.solve(base, transcription=transcription, nodes=nodes, intervals=6, tol=1e-11)
    parts = ocp.solve(split(base, [1 / 3, 2 / 3]), transcription=transcription, nodes=nodes, intervals=2,
                      tol=1e-11)
    assert whole.success and parts.success
    assert abs(parts.objective - whole.objective) <= 1e-7 * abs(whole.objective)
    assert parts.final_time == pytest.approx(whole.final_time, rel=1e-7)
    assert len(parts.phases) == 3


def test_a_split_mixes_transcriptions_across_its_phases():
    from ocp.multiphase.split import split

    base = ocp.registry.get("problems", "brachistochrone")()
    sol = ocp.solve(split(base, [0.3, 0.7]), transcription={"p0": "lg", "p1": "lgr", "p2": "hermite-simpson"},
                    nodes={"p0": 8, "p1": 8, "p2": 20}, intervals=3)
    assert sol.success and sol.transcription == "lg+lgr+hermite-simpson"
    assert sol.objective == pytest.approx(base.published_optimum, rel=1e-8)
    assert max(sol.verify()["link_errors"].values()) < 1e-10


def test_a_registered_mission_works_with_the_cli_and_the_bench(tmp_path, capsys):
    import json

    from ocp.cli import main

    assert main(["solve", "miser3", "--json", str(tmp_path / "s.json"), "--quiet"]) == 0
    data = json.loads((tmp_path / "s.json").read_text())
    from ocp.cli import JSON_KEYS

    assert set(JSON_KEYS) <= set(data) and data["success"] is True
    assert data["objective"] == pytest.approx(0.9205314414730035, rel=1e-10)
    assert data["nodes"] == {"before": 12, "after": 12}
    assert main(["list"]) == 0 and "miser3" in capsys.readouterr().out
    rc = main(["bench", "--problems", "miser3", "--transcriptions", "lg,lgr", "--solvers", "ipopt",
               "--nodes", "default,6", "--out", str(tmp_path / "bench"), "--no-figures", "--jobs", "1"])
    assert rc == 0
    res = json.loads((tmp_path / "bench" / "results.json").read_text())
    assert len(res["cases"]) == 4
    assert all(c["status"] == "optimal" and c["within_tolerance"] for c in res["cases"])


class Drift(ocp.OptimalControlProblem):
    """x' = u + c with the shared parameter c, cost int u^2."""

    def __init__(self, name, initial, final, t0, tf):
        self.name = name
        self.states = [ocp.Variable("x", -5, 5)]
        self.controls = [ocp.Variable("u", -5, 5)]
        self.parameters = [ocp.Variable("c", 0, 10, guess=3.0)]
        self.initial, self.final, self.t0, self.tf = initial, final, t0, tf

    def dynamics(self, x, u, t, p):
        return ca.vertcat(u[0] + p[0])

    def running_cost(self, x, u, t, p):
        return u[0] ** 2


class JumpMission(ocp.MultiPhaseProblem):
    """x(0) = 0, a jump of +0.5 at the link, x(2) = 1.5; the times pinned by events.

    The controls displace x by 1 over 2 s, so u + c = 0.5 throughout and
    J(c) = 2 (0.5 - c)^2 + (c - 2)^2 (the mission term), minimal at c = 1: J* = 1.5,
    x(tf_a) = 0.5 with tf_a = 1.
    """

    def __init__(self):
        super().__init__(
            phases={"a": Drift("a", {"x": 0.0}, {}, 0.0, ocp.FreeTime(0.0, 5.0, 1.2)),
                    "b": Drift("b", {}, {"x": 1.5}, ocp.FreeTime(0.0, 5.0, 1.2), ocp.FreeTime(0.0, 5.0, 2.5))},
            links=[ocp.Link("a", "b", jump={"x": 0.5})], parameters=[ocp.Variable("c", 0, 10, guess=3.0)])

    def events(self, ends):
        return [(ends["b"].tf - ends["a"].t0, 2.0, 2.0), (ends["a"].tf, 1.0, 1.0)]

    def objective(self, ends):
        return (ends.p["c"] - 2.0) ** 2


@pytest.mark.parametrize("transcription", ["lg", "lgr", "trapezoidal", "hermite-simpson"])
def test_jumps_shared_parameters_events_and_a_mission_objective(transcription):
    sol = ocp.solve(JumpMission(), transcription=transcription, nodes=5, intervals=2)
    assert sol.success
    assert sol.objective == pytest.approx(1.5, rel=1e-8)
    assert sol.parameters["c"] == pytest.approx(1.0, rel=1e-7)
    for ph in sol.phases.values():
        assert ph.parameters["c"] == pytest.approx(1.0, rel=1e-7)     # one shared value
    a, b = sol.phases["a"], sol.phases["b"]
    assert a.tf == pytest.approx(1.0, abs=1e-9) and b.tf == pytest.approx(2.0, abs=1e-9)
    assert a.states["x"][-1] == pytest.approx(0.5, abs=1e-8)
    assert b.states["x"][0] == pytest.approx(1.0, abs=1e-8)           # after the jump
    v = sol.verify()
    assert v["link_errors"]["a->b:x"] < 1e-10 and max(v["event_errors"].values()) < 1e-10
    assert set(sol.extras["lam_links"]["a->b"]) == {"x", "time"}


def test_transforms_apply_per_phase():
    t = ocp.solve(two_legs(), transcription="lgr", nodes=6, intervals=4, transforms=["time-normalisation"])
    assert t.success and t.final_time == pytest.approx(2.0, rel=1e-7)
    # the links hold on the original time axis (the transform's times are parameters)
    assert t.phases["brake"].t0 == pytest.approx(t.phases["accelerate"].tf, abs=1e-12)
    assert [r["name"] for r in t.phases["brake"].transforms] == ["time-normalisation"]
    c = ocp.solve(two_legs(), transcription="lgr", nodes=6, intervals=4, transforms=["terminal-conversion"])
    assert c.success
    assert [r["name"] for r in c.phases["brake"].transforms] == ["terminal-conversion"]
    assert c.phases["accelerate"].transforms == []                    # the last phase only


def test_guess_from_an_earlier_mission_solution():
    first = ocp.solve(two_legs(), transcription="lgr", nodes=6, intervals=4)
    again = ocp.solve(two_legs(), transcription="lg", nodes=8, intervals=3, guess=first)
    cold = ocp.solve(two_legs(), transcription="lg", nodes=8, intervals=3)
    assert again.success and again.final_time == pytest.approx(2.0, rel=1e-7)
    assert again.stats["iterations"] < cold.stats["iterations"]
