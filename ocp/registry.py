"""One registry for transcriptions, solvers, problems and transforms.

Built-ins are a plain mapping name -> ``"module:attribute"`` imported lazily;
external plugins come from Python entry points in the groups
``ocpkit.transcriptions``, ``ocpkit.solvers``, ``ocpkit.problems`` and
``ocpkit.transforms``.  Entry points are discovered once and cached; a plugin
that fails to import gives a :class:`~ocp.errors.PluginWarning` naming it and
the error, and everything else keeps working.  A plugin name that clashes with
a built-in is refused (warning) and the built-in stays; ``ocp list`` shows the
refused entry.  :func:`get` also takes ``"module:attribute"`` for a class that
is not registered at all (``ocp solve quadrotor --solver mypkg.backend:MyBackend``).
"""

from __future__ import annotations

import importlib
import os
import warnings
from dataclasses import dataclass
from importlib import metadata
from typing import Any

from .errors import PluginError, PluginWarning, UnknownNameError

KINDS = ("transcriptions", "solvers", "problems", "transforms")

BUILTINS: dict[str, dict[str, str]] = {
    "transcriptions": {
        "lg": "transcriptions.lg:LG",
        "lgr": "transcriptions.lgr:LGR",
        "trapezoidal": "transcriptions.trapezoidal:Trapezoidal",
        "hermite-simpson": "transcriptions.hermite_simpson:HermiteSimpson",
        "multiple-shooting": "transcriptions.multiple_shooting:MultipleShooting",
    },
    "solvers": {
        "ipopt": "solvers.ipopt:Ipopt",
        "pyomo": "solvers.pyomo_backend:PyomoBackend",
        "scp": "solvers.scp:SCP",
        "slsqp": "solvers.slsqp:Slsqp",
        "sqp": "solvers.sqp:Sqp",
    },
    "problems": {
        "quadrotor": "problems.quadrotor:Quadrotor",
        "brachistochrone": "problems.brachistochrone:Brachistochrone",
        "bryson-denham": "problems.bryson_denham:BrysonDenham",
        "double-integrator": "problems.double_integrator:DoubleIntegrator",
        "hypersensitive": "problems.hypersensitive:Hypersensitive",
        "goddard": "problems.goddard:Goddard",
        "robot-arm": "problems.robot_arm:RobotArm",
        "particle-steering": "problems.particle_steering:ParticleSteering",
        "hang-glider": "problems.hang_glider:HangGlider",
        "shuttle-reentry": "problems.shuttle_reentry:ShuttleReentry",
        "free-flying-robot": "problems.free_flying_robot:FreeFlyingRobot",
        "orbit-raising": "problems.orbit_raising:OrbitRaising",
        "cart-pole": "problems.cart_pole:CartPole",
        "moon-lander": "problems.moon_lander:MoonLander",
        "catalyst-mixing": "problems.catalyst_mixing:CatalystMixing",
        "miser3": "problems.miser3:Miser3",
        "goddard-three-phase": "problems.goddard_three_phase:GoddardThreePhase",
        "finite-burn-orbit-raise": "problems.finite_burn_orbit_raise:FiniteBurnOrbitRaise",
        "quadrotor-waypoints": "problems.quadrotor_waypoints:QuadrotorWaypoints",
        "launch-vehicle": "problems.launch_vehicle:LaunchVehicle",
        "cart-pole-mpc": "problems.cart_pole_mpc:CartPoleMPC",
        "cstr": "problems.cstr:CSTR",
        "quadrotor-tracking": "problems.quadrotor_tracking:QuadrotorTracking",
        "alpha-pinene": "problems.alpha_pinene:AlphaPinene",
        "gas-oil": "problems.gas_oil:GasOil",
        "methanol": "problems.methanol:Methanol",
        "marine-population": "problems.marine_population:MarinePopulation",
        "shuttle-reentry-table": "problems.shuttle_reentry_table:ShuttleReentryTable",
        "cartesian-pendulum": "problems.cartesian_pendulum:CartesianPendulum",
    },
    "transforms": {
        "terminal-conversion": "ocp.transforms.terminal:TerminalConstraintConversion",
        "exact-penalty": "ocp.transforms.terminal:ExactPenaltyConversion",
        "time-normalisation": "ocp.transforms.time:TimeNormalisation",
    },
}


@dataclass
class Entry:
    """A registry entry: where it comes from and whether it loaded."""

    kind: str
    name: str
    target: str
    package: str
    builtin: bool
    obj: Any = None
    error: str | None = None
    loaded: bool = False
    version: str = ""
    refused: bool = False

    def load(self) -> Any:
        """Import the entry's object once; ``None`` (and ``error`` set) if that fails."""
        if self.refused:
            return None
        if self.loaded:
            return self.obj
        try:
            if self.builtin:
                mod, _, attr = self.target.partition(":")
                self.obj = getattr(importlib.import_module(mod), attr)
            else:
                self.obj = self._ep.load()  # type: ignore[attr-defined]
            self.error = None
        except (Exception, SystemExit) as exc:  # noqa: BLE001 - a broken plugin must not break the registry
            self.error = f"{type(exc).__name__}: {exc}"
            self.obj = None
            if not self.builtin:
                warnings.warn(
                    f"plugin {self.name!r} ({self.kind}, from package {self.package!r}, "
                    f"{self.target}) failed to load and is skipped: {self.error}",
                    PluginWarning, stacklevel=4,
                )
        self.loaded = True
        return self.obj


_cache: dict[str, dict[str, Entry]] = {}
#: Entry points refused because their name clashes (kind -> entries), shown by ``ocp list``.
_refused: dict[str, list[Entry]] = {}


def _discover(kind: str) -> dict[str, Entry]:
    try:
        own = metadata.version("ocpkit")
    except Exception:  # noqa: BLE001 - not installed (PYTHONPATH checkout)
        own = ""
    entries = {name: Entry(kind, name, target, "ocpkit", True, version=own)
               for name, target in BUILTINS[kind].items()}
    refused: list[Entry] = []
    _refused[kind] = refused
    try:
        eps = metadata.entry_points(group=f"ocpkit.{kind}")
    except Exception as exc:  # noqa: BLE001
        warnings.warn(f"could not read entry points of ocpkit.{kind}: {exc}", PluginWarning, stacklevel=3)
        eps = []
    for ep in eps:
        dist = getattr(ep, "dist", None)
        pkg = getattr(dist, "name", None) or ep.value.split(":")[0].split(".")[0]
        version = str(getattr(dist, "version", "") or "")
        if ep.name in entries:
            if entries[ep.name].builtin:
                reason = (f"the name clashes with the built-in {kind[:-1]} {ep.name!r} "
                          f"({entries[ep.name].target})")
            else:
                reason = (f"another plugin (package {entries[ep.name].package!r}) already registers "
                          f"the {kind[:-1]} name {ep.name!r}")
            warnings.warn(
                f"plugin {ep.name!r} ({ep.value}) from package {pkg!r} is refused: {reason}; "
                f"register it under another name in the entry-point group ocpkit.{kind}",
                PluginWarning, stacklevel=3,
            )
            refused.append(Entry(kind, ep.name, ep.value, pkg, False, error=f"refused: {reason}",
                                 loaded=True, version=version, refused=True))
            continue
        e = Entry(kind, ep.name, ep.value, pkg, False, version=version)
        e._ep = ep  # type: ignore[attr-defined]
        entries[ep.name] = e
    return entries


def entries(kind: str) -> dict[str, Entry]:
    """All entries of a kind (built-ins and discovered plugins), cached."""
    if kind not in KINDS:
        raise UnknownNameError(f"unknown registry kind {kind!r}; kinds are: {', '.join(KINDS)}")
    if kind not in _cache:
        _cache[kind] = _discover(kind)
    return _cache[kind]


def refresh() -> None:
    """Forget the cache (e.g. after installing a plugin in the running process)."""
    _cache.clear()
    _refused.clear()


def available(kind: str) -> list[str]:
    """Names of every entry of ``kind`` that loads and is of the right kind."""
    return sorted(n for n, e in entries(kind).items() if e.load() is not None and is_usable(kind, e.obj))


def get(kind: str, name: str) -> Any:
    """The class (or object) registered as ``name`` in ``kind``.

    Parameters
    ----------
    kind : str
        One of :data:`KINDS`.
    name : str
        A registered name, or ``"module:attribute"`` for an object that is not
        registered (it is imported on the spot).

    Raises
    ------
    UnknownNameError
        No such name (the message lists the available ones).
    PluginError
        The plugin is registered but failed to import, or ``module:attribute``
        cannot be imported.
    """
    ents = entries(kind)
    singular = kind[:-1]
    if not isinstance(name, str):
        raise UnknownNameError(f"a {singular} name must be a string, got {type(name).__name__}")
    e = ents.get(name)
    if e is None and ":" in name:
        return _import_target(kind, name)
    if e is None:
        close = [n for n in ents if n.replace("_", "-") == name.lower().replace("_", "-")]
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise UnknownNameError(
            f"unknown {singular} {name!r}{hint}; available: {', '.join(available(kind)) or 'none'}"
        )
    obj = e.load()
    if obj is None:
        fix = "" if e.builtin else f"; fix or uninstall the package (pip uninstall {e.package})"
        raise PluginError(
            f"{singular} {name!r} ({e.target}, package {e.package!r}) failed to load: {e.error}{fix}"
        )
    check_kind(kind, obj)
    return obj


def _import_target(kind: str, target: str) -> Any:
    form = "path/to/file.py:attribute" if is_file_target(target.partition(":")[0]) else "module:attribute"
    try:
        obj = import_object(target)
    except Exception as exc:  # noqa: BLE001
        hint = module_hint(target, exc) if isinstance(exc, ModuleNotFoundError) else ""
        raise PluginError(f"cannot import {kind[:-1]} {target!r} ({form}): {type(exc).__name__}: {exc}{hint}") from exc
    check_kind(kind, obj, label=f"{kind[:-1]} {target!r}")
    return obj


def is_file_target(module: str) -> bool:
    """Whether the part before ``:`` of a target names a Python file (``path/to/file.py``)."""
    return module.endswith(".py") or "/" in module or os.sep in module


def import_object(target: str) -> Any:
    """The object of ``module:attribute`` or ``path/to/file.py:attribute`` (the file is imported
    as a module of its own, once per process; its classes can be benchmarked: a worker imports
    the same file, see :func:`object_target`)."""
    mod, _, attr = target.partition(":")
    if is_file_target(mod):
        obj = import_file(mod)
    else:
        obj = importlib.import_module(mod)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


def import_file(path: str) -> Any:
    """The module of the Python file at ``path`` (``FileNotFoundError`` when there is none)."""
    import hashlib
    import importlib.util
    import sys

    full = os.path.abspath(path)
    if not os.path.isfile(full):
        raise FileNotFoundError(f"no Python file {path!r} (from {os.getcwd()!r})")
    name = "ocpkit_file_" + "".join(c if c.isalnum() else "_" for c in os.path.basename(full)[:-3]) + \
        "_" + hashlib.sha1(full.encode()).hexdigest()[:8]
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, full)
    module = importlib.util.module_from_spec(spec)
    module.__ocpkit_file__ = full
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        sys.modules.pop(name, None)
        raise
    return module


def object_target(obj: Any) -> str | None:
    """``module:qualname`` of an importable object, ``path/to/file.py:qualname`` for one defined in
    a file given by its path (:func:`import_file`); None when it cannot be named."""
    import sys

    mod, qn = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
    if not mod or not qn or "<locals>" in qn:
        return None
    path = getattr(sys.modules.get(mod), "__ocpkit_file__", None)
    return f"{path}:{qn}" if path else f"{mod}:{qn}"


def module_hint(target: str, exc: ModuleNotFoundError) -> str:
    """How to reach a module that is not on the Python path (e.g. a file in the current folder)."""
    mod = target.partition(":")[0]
    top = mod.split(".")[0]
    if exc.name not in (top, mod):
        return ""          # the module was found; something it imports was not
    local = os.path.join(os.getcwd(), *mod.split(".")) + ".py"
    here = f"; there is {os.path.relpath(local)} here: name the file, e.g. " \
           f"{os.path.relpath(local)}:{target.partition(':')[2] or 'Class'}" if os.path.isfile(local) else ""
    return (f" (module {top!r} is not on the Python path, which for the `ocp` command does not include "
            f"the current folder{here}; or set PYTHONPATH=. or install the module)")


def register(kind: str, name: str, target: Any, package: str = "<runtime>") -> None:
    """Register an object at run time (tests, notebooks); refuses built-in names.

    Parameters
    ----------
    kind : str
        One of :data:`KINDS`.
    name : str
        The registry name.
    target : object
        The class (or object) to register.
    package : str
        Shown as the entry's package by ``ocp list`` and in error messages.

    Raises
    ------
    PluginError
        ``name`` is a built-in name.
    """
    ents = entries(kind)
    if name in ents and ents[name].builtin:
        raise PluginError(
            f"cannot register {name!r} from {package!r}: the name clashes with the built-in "
            f"{kind[:-1]} {name!r} ({ents[name].target}); choose another name"
        )
    mod, qual = getattr(target, "__module__", None), getattr(target, "__qualname__", None)
    where = f"{mod}:{qual}" if mod and qual else repr(target)
    e = Entry(kind, name, where, package, False, obj=target, loaded=True)
    ents[name] = e


def unregister(kind: str, name: str) -> None:
    """Remove a plugin entry registered at run time or discovered (not a built-in)."""
    ents = entries(kind)
    if name in ents and ents[name].builtin:
        raise PluginError(f"{name!r} is a built-in {kind[:-1]} and cannot be unregistered")
    ents.pop(name, None)


def listing() -> list[dict[str, Any]]:
    """Every entry of every kind with its package and load state (for ``ocp list``)."""
    rows = []
    for kind in KINDS:
        ents = entries(kind)
        for e in sorted([*ents.values(), *_refused.get(kind, [])], key=lambda e: (e.name, e.refused)):
            obj = e.load()
            error = e.error
            if obj is not None:
                try:
                    check_kind(kind, obj)
                except PluginError as exc:
                    error = f"unusable: {exc}"
            rows.append({"kind": kind, "name": e.name, "package": e.package, "version": e.version,
                         "target": e.target, "builtin": e.builtin, "loaded": obj is not None,
                         "refused": e.refused, "error": error, "summary": _summary(obj)})
    return rows


def origin(obj: Any, kind: str | None = None) -> str:
    """A phrase naming ``obj`` for error messages.

    Parameters
    ----------
    obj : object
        A plugin instance or class.
    kind : str, optional
        Registry kind (``"transcriptions"``, ``"solvers"``, ``"problems"``,
        ``"transforms"``) to look the object up in; all kinds if omitted.

    Returns
    -------
    str
        E.g. ``"transcription 'chebyshev' (ocpkit_plugin_example.chebyshev:ChebyshevGauss,
        package 'ocpkit-plugin-example')"``, or the class and module for an
        object the registry does not hold.
    """
    cls = obj if isinstance(obj, type) else type(obj)
    for k in ([kind] if kind else list(KINDS)):
        for e in _cache.get(k, {}).values():  # only entries already loaded
            if e.loaded and e.obj is not None and (e.obj is obj or e.obj is cls):
                return f"{k[:-1]} {e.name!r} ({e.target}, package {e.package!r})"
    name = getattr(obj, "name", None)
    label = f" {name!r}" if isinstance(name, str) else ""
    what = (kind[:-1] if kind else "plugin")
    return f"{what}{label} ({cls.__module__}.{cls.__qualname__})"


#: What a registry entry of each kind must be: (predicate, description).
_KIND_CONTRACT = {
    "transcriptions": ("transcribe", "a transcription class or instance with transcribe(model, guess) "
                       "(subclass transcriptions.base.Transcription)"),
    "solvers": ("solve", "a backend class or instance with solve(nlp, progress) (subclass solvers.base.Backend)"),
    "transforms": ("apply", "a transform class or instance with apply(problem) and invert(solution, data)"),
}


def check_kind(kind: str, obj: Any, label: str | None = None) -> None:
    """Check that a registry entry is the right kind of object, before it is used.

    Transcriptions, solvers and transforms must be classes or instances with
    the kind's main method; problems must be :class:`ocp.OptimalControlProblem`
    or :class:`ocp.MultiPhaseProblem` subclasses (or instances).

    Parameters
    ----------
    kind : str
        Registry kind.
    obj : object
        What the entry point (or ``module:attribute``) gave.
    label : str, optional
        How to name it in the message (default: :func:`origin`).

    Raises
    ------
    PluginError
        Naming the entry, its package and what it is instead.
    """
    who = label or origin(obj, kind)
    if kind == "problems":
        cls = obj if isinstance(obj, type) else type(obj)
        from .multiphase.problem import MultiPhaseProblem
        from .problem import OptimalControlProblem

        if not issubclass(cls, (OptimalControlProblem, MultiPhaseProblem)):
            raise PluginError(f"{who} is not an ocp.OptimalControlProblem (or ocp.MultiPhaseProblem) "
                              f"subclass; it is {describe_type(obj)}")
        return
    method, what = _KIND_CONTRACT[kind]
    if not callable(getattr(obj, method, None)):
        raise PluginError(f"{who} is not {what}; it is {describe_type(obj)}")


def is_usable(kind: str, obj: Any) -> bool:
    """Whether :func:`check_kind` accepts ``obj`` (no exception)."""
    try:
        check_kind(kind, obj)
    except PluginError:
        return False
    return True


def describe_type(obj: Any) -> str:
    """What ``obj`` is, for a message: ``the class mod.Name`` or ``a mod.Name object``."""
    if isinstance(obj, type):
        return f"the class {obj.__module__}.{obj.__qualname__}"
    return f"a {type(obj).__module__}.{type(obj).__qualname__} object"


def _summary(obj: Any) -> str:
    doc = (getattr(obj, "__doc__", None) or "").strip().splitlines()
    return doc[0] if doc else ""
