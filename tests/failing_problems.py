"""Problems that fail on purpose (shared by the reliability tests)."""

import casadi as ca

import ocp


class Infeasible(ocp.OptimalControlProblem):
    """x' = u with |u| <= 1 cannot travel 5 in one time unit."""

    name = "infeasible"
    states = [ocp.Variable("x")]
    controls = [ocp.Variable("u", -1, 1)]
    initial = {"x": 0.0}
    final = {"x": 5.0}
    tf = 1.0

    def dynamics(self, x, u, t, p):
        return u[0]

    def running_cost(self, x, u, t, p):
        return u[0] ** 2


class NaNDuringSolve(ocp.OptimalControlProblem):
    """Finite at the guess (x = 1), but the optimiser is pulled towards x = 3 where sqrt(1.2 - x) is NaN."""

    name = "nan-during-solve"
    states = [ocp.Variable("x")]
    controls = [ocp.Variable("u", -2, 2)]
    initial = {"x": 1.0}
    tf = 1.0

    def dynamics(self, x, u, t, p):
        return u[0]

    def running_cost(self, x, u, t, p):
        return (x[0] - 3) ** 2 + ca.sqrt(1.2 - x[0])
