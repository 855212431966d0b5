"""Problem transforms: stateless ``apply``/``invert`` pairs applied around a solve.

``ocp.solve(problem, transforms=["terminal-conversion"])`` applies each
transform before transcription and inverts them (in reverse order) after, so
the returned solution refers to the problem the user gave.  Built-ins:

* ``terminal-conversion`` -- :class:`TerminalConstraintConversion`, the seed
  paper's Eq. 22-23 (fixed final values of very different magnitude move into
  the objective as smooth l1 penalties with weight rho_j);
* ``exact-penalty`` -- :class:`ExactPenaltyConversion`, the same conversion
  with weights from the terminal multipliers of a first solve (keeps the
  constrained optimum);
* ``time-normalisation`` -- :class:`TimeNormalisation`, free t0/tf to a fixed
  [0, 1] interval (Eq. 5).
"""

from .base import Chain, DerivedProblem, Transform
from .terminal import (
    ExactPenaltyConversion,
    PenalisedTerminalProblem,
    PenaltyChoice,
    TerminalConstraintConversion,
    penalty_parameters,
)
from .time import NormalisedTimeProblem, TimeNormalisation

__all__ = ["Transform", "Chain", "DerivedProblem", "TerminalConstraintConversion",
           "ExactPenaltyConversion", "TimeNormalisation", "PenalisedTerminalProblem",
           "NormalisedTimeProblem", "PenaltyChoice", "penalty_parameters"]
