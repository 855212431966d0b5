"""ocpkit's own SQP method with OSQP subproblems (backend ``"sqp"``).

``method`` holds the SQP iteration (the backend class ``Sqp``); the modules it uses:

* ``osqp_qp``: the OSQP subproblem with its fixed sparsity pattern, the wall-time
  check and the ``SQP_DEBUG`` flag;
* ``kkt``: sparse KKT linear algebra by QDLDL (positive-definiteness and inertia
  tests, quasi-definite solves);
* ``active_set``: the exact active-set refinement of an OSQP solution and the
  exact-Hessian active-set steps;
* ``evaluator``: f, g and derivatives of the NLP (with the row scaling);
* ``elastic``: the l1-elastic QP for inconsistent subproblems.

``qp`` only re-exports the names of ``osqp_qp``, ``kkt`` and ``active_set`` (the
module that held them before).
"""

from .method import Sqp

__all__ = ["Sqp"]
