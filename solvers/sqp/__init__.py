"""ocpkit's own SQP method with OSQP subproblems (backend ``"sqp"``).

``method`` holds the SQP iteration, ``qp`` the OSQP subproblem with its fixed
sparsity pattern and the exact active-set refinement.
"""

from .method import Sqp

__all__ = ["Sqp"]
