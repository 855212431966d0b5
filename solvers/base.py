"""The backend base class.

A backend receives an :class:`ocp.nlp.NLP` (never a problem or a
transcription) and returns an :class:`ocp.nlp.NLPResult` whose status is one
of :data:`ocp.nlp.STATUSES`.  Capabilities are class attributes the front end
checks before solving; options are declared in ``option_defaults``.  An
option that is not declared raises :class:`ocp.MethodOptionError` when the
backend is created, before any solve; the message names the option, suggests
a close known one if there is one and lists the known ones.  A backend with
``passthrough_options`` hands such an option to its native solver instead,
after :meth:`Backend.check_native_options` (IPOPT raises the same error for an
option that is not one of IPOPT's; a backend that cannot list its native solver's
options passes them with an :class:`ocp.UnknownOptionWarning`).
"""

from __future__ import annotations

import warnings
from typing import Any

from ocp.errors import UnknownOptionWarning, unknown_option
from ocp.nlp import NLP, NLPResult, ProgressCallback


#: the NLP size from which a backend's ``derivatives="auto"`` takes the structured derivatives
#: (:attr:`ocp.NLP.derivatives`): below it the structure's set-up costs more than its faster
#: iterations save (measured with IPOPT, docs/benchmarks.md: build + nlpsol set-up 18 -> 21 ms on
#: the double integrator (37 variables) and 21 -> 25 ms on Bryson-Denham (80), for 1-2 ms less
#: in all its iterations; MISER3's two phases 49 -> 111 ms CPU)
STRUCTURE_MIN_VARIABLES = 100


def uses_structure(mode: str, nlp: NLP) -> bool:
    """Whether a backend's option ``derivatives = mode`` (``"auto"``, ``"structure"``, ``"ad"``)
    takes ``nlp``'s structured derivatives: never without them or with ``"ad"``; ``"auto"``
    from :data:`STRUCTURE_MIN_VARIABLES` variables on."""
    if mode == "ad" or nlp.derivative_functions is None:
        return False
    return mode == "structure" or nlp.n >= STRUCTURE_MIN_VARIABLES


def python_scalar(value: Any) -> Any:
    """A numpy scalar (``np.int64(5)``, ``np.float64(1e-8)``, ``np.bool_``) as the Python
    number it is; anything else unchanged (native solvers take Python numbers)."""
    import numpy as np

    return value.item() if isinstance(value, np.generic) else value


def check_option_kind(backend: str, key: str, value: Any, default: Any, texts: tuple[str, ...] = ()) -> None:
    """Raise :class:`ocp.MethodOptionError` for a text given to a declared option whose default is
    a number or a boolean (``--option tol=abc``), before anything runs; ``texts``: the texts the
    option takes besides (``Backend.option_texts``)."""
    from ocp.errors import MethodOptionError

    if not isinstance(value, str) or default is None or isinstance(default, str) or value in texts:
        return
    if isinstance(default, bool):
        also = "".join(f", {t!r}" for t in texts)
        raise MethodOptionError(f"solver {backend!r}: option {key} takes true or false{also}, got {value!r}")
    if isinstance(default, (int, float)):
        raise MethodOptionError(f"solver {backend!r}: option {key} takes a number, got {value!r} "
                                f"(e.g. {key}={default!r})")


class Backend:
    """Base class of NLP backends.

    Class attributes
    ----------------
    name : str
        Registry name.
    needs_hessian : bool
        Uses second derivatives of the Lagrangian.
    handles_bounds : bool
        Takes variable bounds natively.
    returns_multipliers : bool
        Returns constraint multipliers (needed for costates).
    option_defaults : dict
        Known options and their defaults.
    option_texts : dict
        Options whose default is a boolean or a number that also take these texts (e.g. IPOPT's
        ``compiled``: False, True or ``"auto"``).
    passthrough_options : bool
        When True, options that are not in ``option_defaults`` go to the native
        solver (``native_options``), checked by :meth:`check_native_options`.
    time_limit_option : str or None
        The option that caps the wall time of one solve (mesh refinement sets it to what is
        left of its own time budget), None when there is none.
    handles_parameters : bool
        Solves an NLP with parameters (:attr:`ocp.NLP.p`) at its ``p_value`` itself, so a
        prepared re-solve with new values rebuilds nothing; otherwise the front end hands it the
        NLP with the values substituted (:meth:`ocp.NLP.with_parameters_substituted`).

    Attributes
    ----------
    options, native_options : dict
        The backend's options (all declared ones, defaults filled) and the native solver's.
    explicit_options : frozenset
        The names of the options the caller set (in the constructor or through
        :func:`ocp.plugins.with_options`); mesh refinement never overrides them.

    An option that is neither raises :class:`ocp.MethodOptionError` naming it and
    listing the known ones, when the backend is created (before any solve).
    """

    name: str = "base"
    needs_hessian: bool = False
    handles_bounds: bool = True
    returns_multipliers: bool = False
    #: largest NLP this backend accepts (dense methods), None for no limit
    max_variables: int | None = None
    option_defaults: dict[str, Any] = {}
    option_texts: dict[str, tuple[str, ...]] = {}
    passthrough_options: bool = False
    time_limit_option: str | None = None
    handles_parameters: bool = False

    def __init__(self, **options: Any):
        self.explicit_options = frozenset(options)
        self.options = dict(self.option_defaults)
        self.native_options: dict[str, Any] = {}
        for key, value in options.items():
            value = python_scalar(value)
            if key in self.option_defaults:
                check_option_kind(self.name, key, value, self.option_defaults[key], self.option_texts.get(key, ()))
                self.options[key] = value
            elif self.passthrough_options:
                self.native_options[key] = value
            else:
                raise unknown_option(f"solver {self.name!r}", key, self.option_defaults)
        if self.native_options:
            if type(self).check_native_options.__func__ is Backend.check_native_options.__func__:
                warnings.warn(
                    f"solver {self.name!r} passes the option(s) {', '.join(map(repr, self.native_options))} to "
                    "its native solver unchecked (it does not list its native solver's options); a misspelt "
                    "option may be ignored there. A backend author makes this an error by overriding "
                    "Backend.check_native_options", UnknownOptionWarning, stacklevel=2)
            self.check_native_options(self.native_options)

    @classmethod
    def check_native_options(cls, options: dict[str, Any]) -> None:
        """Raise :class:`ocp.MethodOptionError` for options the native solver does not know.

        Only called for a ``passthrough_options`` backend; the default accepts everything
        (a backend that can list its native solver's options overrides it, as IPOPT does).
        """

    def check(self, nlp: NLP) -> None:
        """Check the declared capabilities against ``nlp`` before solving.

        Raises
        ------
        SolverError
            When this backend cannot take the NLP (the message names the backend and the fix).
        """
        import numpy as np

        from ocp.errors import SolverError

        if not self.handles_bounds and (np.isfinite(nlp.lbx).any() or np.isfinite(nlp.ubx).any()):
            raise SolverError(
                f"solver {self.name!r} does not handle variable bounds, but this NLP has "
                f"{int(np.isfinite(nlp.lbx).sum() + np.isfinite(nlp.ubx).sum())} finite bounds; "
                "use a backend that does (e.g. 'ipopt')"
            )
        limit = self.options.get("max_variables", self.max_variables)
        if limit is not None and nlp.n > int(limit):
            raise SolverError(
                f"solver {self.name!r} works with dense matrices and accepts at most {int(limit)} "
                f"variables; this NLP has {nlp.n}. Use 'ipopt' or 'sqp' (sparse), fewer nodes, or "
                f"raise the limit with the option max_variables=..."
            )

    def mesh_loop_options(self, tolerance: float) -> dict[str, Any]:
        """Options for the NLPs of a mesh refinement to ``tolerance`` (the loop applies those the
        caller did not set); default none."""
        return {}

    def replan_options(self) -> dict[str, Any]:
        """Options of a prepared re-plan warm-started from a previous solution and its
        multipliers (``plan.solve(guess=sol)`` of :func:`ocp.prepare`): the plan solves such a
        re-plan with those of them the caller did not set (:attr:`explicit_options`); cold solves,
        mesh refinement and grid sequencing never see them; default none."""
        return {}

    def solve(self, nlp: NLP, progress: ProgressCallback | None = None) -> NLPResult:
        """Solve ``nlp``; never raise for a solver failure (return a status instead)."""
        raise NotImplementedError(f"backend {self.name!r} must implement solve(nlp, progress)")

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, **self.options, **self.native_options}

    def prepare(self, nlp: NLP) -> "Session":
        """A session for re-solving NLPs of ``nlp``'s structure (optional capability).

        The front end's prepared re-solves (:func:`ocp.prepare`) call
        ``session.solve(nlp_k, progress)`` with NLPs made by
        ``nlp.with_values(...)``: the same ``x``, ``f``, ``g``, other bounds, start point
        and multipliers.  A backend that builds something expensive from the structure
        (IPOPT: ``casadi.nlpsol`` with its derivative functions) overrides this to build
        it once; the default :class:`Session` calls :meth:`solve` each time, which still
        reuses the NLP's derivative functions and SX expansion (shared by ``with_values``).
        """
        return Session(self, nlp)


class Session:
    """The generic prepared backend: :meth:`solve` is ``backend.solve(nlp, progress)``.

    Works for any backend, built in or plugin (the front end wraps one that has no
    ``prepare``); what is reused is what the NLP itself caches per structure
    (:attr:`ocp.nlp.NLP.functions`, :meth:`ocp.nlp.NLP.expanded`).
    """

    def __init__(self, backend: Any, nlp: NLP):
        self.backend = backend
        self.nlp = nlp

    def solve(self, nlp: NLP, progress: ProgressCallback | None = None) -> NLPResult:
        return self.backend.solve(nlp, progress=progress)
