"""An objective-scaling transform, as an ocpkit transform plugin.

A transform is duck-typed: any object with

* ``accepts(problem) -> bool`` (optional),
* ``apply(problem) -> (new_problem, inverse_data)``,
* ``invert(solution, inverse_data) -> solution``

is one.  It keeps no state between calls: everything :meth:`invert` needs
travels in ``inverse_data``.  The front end applies a chain in order and
inverts it in reverse order.

:class:`ScaleObjective` multiplies the Mayer and Lagrange terms by a factor
``c > 0`` (the minimiser is unchanged; the NLP sees a differently scaled
objective) and :meth:`ScaleObjective.invert` divides the objective, the
costates and the constraint multipliers by ``c`` again.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from typing import Any

import ocp


class ScaleObjective:
    """Multiply the objective by ``factor`` (plugin ``"scale-objective"``).

    Parameters
    ----------
    factor : float
        A positive finite number (default 10).
    """

    name = "scale-objective"

    def __init__(self, factor: float = 10.0):
        factor = float(factor)
        if not (math.isfinite(factor) and factor > 0):
            raise ocp.MethodOptionError(f"scale-objective: factor must be positive and finite, got {factor}")
        self.factor = factor

    def accepts(self, problem: ocp.OptimalControlProblem) -> bool:
        """Every problem qualifies (scaling never changes the minimiser)."""
        return isinstance(problem, ocp.OptimalControlProblem)

    def apply(self, problem: ocp.OptimalControlProblem) -> tuple[ocp.OptimalControlProblem, dict[str, Any]]:
        """A shallow copy of ``problem`` whose two cost methods are multiplied by the factor.

        The user's problem is not modified.
        """
        c = self.factor
        new = copy.copy(problem)
        running, terminal = problem.running_cost, problem.terminal_cost
        new.running_cost = lambda x, u, t, p: c * running(x, u, t, p)
        new.terminal_cost = lambda t0, x0, tf, xf, p: c * terminal(t0, x0, tf, xf, p)
        return new, {"factor": c}

    def invert(self, solution: ocp.Solution, data: dict[str, Any]) -> ocp.Solution:
        """The solution with objective, costates and multipliers divided by the factor."""
        c = float(data["factor"])
        extras = dict(solution.extras)
        for key in ("lam_path", "lam_boundary"):
            if key in extras and extras[key] is not None:
                extras[key] = extras[key] / c
        return dataclasses.replace(
            solution,
            objective_min=solution.objective_min / c,
            costate_values=None if solution.costate_values is None else solution.costate_values / c,
            extras=extras,
            transforms=[*solution.transforms, {"name": self.name, "factor": c}],
        )
