"""The QP subproblem of the SQP method (compatibility module: re-exports only).

This module used to hold all of the QP code; it is kept so that
``from solvers.sqp.qp import ...`` and ``solvers.sqp.qp.<name>`` keep working.
The names are the same objects as in their new homes (so the state the functions
keep as attributes, e.g. ``refine.last_active`` or ``active_set_step.reason``,
is shared):

* :mod:`solvers.sqp.osqp_qp`: the OSQP subproblem with its fixed sparsity
  pattern (``Pattern``, ``QPSolution``, ``OsqpSubproblem``), ``INF``, the
  wall-time check (``DeadlineReached``, ``check_deadline``) and the debug flag
  ``_DEBUG`` (environment variable ``SQP_DEBUG``; it is read from
  ``osqp_qp``, so set it there to switch the prints on at run time).
* :mod:`solvers.sqp.kkt`: sparse KKT linear algebra by QDLDL
  (``quasidefinite_solve``, ``ldl_inertia``, ``is_positive_definite``,
  ``_sym_with_diagonal``, ``_gmres_refine``).
* :mod:`solvers.sqp.active_set`: the active-set iterations (``refine``,
  ``InertiaControl``, ``_working_set_solve``, ``active_set_step``,
  ``primal_active_set_step``, ``initial_active_set``).
"""

from __future__ import annotations

from .active_set import (InertiaControl, _working_set_solve, active_set_step, initial_active_set,
                         primal_active_set_step, refine)
from .kkt import _gmres_refine, _sym_with_diagonal, is_positive_definite, ldl_inertia, quasidefinite_solve
from .osqp_qp import (_DEBUG, INF, DeadlineReached, OsqpSubproblem, Pattern, QPSolution, _keys,
                      _with_explicit, check_deadline)

__all__ = [
    # osqp_qp
    "INF", "_DEBUG", "DeadlineReached", "check_deadline", "_keys", "Pattern", "QPSolution",
    "OsqpSubproblem", "_with_explicit",
    # kkt
    "quasidefinite_solve", "_sym_with_diagonal", "ldl_inertia", "is_positive_definite",
    "_gmres_refine",
    # active_set
    "refine", "InertiaControl", "_working_set_solve", "active_set_step",
    "primal_active_set_step", "initial_active_set",
]
