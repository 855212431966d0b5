"""Exception and warning types of ocpkit.

Every error the framework raises on purpose derives from :class:`OcpError`, so a
batch driver can catch one type.  Messages name the offending quantity and say
how to fix it.
"""

from __future__ import annotations


class OcpError(Exception):
    """Base class of every error raised by ocpkit on purpose."""


class ProblemDefinitionError(OcpError, ValueError):
    """The optimal control problem is ill-defined (shapes, names, bounds, values).

    Raised before any solver runs.
    """


class BoundsError(ProblemDefinitionError):
    """A bound is inconsistent (lower > upper, NaN) or a fixed value violates its bound."""


class UnreachableTargetError(BoundsError):
    """A fixed boundary value lies outside the box the bounds allow."""


class EvaluationError(ProblemDefinitionError):
    """A user function (dynamics, cost, constraints) raised, or returned NaN/inf or a wrong shape."""


class AlgebraicIndexError(ProblemDefinitionError):
    """The algebraic equations of a problem with ``algebraics`` do not determine the algebraic
    states (their Jacobian in ``z`` is singular: the DAE is not of index 1)."""


class MethodOptionError(OcpError, ValueError):
    """A method argument (nodes, intervals, mesh, options) has a wrong type or value."""


def callback_failure(text: str) -> str | None:
    """The user's part of a CasADi error raised by a ``casadi.Callback`` (a Python function inside a
    problem's expressions): ``"the CasADi Callback 'drag' in dynamics() raised: <its message>"``, or
    None when ``text`` is not such an error.  CasADi's own text names only its internal functions
    (``Function::call for 'map10_dynamics'``) around the message, on many lines."""
    import re

    found = re.search(r'Error calling "eval" for object (\S+?):?\s*$', text, re.M)
    if found is None:
        return None
    last = text.strip().splitlines()[-1]
    message = re.sub(r"^.*?\.(?:cxx|cpp|hpp):\d+:\s*", "", last).strip()
    inside = [f for f in re.findall(r"for '([^']+)' \[SXFunction\]", text) if not f.startswith("map")]
    where = f" in {inside[0]}()" if inside else ""
    return f"the CasADi Callback {found.group(1)!r}{where} raised: {message}"


def unknown_option(what: str, key: str, known, more: str = "") -> MethodOptionError:
    """The error for an option ``what`` (e.g. ``"solver 'sqp'"``) does not know.

    Names the option, suggests the closest known one and lists the known ones; ``more``
    is appended (e.g. where a native solver's own options are listed).
    """
    import difflib

    known = sorted(known)
    close = difflib.get_close_matches(str(key), known, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return MethodOptionError(
        f"{what} has no option {key!r}{hint}; its options are: {', '.join(known) or 'none'}{more}")


class UnknownNameError(OcpError, KeyError):
    """An unknown transcription, solver, problem or transform name."""

    def __str__(self) -> str:  # KeyError quotes its message; we do not want that
        return str(self.args[0]) if self.args else ""


class PluginError(OcpError):
    """A plugin is malformed (missing method, wrong return shape, clashing name)."""


class SolverError(OcpError):
    """A backend could not be run at all (missing executable, unusable option)."""


class SolutionFileError(OcpError, ValueError):
    """A saved solution file is truncated, corrupt, or of an unknown format version."""


class OutputPathError(OcpError):
    """A file or folder ocpkit is asked to write cannot be written: a folder where a file is
    wanted (or the reverse), a read-only or full file system, no permission."""


class NotAttachedError(OcpError, RuntimeError):
    """A solution is not linked to its problem (loaded from a file without one) and the operation
    needs it (``verify()``)."""


class ResourceLimitError(MethodOptionError):
    """The NLP a method would build is larger than the memory limit allows (estimated before
    anything is allocated)."""


class SensitivityError(OcpError):
    """A solution's sensitivity (:meth:`ocp.Solution.sensitivity`) cannot be computed: the solve
    did not succeed, the solution carries no KKT data (loaded from a file, a phase of a
    multi-phase solution, a transformed solve), the parameter or state named is unknown or not
    fixed, or the KKT matrix at the solution is singular, ill-conditioned or of the wrong inertia
    (the active constraints dependent, or the point not a strict local minimum on them)."""


class OcpWarning(UserWarning):
    """Base class of ocpkit warnings (unknown options, broken plugins, ...)."""


class UnknownOptionWarning(OcpWarning):
    """Options that go unchecked to a plugin backend's native solver.

    An option no backend declares is an error (:func:`unknown_option`, :class:`MethodOptionError`)
    before solving.  A backend with ``passthrough_options`` hands undeclared options to its native
    solver; when it cannot list that solver's options (it does not override
    ``Backend.check_native_options``, as the IPOPT backend does), the options are passed unchecked
    with this warning."""


class SensitivityWarning(OcpWarning):
    """A solution's sensitivity where constraints or bounds are weakly active (at their bound with
    a multiplier of about the same size as the distance): there it may hold on one side only."""


class AlgebraicWarning(OcpWarning):
    """A solution of a problem with algebraic states or invariants that the verification doubts:
    the algebraic equations singular at the solution (not of index 1 there), or an invariant
    that drifts (a wrong index reduction)."""


class PluginWarning(OcpWarning):
    """A plugin failed to load; the rest of the registry keeps working."""


class LinearTableWarning(OcpWarning):
    """A problem's functions look values up in a linear table (``casadi.interpolant(..., "linear")``)
    and the solve ended badly or took many iterations: the table's kinks make the NLP's derivatives
    discontinuous, which stalls Newton-type solvers; a ``"bspline"`` table of the same data is
    smooth (:mod:`ocp.tables`)."""


class CompiledDerivativesWarning(OcpWarning):
    """The NLP's functions could not be compiled to C (IPOPT's option ``compiled``, see
    :mod:`solvers.compiled`): the compiler failed or its library could not be loaded.  The solve
    runs with the uncompiled functions; ``sol.stats["compiled_derivatives"]`` says why."""
