"""Multi-phase optimal control problems (phases, links, events), composed from single-phase blocks.

See :mod:`ocp.multiphase.problem` for the model and ``docs/multi-phase.md`` for a worked example.
"""

from .model import MissionModel, compile_mission
from .problem import Ends, Link, MultiPhaseProblem, PhaseEnds
from .solution import MultiPhaseSolution

__all__ = ["MultiPhaseProblem", "Link", "Ends", "PhaseEnds", "MultiPhaseSolution", "MissionModel",
           "compile_mission"]
