"""Solution fields, save/load, plots, and the `ocp` CLI."""

import json
import subprocess
import sys

import numpy as np
import pytest

import ocp
from analytic import Brachistochrone, LinearQuadratic
from ocp.cli import JSON_KEYS, main


@pytest.fixture(scope="module")
def brach():
    return ocp.solve(Brachistochrone(), nodes=12, intervals=2)


def test_solution_fields(brach):
    s = brach
    assert s.status == "optimal" and s.success
    assert s.objective == s.final_time
    assert set(s.states) == {"x", "y", "v"} and set(s.controls) == {"theta"}
    assert s.t.shape == s.states["x"].shape == s.controls["theta"].shape
    assert np.all(np.diff(s.t) > 0)
    for key in ("iterations", "wall_time_s", "solve_time_s", "n_variables", "n_constraints"):
        assert key in s.stats
    assert s.stats["n_variables"] == 3 * len(s.t) + len(s.t_controls) + 1
    with pytest.raises(KeyError, match="not one of x, y, v"):
        s.states["z"]


def test_interpolate_matches_nodes(brach):
    out = brach.interpolate(brach.t)
    assert np.allclose(out["states"]["x"], brach.states["x"], atol=1e-12)
    tc = brach.t_controls
    assert np.allclose(brach.interpolate(tc)["controls"]["theta"], brach.control_values_colloc[:, 0], atol=1e-12)


def test_save_load_round_trip_is_exact(brach, tmp_path):
    brach.verify()
    path = tmp_path / "sol.json"
    brach.save(path)
    back = ocp.load_solution(path)
    for name in ("t", "state_values", "control_values_colloc", "colloc_index", "parameter_values"):
        a, b = getattr(brach, name), getattr(back, name)
        assert a.dtype == b.dtype and np.array_equal(a, b)
    assert back.objective == brach.objective and back.status == brach.status
    assert back.stats == brach.stats
    # the file's figures as stored; verify() recomputes them (with the problem attached)
    assert back.stored_verification == brach.verification and back.verification is None
    for sa, sb in zip(brach.segments, back.segments):
        assert np.array_equal(sa.state_values, sb.state_values)
    assert np.array_equal(back.interpolate([0.3])["states_array"], brach.interpolate([0.3])["states_array"])


def test_load_links_problem_for_verify(brach, tmp_path):
    path = tmp_path / "s.json"
    brach.save(path)
    with pytest.raises(RuntimeError, match="not linked"):
        ocp.load_solution(path).verify(refresh=True)
    v = ocp.load_solution(path, problem=Brachistochrone()).verify(refresh=True)
    assert v["terminal_error"] < 1e-9


def test_corrupt_and_newer_files_are_refused(brach, tmp_path):
    path = tmp_path / "s.json"
    brach.save(path)
    text = path.read_text()
    (tmp_path / "trunc.json").write_text(text[: len(text) // 2])
    with pytest.raises(ocp.SolutionFileError, match="truncated or corrupt"):
        ocp.load_solution(tmp_path / "trunc.json")
    d = json.loads(text)
    d["format_version"] = 99
    (tmp_path / "new.json").write_text(json.dumps(d))
    with pytest.raises(ocp.SolutionFileError, match="format version 99"):
        ocp.load_solution(tmp_path / "new.json")
    with pytest.raises(ocp.SolutionFileError, match="no solution file"):
        ocp.load_solution(tmp_path / "missing.json")


def test_plot_writes_figures(tmp_path):
    from problems.quadrotor import Quadrotor

    sol = ocp.solve(Quadrotor(), nodes=12, verify=False)
    files = sol.plot(tmp_path).paths       # sol.plot returns the figures; .paths the files written
    names = {p.split("/")[-1] for p in files}
    assert {"states.png", "controls.png", "position.png", "speed.png", "trajectory_3d.png"} <= names
    for p in files:
        with open(p, "rb") as fh:
            assert fh.read(8) == b"\x89PNG\r\n\x1a\n"


def test_cli_json_keys(tmp_path, capsys):
    out = tmp_path / "r.json"
    rc = main(["solve", "quadrotor", "--nodes", "12", "--json", str(out), "--quiet"])
    assert rc == 0
    data = json.loads(out.read_text())
    assert list(data) == list(JSON_KEYS)
    assert data["status"] == "optimal" and data["success"] is True
    assert data["problem"] == "quadrotor" and data["transcription"] == "lg" and data["solver"] == "ipopt"
    assert data["nodes"] == 12
    assert data["terminal_error"] <= 1e-6


def test_cli_user_errors_are_one_line():
    for args, words in [
        (["solve", "no-such-problem"], "unknown problem 'no-such-problem'"),
        (["solve", "quadrotor", "--param", "target=2,300,300"], "position_bound"),
        (["solve", "quadrotor", "--param", "bogus=1"], "no setting 'bogus'"),
        (["solve", "quadrotor", "--param", "omega_max=fast"], "expects a number"),
        (["solve", "quadrotor", "--param", "noequals"], "NAME=VALUE"),
        (["solve", "quadrotor", "--nodes", "0"], "nodes must be >= 1"),
        (["solve", "quadrotor", "--transcription", "nope"], "unknown transcription"),
        (["solve", "quadrotor", "--nodes", "abc"], "invalid int value"),
    ]:
        r = subprocess.run([sys.executable, "-m", "ocp.cli", *args], capture_output=True, text=True)
        assert r.returncode == 2, (args, r.stderr)
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("ocp: error:"), (args, r.stderr)
        assert words in lines[0], (args, lines[0])
        assert "Traceback" not in r.stderr


def test_cli_list_shows_registry():
    r = subprocess.run([sys.executable, "-m", "ocp.cli", "list"], capture_output=True, text=True)
    assert r.returncode == 0
    for word in ("transcriptions", "solvers", "problems", "lg", "ipopt", "quadrotor"):
        assert word in r.stdout


def test_progress_callback_sees_iterations():
    seen = []
    ocp.solve(LinearQuadratic(), nodes=6, progress=lambda it, f, inf, ex: seen.append((it, f, inf)))
    assert len(seen) >= 2 and seen[0][0] == 0
    assert seen[-1][1] == pytest.approx(np.tanh(1) / 2, rel=1e-8)
