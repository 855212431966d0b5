"""ocpkit: optimal control problems by direct transcription.

Public API (a contract: extended, never renamed)::

    ocp.OptimalControlProblem, ocp.Variable, ocp.FreeTime, ocp.solve,
    ocp.Solution, ocp.load_solution, ocp.compile_problem, ocp.OcpError, ocp.prepare,
    ocp.MPC, ocp.ClosedLoop, ...
"""

from .errors import (
    AlgebraicIndexError,
    AlgebraicWarning,
    BoundsError,
    CompiledDerivativesWarning,
    EvaluationError,
    LinearTableWarning,
    MethodOptionError,
    OcpError,
    OcpWarning,
    PluginError,
    PluginWarning,
    ProblemDefinitionError,
    SensitivityError,
    SensitivityWarning,
    SolutionFileError,
    SolverError,
    UnknownNameError,
    UnknownOptionWarning,
    UnreachableTargetError,
)
from . import files  # noqa: F401 - ocp.files: the atomic writes
from .io import load_solution
from .model import ProblemModel, compile_problem
from .multiphase import Link, MultiPhaseProblem, MultiPhaseSolution, compile_mission
from .nlp import NLP, STATUSES, NLPResult
from .problem import FreeTime, Measurement, Method, OptimalControlProblem, Parameter, Reference, Variable
from .solution import Solution
from .solve import solve
from .prepare import PreparedProblem, prepare
from .mpc import MPC, ClosedLoop, MPCFallbackWarning
from .plotting import plot_compare, plot_path
from .tables import table
from .measurements import measurement_mesh
from . import transforms  # noqa: E402 - ocp.transforms.TerminalConstraintConversion, ...

__version__ = "0.1.0"

__all__ = [
    "OptimalControlProblem", "Variable", "Parameter", "Measurement", "FreeTime", "Method", "Reference", "solve", "prepare", "PreparedProblem",
    "MPC", "ClosedLoop", "MPCFallbackWarning",
    "plot_compare", "plot_path", "table", "measurement_mesh",
    "Solution",
    "load_solution", "compile_problem", "ProblemModel", "NLP", "NLPResult", "STATUSES",
    "OcpError", "ProblemDefinitionError", "BoundsError", "UnreachableTargetError",
    "EvaluationError", "MethodOptionError", "UnknownNameError", "PluginError", "SolverError",
    "SolutionFileError", "SensitivityError", "SensitivityWarning", "OcpWarning", "UnknownOptionWarning", "PluginWarning",
    "LinearTableWarning", "CompiledDerivativesWarning",
    "AlgebraicIndexError", "AlgebraicWarning",
    "MultiPhaseProblem", "Link", "MultiPhaseSolution", "compile_mission",
]
