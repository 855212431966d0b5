"""Benchmark cases: selection, profiles, and the cartesian product.

A case is one solve: a problem (with its settings), a transcription, a solver,
nodes per interval and a number of intervals.  Cases are plain JSON-able
dicts so they travel unchanged to a subprocess, a parallel worker or a Dask
cluster.  Everything is discovered through :mod:`ocp.registry`, so a new
transcription, backend or problem (built-in or plugin) joins the suite without
touching this module.
"""

from __future__ import annotations

import itertools
import json
import sys
from dataclasses import dataclass, field
from typing import Any, Iterable, Sequence

from .. import registry
from ..errors import MethodOptionError, UnknownNameError

#: The problems of the quick (CI) profile; names not registered (yet) are left out.
QUICK_PROBLEMS = ("brachistochrone", "bryson-denham", "double-integrator", "quadrotor")

#: The solvers of the quick profile (the reference backend); others join in ``full``.
QUICK_SOLVERS = ("ipopt",)


@dataclass(frozen=True)
class Profile:
    """A named case selection (``--profile``).

    ``problems``/``transcriptions``/``solvers`` of ``None`` mean "everything
    registered that loads"; ``nodes``/``intervals`` entries of ``None`` mean
    "the problem's recommended default".
    """

    name: str
    problems: tuple[str, ...] | None
    transcriptions: tuple[str, ...] | None
    solvers: tuple[str, ...] | None
    nodes: tuple[int | None, ...]
    intervals: tuple[int | None, ...] = (None,)
    timeout: float = 120.0
    description: str = ""


PROFILES: dict[str, Profile] = {
    "quick": Profile(
        "quick", QUICK_PROBLEMS, None, QUICK_SOLVERS, (None, 10, 20, 40), (None,), 60.0,
        "CI set: brachistochrone, bryson-denham, double-integrator, quadrotor (those registered) "
        "x every transcription x ipopt x {the problem's default method, nodes 10, 20, 40 "
        "(intervals: the problem's default)}",
    ),
    "full": Profile(
        "full", None, None, None, (None, 5, 10, 20, 40), (None,), 300.0,
        "every registered problem x every transcription x every solver x "
        "{the problem's default method, nodes 5, 10, 20, 40 per interval}",
    ),
}


@dataclass
class Selection:
    """What the user asked for (resolved against the registry by :func:`build_cases`)."""

    #: registry names, ``module:Class`` targets, or classes
    problems: Sequence[Any] | None = None
    transcriptions: Sequence[Any] | None = None
    solvers: Sequence[Any] | None = None
    nodes: Sequence[int | None] = (None,)
    intervals: Sequence[int | None] = (None,)
    params: dict[str, dict[str, Any]] = field(default_factory=dict)   # problem -> settings
    options: dict[str, Any] = field(default_factory=dict)             # solver options
    strict: bool = False   # unknown names raise instead of being skipped with a note


def parse_list(text: str | None) -> list[str] | None:
    """``"a,b, c"`` -> ``["a", "b", "c"]``; ``None``/empty -> ``None``."""
    if text is None:
        return None
    items = [t.strip() for t in str(text).split(",") if t.strip()]
    return items or None


def parse_int_list(text: str | None, what: str) -> list[int | None] | None:
    """``"10,20,default"`` -> ``[10, 20, None]`` (``default``: the problem's own choice)."""
    items = parse_list(text)
    if items is None:
        return None
    out: list[int | None] = []
    for it in items:
        if it.lower() in ("default", "auto"):
            out.append(None)
            continue
        try:
            v = int(it)
        except ValueError:
            raise MethodOptionError(f"--{what} expects whole numbers separated by commas "
                                    f"(or 'default'), got {it!r}") from None
        if v < 1:
            raise MethodOptionError(f"--{what} values must be >= 1, got {v}")
        out.append(v)
    return out


def _target(obj: Any) -> str | None:
    """``module:qualname`` (or ``path/to/file.py:qualname``) of an importable class, so a worker
    can import it without the registry."""
    return registry.object_target(obj)


def worker_importable(obj: Any) -> str | None:
    """Why a benchmark worker (a fresh Python process) could not import ``obj``, or None.

    A class defined in the running script (``__main__``), inside a function, or in a
    module that the worker's ``sys.path`` does not reach cannot be imported there.
    """
    import importlib.util

    mod = getattr(obj, "__module__", None)
    qn = getattr(obj, "__qualname__", getattr(obj, "__name__", "?"))
    if mod == "__main__":
        return (f"class {qn} is defined in __main__ (the running script), which a benchmark worker "
                "process cannot import")
    if not mod or "<locals>" in str(qn):
        return f"class {qn} is defined inside a function, which a benchmark worker process cannot import"
    if getattr(sys.modules.get(mod), "__ocpkit_file__", None):
        return None                 # from a file given by its path: the worker imports the same file
    try:
        if importlib.util.find_spec(mod) is None:
            return f"module {mod!r} of class {qn} is not on the Python path of a benchmark worker"
    except (ImportError, ValueError) as exc:
        return f"module {mod!r} of class {qn} cannot be found by a benchmark worker ({exc})"
    return None


def _pick(kind: str, names: Sequence[Any] | None, strict: bool, notes: list[str]) -> list[Any]:
    avail = registry.available(kind)
    if names is None:
        return avail
    out = []
    for n in names:
        if isinstance(n, type):               # a class given directly (Python API)
            from ..plugins import check_kind

            check_kind(kind, n)
            out.append(n)
            continue
        if n in avail:
            out.append(n)
        elif isinstance(n, str) and ":" in n:
            registry.get(kind, n)               # module:Class, like `ocp solve`; raises if it cannot import
            out.append(n)
        elif strict:
            registry.get(kind, n)  # raises UnknownNameError naming the available ones
            raise UnknownNameError(f"{kind[:-1]} {n!r} does not load")
        else:
            notes.append(f"{kind[:-1]} {n!r} is not registered (or does not load): left out")
    return out


def check_params(params: dict[str, dict[str, Any]], problems: Sequence[Any]) -> None:
    """Every ``--param PROBLEM.NAME=VALUE`` names a problem of the run and one of its settings
    (:class:`ocp.params.ParamError` otherwise: a misspelt problem would silently run the defaults)."""
    import difflib

    from ..params import ParamError, problem_settings

    by_name = {}
    for item in problems:
        cls = item if isinstance(item, type) else registry.get("problems", item)
        by_name[str(getattr(item, "name", None) or item.__qualname__) if isinstance(item, type) else item] = cls
    for prob, settings in params.items():
        if prob not in by_name:
            close = difflib.get_close_matches(prob, list(by_name), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ParamError(f"--param {prob}.{next(iter(settings), '')}=...: {prob!r} is not a problem of this "
                             f"run{hint}; its problems are: {', '.join(by_name) or 'none'}")
        known = problem_settings(by_name[prob])
        for name in settings:
            if name not in known:
                close = difflib.get_close_matches(name, list(known), n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise ParamError(f"--param {prob}.{name}=...: problem {prob!r} has no setting {name!r}{hint}; "
                                 f"its settings are: {', '.join(known) or 'none'}")


def incompatibility(problem_cls: Any, transcription_cls: Any, solver_cls: Any,
                    nodes: int | None) -> str | None:
    """Why a combination cannot run, or ``None`` if it can.

    Checked, all from class attributes, so new entries opt in without code here:

    * ``nodes`` below the transcription's ``min_nodes``;
    * a solver whose ``problem_classes`` (if declared) does not contain ``"nlp"``;
    * a problem's ``bench_exclude = {"transcriptions": [...], "solvers": [...]}``;
    * a transcription or solver with a ``supports(problem_cls) -> bool`` classmethod
      that returns False.
    """
    tname = getattr(transcription_cls, "name", "?")
    sname = getattr(solver_cls, "name", "?")
    mn = getattr(transcription_cls, "min_nodes", 1)
    if nodes is not None and isinstance(mn, int) and nodes < mn:
        return f"transcription {tname!r} needs nodes >= {mn}"
    classes = getattr(solver_cls, "problem_classes", None)
    if classes is not None and "nlp" not in classes:
        return f"solver {sname!r} solves only {', '.join(classes)} (not general NLPs)"
    excl = getattr(problem_cls, "bench_exclude", None) or {}
    if tname in excl.get("transcriptions", ()):
        return f"problem excludes transcription {tname!r}"
    if sname in excl.get("solvers", ()):
        return f"problem excludes solver {sname!r}"
    for obj, label in ((transcription_cls, "transcription"), (solver_cls, "solver")):
        sup = getattr(obj, "supports", None)
        if callable(sup):
            try:
                ok = sup(problem_cls)
            except Exception as exc:  # noqa: BLE001 - a broken hook skips the case, with the reason
                return f"{label} {getattr(obj, 'name', obj)!r}.supports raised {type(exc).__name__}: {exc}"
            if not ok:
                return f"{label} {getattr(obj, 'name', obj)!r} does not support this problem"
    return None


def _default_method(pcls: Any, params: dict) -> Any:
    """The problem's recommended method (problems may set it per instance, from their settings)."""
    try:
        from ..solve import resolve_problem

        return getattr(resolve_problem(pcls, **params), "default_method", None)
    except Exception:  # noqa: BLE001 - the worker reports a broken problem as an error case
        return getattr(pcls, "default_method", None)


def case_id(case: dict) -> str:
    """A short stable label, e.g. ``quadrotor/lg/ipopt/n20xk1``."""
    n = case["nodes"] if case["nodes"] is not None else "def"
    k = case["intervals"] if case["intervals"] is not None else "def"
    label = f"{case['problem']}/{case['transcription']}/{case['solver']}/n{n}xk{k}"
    if case.get("params"):
        label += "[" + ",".join(f"{a}={b}" for a, b in sorted(case["params"].items())) + "]"
    return label


def case_key(case: dict) -> str:
    """The identity of a case across runs (for ``--compare``)."""
    return json.dumps([case["problem"], case["transcription"], case["solver"], case["nodes"],
                       case["intervals"], case.get("params") or {}, case.get("options") or {}],
                      sort_keys=True, default=str)


def build_cases(sel: Selection) -> tuple[list[dict], list[dict], list[str]]:
    """The cartesian product of a selection.

    Returns
    -------
    cases : list of dict
        Runnable cases (JSON-able).
    skipped : list of dict
        ``{"case": ..., "reason": ...}`` for combinations an entry cannot do.
    notes : list of str
        Names that were asked for but are not registered.
    """
    notes: list[str] = []
    problems = _pick("problems", sel.problems, sel.strict, notes)
    check_params(sel.params, problems)
    transcriptions = _pick("transcriptions", sel.transcriptions, sel.strict, notes)
    solvers = _pick("solvers", sel.solvers, sel.strict, notes)
    nodes = list(dict.fromkeys(sel.nodes or [None]))
    intervals = list(dict.fromkeys(sel.intervals or [None]))
    cases, skipped = [], []
    syspath = [p for p in sys.path if p]
    def entry(kind: str, item: Any) -> tuple[str, Any]:
        if isinstance(item, type):            # a class given directly: its name, and itself
            return str(getattr(item, "name", None) or item.__qualname__), item
        return item, registry.get(kind, item)

    for pitem, titem, sitem in itertools.product(problems, transcriptions, solvers):
        (pname, pcls), (tname, tcls), (sname, scls) = (entry("problems", pitem), entry("transcriptions", titem),
                                                       entry("solvers", sitem))
        dm = _default_method(pcls, sel.params.get(pname, {}))
        seen = set()
        for n, k in itertools.product(nodes, intervals):
            # "default" resolves to the problem's recommended method (nodes and intervals).
            n_eff = n if n is not None else (getattr(dm, "nodes", None) if dm is not None else None)
            k_eff = k if k is not None else (getattr(dm, "intervals", None) if dm is not None else None)
            if n_eff is None:
                n_eff = getattr(tcls, "default_nodes", None)
            dmesh = getattr(dm, "mesh", None) if dm is not None else None
            if isinstance(dmesh, dict):
                dmesh = None                 # per-phase meshes: the default-method case uses them
            if k is None and dmesh:
                k_eff = len(dmesh)           # a non-uniform recommended mesh: its interval count
            # a multi-phase problem's recommended method may give a dict by phase name
            k_eff = (int(k_eff) if not isinstance(k_eff, dict) else dict(k_eff)) if k_eff is not None else 1
            key = json.dumps([n_eff, k_eff], sort_keys=True, default=str)
            if key in seen:
                continue
            seen.add(key)
            case = {
                "problem": pname, "transcription": tname, "solver": sname,
                "nodes": n_eff, "intervals": k_eff,
                # the problem's whole recommended method (its mesh and options too) applies
                "default_method": bool(n is None and k is None),
                # the problem's recommended (non-uniform) mesh when the intervals are its default
                "mesh": [float(v) for v in dmesh] if (k is None and dmesh) else None,
                "params": dict(sel.params.get(pname, {})), "options": dict(sel.options),
                "targets": {"problem": _target(pcls), "transcription": _target(tcls),
                            "solver": _target(scls)},
                "sys_path": syspath,
            }
            case["id"] = case_id(case)
            why = incompatibility(pcls, tcls, scls, n_eff)
            unreachable = [f"{label} {name!r}: {r}" for label, name, obj in
                           (("problem", pname, pcls), ("transcription", tname, tcls), ("solver", sname, scls))
                           for r in [worker_importable(obj)] if r]
            if unreachable:
                why = ("; ".join(unreachable) + "; define it in a module on the Python path and name "
                       "it as module:Class (e.g. --problems mymodule:MyProblem)")
                if why not in notes:
                    notes.append(why)
            if why:
                skipped.append({"case": case, "reason": why})
            else:
                cases.append(case)
    return cases, skipped, notes


def selection_from_profile(name: str, **overrides: Any) -> Selection:
    """A :class:`Selection` from a profile, with explicit arguments overriding its fields."""
    if name not in PROFILES:
        raise MethodOptionError(f"unknown bench profile {name!r}; profiles are: {', '.join(PROFILES)}")
    p = PROFILES[name]
    sel = Selection(problems=p.problems, transcriptions=p.transcriptions, solvers=p.solvers,
                    nodes=p.nodes, intervals=p.intervals)
    for k, v in overrides.items():
        if v is not None:
            setattr(sel, k, v)
    return sel


def unique(items: Iterable[Any]) -> list[Any]:
    return list(dict.fromkeys(items))
