"""CasADi vectors whose entries can also be read by name.

The problem functions receive their states, controls and parameters as
column vectors; :class:`NamedSX` adds ``x["v"]`` and ``x.v`` to the
positional ``x[1]`` without changing what the expressions are (every
operation returns a plain ``casadi.SX``).  A wrong name raises a
:class:`~ocp.errors.ProblemDefinitionError` that names the vector, where it
was used and the valid names.
"""

from __future__ import annotations

from typing import Sequence

import casadi as ca

from .errors import ProblemDefinitionError


class UnknownEntryError(ProblemDefinitionError, AttributeError):
    """A name that is not one of a named vector's entries (also an ``AttributeError``,
    so ``hasattr`` and ``getattr(..., default)`` keep working)."""


class NamedSX(ca.SX):
    """An SX column vector with names for its entries.

    Parameters
    ----------
    value : casadi.SX
        The column vector (a symbol or an expression).
    names : sequence of str
        One name per entry, in order.
    what : str
        What the vector is, for error messages (e.g. ``"the states"``).
    where : str
        Where it is used, for error messages (e.g. ``"problem 'di', dynamics()"``).
    """

    def __init__(self, value: ca.SX, names: Sequence[str], what: str = "the vector", where: str = ""):
        super().__init__(value)
        object.__setattr__(self, "_ocp_names", {n: i for i, n in enumerate(names)})
        object.__setattr__(self, "_ocp_what", what)
        object.__setattr__(self, "_ocp_where", where)

    @property
    def names(self) -> list[str]:
        """The entry names, in order."""
        return list(self._ocp_names)

    def _index(self, name: str) -> int:
        try:
            return self._ocp_names[name]
        except KeyError:
            where = f"{self._ocp_where}: " if self._ocp_where else ""
            valid = ", ".join(self._ocp_names) or "none"
            raise UnknownEntryError(
                f"{where}{name!r} is not one of {self._ocp_what}; the names are: {valid}"
            ) from None

    def __getitem__(self, key):
        if isinstance(key, str):
            return ca.SX.__getitem__(self, self._index(key))
        return ca.SX.__getitem__(self, key)

    def __getattr__(self, name: str):
        # only called when normal lookup fails: SX's own attributes (T, shape, ...) win
        names = self.__dict__.get("_ocp_names")
        if names is not None and name in names:
            return ca.SX.__getitem__(self, names[name])
        if names is not None and not name.startswith("_"):
            where = self.__dict__.get("_ocp_where", "")
            raise UnknownEntryError(
                f"{where + ': ' if where else ''}{name!r} is not one of "
                f"{self.__dict__.get('_ocp_what', 'the vector')}; the names are: "
                f"{', '.join(names) or 'none'}"
            )
        raise AttributeError(name)


def named(value: ca.SX, names: Sequence[str], what: str = "the vector", where: str = "") -> NamedSX:
    """``value`` as a :class:`NamedSX` (see there)."""
    return NamedSX(value, names, what, where)
