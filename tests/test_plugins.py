"""The plugin system with real installed packages.

``make test`` installs ``examples/plugin-example`` (a Chebyshev-Gauss
transcription, a SciPy trust-constr backend, a brachistochrone problem and an
objective-scaling transform) into the environment.  ``examples/plugin-broken``
(an entry point that fails to import, a name that clashes with the built-in
``lg``, and plugins that break the contract) is never installed into the
environment -- every ``ocp`` command there would warn about it -- but by these
tests, with pip, into a target directory of its own (``build/test-plugins/``,
reused while the package's files are unchanged) that this module puts on
``sys.path`` (and on the ``PYTHONPATH`` of the CLI subprocesses it starts) and
takes off again.  These tests find both through ``importlib.metadata`` entry
points, as ocpkit does; nothing is mocked.  When the example package is not
installed the tests fail and say to run ``make test``.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import math
import os
import shutil
import subprocess
import sys
import warnings
from importlib import metadata
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import ocp
from ocp import plugins, registry

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = "ocpkit-plugin-example"
BROKEN = "ocpkit-plugin-broken"
#: analytic optimum of the example's brachistochrone (cycloid), PSOPT's brac1 data
TF_STAR = 0.8247591431566


BROKEN_SOURCE = ROOT / "examples" / "plugin-broken"
#: the CLI subprocesses see the broken package through this (set by ``broken_package``)
EXTRA_PATH: list[str] = []


def _distribution(name: str) -> metadata.Distribution:
    try:
        return metadata.distribution(name)
    except metadata.PackageNotFoundError:
        pytest.fail(
            f"the plugin package {name!r} is not installed in this environment ({sys.executable}); "
            "run `make test` (it pip-installs examples/plugin-example)",
            pytrace=False,
        )


def _install_broken_package() -> Path:
    """pip-install examples/plugin-broken into build/test-plugins/<hash of its files>/."""
    digest = hashlib.sha1()
    for f in sorted(p for p in BROKEN_SOURCE.rglob("*") if p.is_file() and "egg-info" not in str(p)
                    and "__pycache__" not in str(p)):
        digest.update(str(f.relative_to(BROKEN_SOURCE)).encode() + f.read_bytes())
    target = ROOT / "build" / "test-plugins" / digest.hexdigest()[:12]
    if (target / "ocpkit_plugin_broken").is_dir() and list(target.glob("ocpkit_plugin_broken-*.dist-info")):
        return target
    errors = []
    # offline first (setuptools and wheel of the environment, the `dev` extra), then pip's
    # isolated build (fetches the build requirements)
    for flags in (["--no-build-isolation"], []):
        tmp = target.with_name(target.name + f".tmp{os.getpid()}")
        shutil.rmtree(tmp, ignore_errors=True)
        r = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", *flags,
                            "--target", str(tmp), str(BROKEN_SOURCE)], capture_output=True, text=True,
                           timeout=600)
        if r.returncode == 0:
            shutil.rmtree(target, ignore_errors=True)
            tmp.rename(target)
            return target
        shutil.rmtree(tmp, ignore_errors=True)
        errors.append(r.stderr.strip().splitlines()[-1] if r.stderr.strip() else f"exit {r.returncode}")
    pytest.fail(f"cannot pip-install {BROKEN_SOURCE} into {target}: {'; '.join(errors)}", pytrace=False)


@pytest.fixture(scope="module", autouse=True)
def broken_package():
    """The broken example package on sys.path for this module only (see the module docstring)."""
    target = str(_install_broken_package())
    sys.path.insert(0, target)
    EXTRA_PATH[:] = [target]
    importlib.invalidate_caches()
    registry.refresh()
    yield target
    sys.path.remove(target)
    EXTRA_PATH.clear()
    for mod in [m for m in sys.modules if m == "ocpkit_plugin_broken" or m.startswith("ocpkit_plugin_broken.")]:
        del sys.modules[mod]
    importlib.invalidate_caches()
    registry.refresh()


@pytest.fixture(autouse=True)
def installed(broken_package):
    """Every test here needs both packages (fails, never skips)."""
    return _distribution(EXAMPLE), _distribution(BROKEN)


@pytest.fixture(scope="module", autouse=True)
def quiet_discovery(broken_package):
    """Discover once without the broken package's warnings; the tests that check them refresh."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for kind in registry.KINDS:
            registry.entries(kind)
            registry.available(kind)


@pytest.fixture
def fresh_registry():
    """Forget the registry cache, give the test the warnings of a new discovery, and leave a
    cache behind (discovered quietly) so the broken example's warnings do not leak elsewhere."""
    registry.refresh()
    yield
    registry.refresh()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for kind in registry.KINDS:
            registry.entries(kind)
            registry.available(kind)


def _cli(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([*EXTRA_PATH, str(ROOT), env.get("PYTHONPATH", "")])
    return subprocess.run([sys.executable, "-m", "ocp.cli", *args], capture_output=True, text=True,
                          env=env, cwd=ROOT, timeout=120)


class EnergyDI(ocp.OptimalControlProblem):
    """x'' = u, (0,0) -> (1,0) in 1 s, min int u^2/2: u = 6 - 12 t, J* = 6."""

    name = "energy-double-integrator"
    states = [ocp.Variable("x"), ocp.Variable("v")]
    controls = [ocp.Variable("u")]
    initial = {"x": 0.0, "v": 0.0}
    final = {"x": 1.0, "v": 0.0}
    tf = 1.0

    def dynamics(self, x, u, t, p):
        return ca.vertcat(x[1], u[0])

    def running_cost(self, x, u, t, p):
        return 0.5 * u[0] ** 2


# --------------------------------------------------------------------------------------
# discovery and `ocp list`
# --------------------------------------------------------------------------------------
def test_example_is_a_real_install_of_this_repository(installed):
    dist, _ = installed
    url = json.loads(dist.read_text("direct_url.json") or "{}").get("url", "")
    assert url.rstrip("/").endswith("examples/plugin-example"), url
    eps = {(ep.group, ep.name): ep.value for ep in dist.entry_points}
    assert eps == {
        ("ocpkit.transcriptions", "chebyshev"): "ocpkit_plugin_example.chebyshev:ChebyshevGauss",
        ("ocpkit.solvers", "trust-constr"): "ocpkit_plugin_example.trust_constr:TrustConstr",
        ("ocpkit.problems", "example-brachistochrone"): "ocpkit_plugin_example.brachistochrone:Brachistochrone",
        ("ocpkit.transforms", "scale-objective"): "ocpkit_plugin_example.scale_objective:ScaleObjective",
    }


def test_registry_entries_come_from_the_entry_points(fresh_registry):
    with pytest.warns(ocp.PluginWarning):
        ents = {k: registry.entries(k) for k in registry.KINDS}
    for kind, name in [("transcriptions", "chebyshev"), ("solvers", "trust-constr"),
                       ("problems", "example-brachistochrone"), ("transforms", "scale-objective")]:
        e = ents[kind][name]
        assert (e.package, e.version, e.builtin) == (EXAMPLE, "0.1.0", False)
        assert not e.loaded  # lazy: nothing imported before it is used
    from ocpkit_plugin_example.chebyshev import ChebyshevGauss

    assert registry.get("transcriptions", "chebyshev") is ChebyshevGauss
    assert registry.entries("transcriptions")["chebyshev"].loaded


def test_ocp_list_shows_package_and_load_state():
    out = _cli("list", "--json")
    assert out.returncode == 0, out.stderr
    rows = {(r["kind"], r["name"], r["package"]): r for r in json.loads(out.stdout)["entries"]}
    for kind, name in [("transcriptions", "chebyshev"), ("solvers", "trust-constr"),
                       ("problems", "example-brachistochrone"), ("transforms", "scale-objective")]:
        r = rows[(kind, name, EXAMPLE)]
        assert r["loaded"] and not r["refused"] and r["error"] is None and r["version"] == "0.1.0"
    for kind, name in [("transcriptions", "lg"), ("solvers", "ipopt"), ("problems", "quadrotor")]:
        assert rows[(kind, name, "ocpkit")]["loaded"]
    bad = rows[("solvers", "broken-import", BROKEN)]
    assert not bad["loaded"] and bad["error"].startswith("RuntimeError: ocpkit_plugin_broken.raises is broken")
    exits = rows[("solvers", "exits-on-import", BROKEN)]
    assert not exits["loaded"] and exits["error"].startswith("SystemExit: ")
    problem = rows[("problems", "broken-problem", BROKEN)]
    assert not problem["loaded"] and problem["error"].startswith("RuntimeError: ")
    clash = rows[("transcriptions", "lg", BROKEN)]
    assert clash["refused"] and not clash["loaded"]
    assert "clashes with the built-in transcription 'lg'" in clash["error"]
    assert "failed to load" in out.stderr and "is refused" in out.stderr  # the PluginWarnings

    table = _cli("list")
    assert table.returncode == 0, table.stderr
    for text in ("chebyshev", "trust-constr", "example-brachistochrone", "scale-objective",
                 f"{EXAMPLE} 0.1.0", "no: RuntimeError", "no: SystemExit", "refused: the name clashes"):
        assert text in table.stdout, text


# --------------------------------------------------------------------------------------
# solving with the plugins
# --------------------------------------------------------------------------------------
def test_plugin_transcription_and_backend_match_builtin_and_analytic():
    builtin = ocp.solve("example-brachistochrone", transcription="lg", nodes=16, solver="ipopt")
    cheb_ipopt = ocp.solve("example-brachistochrone", transcription="chebyshev", nodes=16, solver="ipopt")
    plugin = ocp.solve("example-brachistochrone", transcription="chebyshev", nodes=16,
                       solver="trust-constr")
    for sol in (builtin, cheb_ipopt, plugin):
        assert sol.status == "optimal", (sol.transcription, sol.solver, sol.message)
    assert (plugin.transcription, plugin.solver) == ("chebyshev", "trust-constr")
    assert abs(builtin.objective - TF_STAR) < 1e-9
    # the plugin transcription converges to the analytic optimum (measured: 3.0e-7 at 16 nodes)
    assert abs(cheb_ipopt.objective - TF_STAR) / TF_STAR < 1e-6
    # same NLP, two backends: the plugin backend finds IPOPT's optimum
    assert abs(plugin.objective - cheb_ipopt.objective) / cheb_ipopt.objective < 1e-6
    assert abs(plugin.objective - builtin.objective) / builtin.objective < 1e-6
    assert plugin.verify()["terminal_error"] < 1e-8
    assert plugin.verify()["propagation_error"] < 1e-4


def test_plugin_backend_on_builtin_transcription_and_multipliers():
    sol = ocp.solve(EnergyDI(), transcription="lg", nodes=6, solver="trust-constr")
    assert sol.status == "optimal"
    assert abs(sol.objective - 6.0) < 1e-6
    t = sol.t_controls
    np.testing.assert_allclose(sol.controls["u"][sol.colloc_index], 6 - 12 * t, atol=1e-4)
    # multipliers in ocpkit's convention (L = f + lam_g^T g + lam_x^T x): the same as IPOPT's
    from ocpkit_plugin_example.trust_constr import TrustConstr
    from solvers.ipopt import Ipopt
    from transcriptions.lg import LG

    nlp = LG(nodes=6).transcribe(ocp.compile_problem(EnergyDI())).nlp
    mine, ref = TrustConstr(tol=1e-10).solve(nlp), Ipopt(tol=1e-12).solve(nlp)
    assert mine.status == ref.status == "optimal"
    scale = np.abs(ref.lam_g).max()
    assert scale > 0.1
    np.testing.assert_allclose(mine.lam_g, ref.lam_g, atol=1e-5 * scale)
    np.testing.assert_allclose(mine.lam_x, ref.lam_x, atol=1e-5 * scale)


def test_plugin_transcription_accepts_name_class_and_instance():
    from ocpkit_plugin_example.chebyshev import ChebyshevGauss

    by_name = ocp.solve(EnergyDI(), transcription="chebyshev", nodes=3)
    by_class = ocp.solve(EnergyDI(), transcription=ChebyshevGauss, nodes=3)
    by_instance = ocp.solve(EnergyDI(), transcription=ChebyshevGauss(nodes=3))
    by_path = ocp.solve(EnergyDI(), transcription="ocpkit_plugin_example.chebyshev:ChebyshevGauss", nodes=3)
    for sol in (by_name, by_class, by_instance, by_path):
        assert sol.status == "optimal" and sol.transcription == "chebyshev"
        assert abs(sol.objective - 6.0) < 1e-9  # polynomial solution: exact


def test_plugin_transform_by_name_is_undone():
    plain = ocp.solve(EnergyDI(), nodes=5)
    scaled = ocp.solve(EnergyDI(), nodes=5, transforms=["scale-objective"])
    assert abs(plain.objective - 6.0) < 1e-9 and abs(scaled.objective - 6.0) < 1e-9
    assert scaled.transforms == [{"name": "scale-objective", "factor": 10.0}]
    from ocpkit_plugin_example.scale_objective import ScaleObjective

    problem = EnergyDI()
    scaled2 = ocp.solve(problem, nodes=5, transforms=[ScaleObjective(1e3)])
    assert abs(scaled2.objective - 6.0) < 1e-9
    assert problem.running_cost(ca.DM([0, 0]), ca.DM([2.0]), 0, ca.DM()) == 2.0  # user's problem untouched


def test_cli_solves_with_plugin_names():
    out = _cli("solve", "example-brachistochrone", "--transcription", "chebyshev", "--nodes", "12",
               "--solver", "trust-constr", "--transform", "scale-objective", "--json", "-")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert (data["transcription"], data["solver"], data["status"]) == ("chebyshev", "trust-constr", "optimal")
    assert abs(data["objective"] - TF_STAR) / TF_STAR < 1e-5


# --------------------------------------------------------------------------------------
# the broken package
# --------------------------------------------------------------------------------------
def test_plugin_failing_on_import_warns_and_the_rest_keeps_working(fresh_registry):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the clash warning is tested below
        for kind in registry.KINDS:
            registry.entries(kind)
    with pytest.warns(ocp.PluginWarning) as caught:
        names = registry.available("solvers")
    messages = [str(w.message) for w in caught]
    assert any(m.startswith("plugin 'broken-import' (solvers, from package 'ocpkit-plugin-broken', "
                            "ocpkit_plugin_broken.raises:Backend) failed to load and is skipped: RuntimeError")
               for m in messages), messages
    assert any(m.startswith("plugin 'exits-on-import'") and "SystemExit" in m for m in messages), messages
    assert "broken-import" not in names and {"ipopt", "trust-constr"} <= set(names)
    with pytest.raises(ocp.PluginError, match=r"solver 'broken-import'.*package 'ocpkit-plugin-broken'.*"
                       r"failed to load: RuntimeError.*pip uninstall ocpkit-plugin-broken"):
        ocp.solve(EnergyDI(), nodes=4, solver="broken-import")
    sol = ocp.solve(EnergyDI(), nodes=4, solver="ipopt")  # other solves are not affected
    assert sol.status == "optimal" and abs(sol.objective - 6.0) < 1e-9


def test_clashing_name_is_refused_and_the_builtin_stays(fresh_registry):
    with pytest.warns(ocp.PluginWarning, match=r"plugin 'lg' \(ocpkit_plugin_broken.clash:NotLG\) from "
                      r"package 'ocpkit-plugin-broken' is refused: the name clashes with the built-in "
                      r"transcription 'lg'"):
        ents = registry.entries("transcriptions")
    from transcriptions.lg import LG

    assert ents["lg"].builtin and registry.get("transcriptions", "lg") is LG
    sol = ocp.solve(EnergyDI(), transcription="lg", nodes=4)
    assert sol.status == "optimal" and abs(sol.objective - 6.0) < 1e-9
    with pytest.raises(ocp.PluginError, match="clashes with the built-in transcription 'lg'"):
        registry.register("transcriptions", "lg", LG, package="my-notebook")


#: The malformed plugins of the broken package: they load but break the contract.  They are
#: registered at run time (not as entry points), so that code looping over every available
#: plugin (the benchmark suite) never meets them.
MALFORMED = [("transcriptions", "bad-scheme", "BadScheme"), ("solvers", "bad-result", "DictBackend"),
             ("solvers", "bad-status", "BadStatus"), ("transforms", "bad-apply", "BadApply"),
             ("problems", "not-a-problem", "NotAProblem"), ("solvers", "wrong-kind", "BadApply")]


@pytest.fixture
def malformed():
    import ocpkit_plugin_broken.malformed as mod

    for kind, name, attr in MALFORMED:
        registry.register(kind, name, getattr(mod, attr), package=BROKEN)
    yield
    for kind, name, _ in MALFORMED:
        registry.unregister(kind, name)


@pytest.mark.parametrize("kwargs, message", [
    ({"transcription": "bad-scheme"},
     r"transcription 'bad-scheme' \(ocpkit_plugin_broken.malformed:BadScheme, package "
     r"'ocpkit-plugin-broken'\): scheme\(4\) is malformed: B must have shape \(5, 4\)"),
    ({"solver": "bad-result"},
     r"solver 'bad-result' .*package 'ocpkit-plugin-broken'\): solve\(\) must return an ocp.NLPResult, got dict"),
    ({"solver": "bad-status"},
     r"solver 'bad-status' .*returned status 'converged', which is not one of optimal, acceptable"),
    ({"transforms": ["bad-apply"]},
     r"transform 'bad-apply' .*apply\(\) must return a pair \(problem, inverse_data\), got EnergyDI"),
], ids=["scheme-shape", "not-nlpresult", "bad-status", "transform-return"])
def test_contract_violations_name_the_plugin(kwargs, message, malformed):
    with pytest.raises(ocp.PluginError, match=message):
        ocp.solve(EnergyDI(), nodes=4, **kwargs)


def test_plugin_that_exits_on_import_does_not_end_the_process(fresh_registry):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        registry.entries("transcriptions")
    with pytest.raises(ocp.PluginError, match=r"solver 'exits-on-import' .* failed to load: SystemExit: "
                       r"ocpkit_plugin_broken.exits calls sys.exit\(\) on import"):
        with pytest.warns(ocp.PluginWarning, match="exits-on-import"):
            ocp.solve(EnergyDI(), nodes=4, solver="exits-on-import")
    assert ocp.solve(EnergyDI(), nodes=4).status == "optimal"


def test_entry_of_the_wrong_kind_and_module_attribute_names(malformed):
    with pytest.raises(ocp.PluginError, match=r"solver 'wrong-kind' \(ocpkit_plugin_broken.malformed:BadApply, "
                       r"package 'ocpkit-plugin-broken'\) is not a backend class or instance with solve"):
        ocp.solve(EnergyDI(), nodes=4, solver="wrong-kind")
    with pytest.raises(ocp.PluginError, match=r"solver 'ocp.nlp:NLP' is not a backend .* it is the class ocp.nlp.NLP"):
        ocp.solve(EnergyDI(), nodes=4, solver="ocp.nlp:NLP")
    with pytest.raises(ocp.PluginError, match=r"cannot import solver 'no_such_module:X' \(module:attribute\): "
                       r"ModuleNotFoundError"):
        ocp.solve(EnergyDI(), nodes=4, solver="no_such_module:X")
    sol = ocp.solve(EnergyDI(), nodes=4, solver="ocpkit_plugin_example.trust_constr:TrustConstr")
    assert sol.solver == "trust-constr" and abs(sol.objective - 6.0) < 1e-6


def test_problem_plugins_that_are_not_problems_or_fail(malformed):
    with pytest.raises(ocp.PluginError, match=r"problem 'not-a-problem' \(ocpkit_plugin_broken.malformed:"
                       r"NotAProblem, package 'ocpkit-plugin-broken'\) is not an ocp.OptimalControlProblem"):
        ocp.solve("not-a-problem")
    rows = {(r["kind"], r["name"]): r for r in registry.listing()}
    assert rows[("problems", "not-a-problem")]["error"].startswith("unusable: problem 'not-a-problem'")
    assert rows[("solvers", "wrong-kind")]["error"].startswith("unusable: solver 'wrong-kind'")
    assert "wrong-kind" not in registry.available("solvers")  # it loads, but is no solver
    assert "not-a-problem" not in registry.available("problems")
    out = _cli("solve", "broken-problem")
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        "ocp: error: problem 'broken-problem' (ocpkit_plugin_broken.raises:Problem, package "
        "'ocpkit-plugin-broken') failed to load: RuntimeError"), out.stderr


# --------------------------------------------------------------------------------------
# contract checks on runtime objects (no package needed, but same code path)
# --------------------------------------------------------------------------------------
class NoSolve:
    name = "no-solve"
    options: dict = {}

    def describe(self):
        return {}


def test_missing_methods_and_wrong_shapes():
    with pytest.raises(ocp.UnknownNameError, match="solver must be a name, a Backend class or instance"):
        ocp.solve(EnergyDI(), nodes=4, solver=NoSolve())

    from solvers.ipopt import Ipopt

    class ShortX(Ipopt):
        name = "short-x"

        def solve(self, nlp, progress=None):
            r = super().solve(nlp, progress)
            r.x = r.x[:-1]
            return r

    with pytest.raises(ocp.PluginError, match=r"solver 'short-x' \(.*ShortX\): NLPResult.x has (\d+) entries, "
                       r"the NLP has \d+ variables"):
        ocp.solve(EnergyDI(), nodes=4, solver=ShortX())

    from transcriptions.base import Transcription

    class NoScheme(Transcription):
        name = "no-scheme"

    with pytest.raises(ocp.PluginError, match=r"transcription 'no-scheme' .* does not implement scheme\(n\)"):
        ocp.solve(EnergyDI(), nodes=4, transcription=NoScheme)

    class Positional:
        name = "positional"

        def __init__(self, a, b):
            pass

    with pytest.raises(ocp.PluginError, match=r"cannot be created with nodes=4: .*a transcription's __init__ "
                       r"takes nodes, intervals, mesh"):
        ocp.solve(EnergyDI(), nodes=4, transcription=Positional)

    class Raising:
        name = "raising-transform"

        def apply(self, problem):
            raise KeyError("oops")

        def invert(self, solution, data):
            return solution

    with pytest.raises(KeyError, match="oops") as info:  # the plugin's own exception, annotated
        ocp.solve(EnergyDI(), nodes=4, transforms=[Raising()])
    assert any("raised in apply() of transform 'raising-transform'" in n for n in info.value.__notes__)

    class NoInvert:
        def apply(self, problem):
            return problem, None

    with pytest.raises(ocp.PluginError, match=r"has no method invert\(\); a transform must provide "
                       r"invert\(solution, inverse_data\) -> solution"):
        ocp.solve(EnergyDI(), nodes=4, transforms=[NoInvert()])


def test_options_on_a_configured_instance_leave_it_unchanged():
    from ocpkit_plugin_example.trust_constr import TrustConstr

    mine = TrustConstr(max_iter=500)
    sol = ocp.solve(EnergyDI(), nodes=4, solver=mine, max_iter=2)
    assert sol.status == "max_iterations" and sol.stats["iterations"] == 2
    assert mine.options["max_iter"] == 500            # the caller's instance is untouched
    with pytest.raises(ocp.MethodOptionError, match=r"solver 'trust-constr' has no option 'maxiter' "
                       r"\(did you mean 'max_iter'\?\); its options are: hessian, initial_tr_radius, "
                       r"max_iter, tol, xtol"):
        ocp.solve(EnergyDI(), nodes=4, solver=mine, maxiter=2)


def test_duck_typed_transcription_and_transform_contracts():
    from transcriptions.lg import LG

    class Delegating:
        """Not a Transcription subclass: only the methods the front end calls."""

        name = "delegating"

        def __init__(self, nodes=None, intervals=None, mesh=None):
            self.inner = LG(nodes=nodes, intervals=intervals or 1)

        def transcribe(self, model, guess=None):
            return self.inner.transcribe(model, guess)

        def describe(self):
            return {"name": self.name}

    sol = ocp.solve(EnergyDI(), transcription=Delegating, nodes=4)
    assert sol.status == "optimal" and abs(sol.objective - 6.0) < 1e-9

    class BareNLP(Delegating):
        name = "bare-nlp"

        def transcribe(self, model, guess=None):
            return self.inner.transcribe(model, guess).nlp

    with pytest.raises(ocp.PluginError, match=r"transcription 'bare-nlp' .*transcribe\(\) must return an object "
                       r"with an 'nlp' attribute of type ocp.NLP .* got NLP with nlp=NoneType"):
        ocp.solve(EnergyDI(), transcription=BareNLP, nodes=4)

    class Picky:
        name = "picky"

        def __init__(self, answer):
            self.answer = answer

        def accepts(self, problem):
            return self.answer

        def apply(self, problem):
            return problem, None

        def invert(self, solution, data):
            return solution

    with pytest.raises(ocp.ProblemDefinitionError, match=r"transform 'picky' .* does not accept problem "
                       r"'energy-double-integrator'"):
        ocp.solve(EnergyDI(), nodes=4, transforms=[Picky(False)])
    with pytest.raises(ocp.PluginError, match=r"accepts\(\) must return True or False, got str"):
        ocp.solve(EnergyDI(), nodes=4, transforms=[Picky("yes")])
    assert ocp.solve(EnergyDI(), nodes=4, transforms=[Picky(True)]).status == "optimal"


def test_check_scheme_accepts_the_real_schemes_and_rejects_singular_defects():
    from ocpkit_plugin_example.chebyshev import chebyshev_scheme
    from transcriptions.base import Scheme
    from transcriptions.lg import lg_scheme

    for n in (1, 2, 5, 30):
        plugins.check_scheme(lg_scheme(n), n, "lg")
        plugins.check_scheme(chebyshev_scheme(n), n, "chebyshev")
    good = lg_scheme(3)
    # collocating at every point (one defect too many) is refused with the reason
    over = Scheme(good.points, good.control, np.vstack([good.A, good.A[:1]]),
                  np.vstack([good.B, good.B[:1]]), good.weights, good.state_interp)
    with pytest.raises(ocp.PluginError, match=r"5 defects for 4 points after the first; A\[:, 1:\] must be square"):
        plugins.check_scheme(over, 3, "over")
    w = good.weights * 1.5
    bad = Scheme(good.points, good.control, good.A, good.B, w, good.state_interp)
    with pytest.raises(ocp.PluginError, match="weights must sum to 2"):
        plugins.check_scheme(bad, 3, "bad")


def test_chebyshev_gauss_rule():
    from ocpkit_plugin_example.chebyshev import chebyshev_gauss

    for n in (1, 2, 7, 40):
        x, w = chebyshev_gauss(n)
        np.testing.assert_allclose(x, -np.cos((2 * np.arange(1, n + 1) - 1) * np.pi / (2 * n)), atol=1e-15)
        assert np.all(w > 0) and abs(w.sum() - 2) < 1e-13
        for k in range(n):  # Fejer's first rule: exact up to degree n - 1
            exact = (1 - (-1) ** (k + 1)) / (k + 1)
            assert abs(w @ x**k - exact) < 1e-13, (n, k)


def test_brachistochrone_analytic_time():
    from ocpkit_plugin_example.brachistochrone import analytic_final_time

    assert abs(analytic_final_time(2.0, 2.0, 9.8) - TF_STAR) < 1e-12
    # YAPSS/Betts variant: end point on the cycloid with phi = pi: x = k pi, y = 2k -> tf = pi sqrt(k/g)
    k, g = 0.5, 9.81
    assert abs(analytic_final_time(k * math.pi, 2 * k, g) - math.pi * math.sqrt(k / g)) < 1e-12
