"""One registry for transcriptions, solvers, problems and transforms.

Built-ins are a plain mapping name -> ``"module:attribute"`` imported lazily;
external plugins come from Python entry points in the groups
``ocpkit.transcriptions``, ``ocpkit.solvers``, ``ocpkit.problems`` and
``ocpkit.transforms``.  Entry points are discovered once and cached; a plugin
that fails to import gives a :class:`~ocp.errors.PluginWarning` naming it and
the error, and everything else keeps working.  A plugin name that clashes with
a built-in is refused (warning) and the built-in stays.
"""

from __future__ import annotations

import importlib
import warnings
from dataclasses import dataclass
from importlib import metadata
from typing import Any

from .errors import PluginWarning, UnknownNameError

KINDS = ("transcriptions", "solvers", "problems", "transforms")

BUILTINS: dict[str, dict[str, str]] = {
    "transcriptions": {
        "lg": "transcriptions.lg:LG",
    },
    "solvers": {
        "ipopt": "solvers.ipopt:Ipopt",
        "slsqp": "solvers.slsqp:Slsqp",
        "sqp": "solvers.sqp:Sqp",
    },
    "problems": {
        "quadrotor": "problems.quadrotor:Quadrotor",
    },
    "transforms": {},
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

    def load(self) -> Any:
        if self.loaded:
            return self.obj
        try:
            if self.builtin:
                mod, _, attr = self.target.partition(":")
                self.obj = getattr(importlib.import_module(mod), attr)
            else:
                self.obj = self._ep.load()  # type: ignore[attr-defined]
            self.error = None
        except Exception as exc:  # noqa: BLE001 - a broken plugin must not break the registry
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


def _discover(kind: str) -> dict[str, Entry]:
    entries = {name: Entry(kind, name, target, "ocpkit", True) for name, target in BUILTINS[kind].items()}
    try:
        eps = metadata.entry_points(group=f"ocpkit.{kind}")
    except Exception as exc:  # noqa: BLE001
        warnings.warn(f"could not read entry points of ocpkit.{kind}: {exc}", PluginWarning, stacklevel=3)
        eps = []
    for ep in eps:
        pkg = getattr(getattr(ep, "dist", None), "name", None) or ep.value.split(":")[0].split(".")[0]
        if ep.name in entries:
            if entries[ep.name].builtin:
                warnings.warn(
                    f"plugin {ep.name!r} from package {pkg!r} is refused: the name clashes with the "
                    f"built-in {kind[:-1]} {ep.name!r}; register it under another name",
                    PluginWarning, stacklevel=3,
                )
            else:
                warnings.warn(
                    f"plugin {ep.name!r} from package {pkg!r} is refused: another plugin "
                    f"({entries[ep.name].package!r}) already registers that {kind[:-1]} name",
                    PluginWarning, stacklevel=3,
                )
            continue
        e = Entry(kind, ep.name, ep.value, pkg, False)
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


def available(kind: str) -> list[str]:
    """Names of every entry of ``kind`` that loads."""
    return sorted(n for n, e in entries(kind).items() if e.load() is not None)


def get(kind: str, name: str) -> Any:
    """The class (or object) registered as ``name`` in ``kind``."""
    ents = entries(kind)
    singular = kind[:-1]
    if not isinstance(name, str):
        raise UnknownNameError(f"a {singular} name must be a string, got {type(name).__name__}")
    e = ents.get(name)
    if e is None:
        close = [n for n in ents if n.replace("_", "-") == name.lower().replace("_", "-")]
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise UnknownNameError(
            f"unknown {singular} {name!r}{hint}; available: {', '.join(available(kind)) or 'none'}"
        )
    obj = e.load()
    if obj is None:
        raise UnknownNameError(
            f"{singular} {name!r} (package {e.package!r}) failed to load: {e.error}"
        )
    return obj


def register(kind: str, name: str, target: Any, package: str = "<runtime>") -> None:
    """Register an object at run time (tests, notebooks); refuses built-in names."""
    ents = entries(kind)
    if name in ents and ents[name].builtin:
        raise UnknownNameError(f"{name!r} is a built-in {kind[:-1]}; choose another name")
    e = Entry(kind, name, repr(target), package, False, obj=target, loaded=True)
    ents[name] = e


def listing() -> list[dict[str, Any]]:
    """Every entry of every kind with its package and load state (for ``ocp list``)."""
    rows = []
    for kind in KINDS:
        for name, e in sorted(entries(kind).items()):
            obj = e.load()
            rows.append({"kind": kind, "name": name, "package": e.package, "builtin": e.builtin,
                         "loaded": obj is not None, "error": e.error,
                         "summary": _summary(obj)})
    return rows


def _summary(obj: Any) -> str:
    doc = (getattr(obj, "__doc__", None) or "").strip().splitlines()
    return doc[0] if doc else ""
