"""The IPOPT backend's barrier rule: the adaptive rule, switched to the monotone one when its
barrier parameter stalls at ``mu_min`` (option ``mu_stall_iterations``)."""

from __future__ import annotations

import os
import signal
import time

import pytest

import ocp
import solvers.ipopt as ipopt_module
from ocp.errors import MethodOptionError
from solvers.ipopt import IPOPT_MU_MIN, MU_STALL_ITERATIONS, Ipopt

# the quadrotor at LG 4 x 8: IPOPT's adaptive rule stalls at mu_min (83 iterations without the
# switch, 68 with it)
SWITCHING = {"problem": "quadrotor", "transcription": "lg", "nodes": 4, "intervals": 8, "solver": "ipopt",
             "verify": False}


def solve_switching(**kwargs) -> ocp.Solution:
    return ocp.solve(**SWITCHING, **kwargs)


@pytest.mark.parametrize("value", [0, -3, 2.5, "10", True])
def test_mu_stall_iterations_must_be_a_positive_integer_or_none(value):
    with pytest.raises(MethodOptionError, match="mu_stall_iterations"):
        Ipopt(mu_stall_iterations=value)


def test_a_bad_mu_stall_iterations_fails_before_the_solve():
    with pytest.raises(MethodOptionError, match="mu_stall_iterations=0"):
        ocp.solve("bryson-denham", solver="ipopt", options={"mu_stall_iterations": 0}, verify=False)


def test_stall_rule_applies_to_the_default_adaptive_rule_only():
    assert Ipopt().stall_rule() == (MU_STALL_ITERATIONS, IPOPT_MU_MIN)
    assert Ipopt(mu_stall_iterations=None).stall_rule() is None
    assert Ipopt(mu_strategy="monotone").stall_rule() is None
    assert Ipopt(mu_strategy="adaptive").stall_rule() is None          # the caller's rule, whole solve
    assert Ipopt(mu_strategy="adaptive", mu_stall_iterations=4).stall_rule() == (4, IPOPT_MU_MIN)
    assert Ipopt(mu_min=1e-9).stall_rule() == (MU_STALL_ITERATIONS, 1e-9)


def test_continue_options_are_monotone_with_what_is_left():
    o = Ipopt(max_iter=100, tol=1e-7).continue_options(1e-11, 60, 2.5)
    assert o["mu_strategy"] == "monotone" and o["mu_init"] == ipopt_module.CONTINUE_MU_MIN
    assert o["max_iter"] == 60 and o["max_wall_time"] == 2.5 and o["tol"] == 1e-7
    assert o["warm_start_init_point"] == "yes" and o["warm_start_bound_push"] == ipopt_module.CONTINUE_PUSH
    assert Ipopt().continue_options(1e-3, 10, None)["mu_init"] == 1e-3
    assert "max_wall_time" not in Ipopt().continue_options(1e-3, 10, None)


def test_the_switch_is_recorded_and_reaches_the_same_optimum():
    switched = solve_switching()
    plain = solve_switching(options={"mu_stall_iterations": None})
    at = switched.stats["mu_switch_iteration"]
    assert switched.status == plain.status == "optimal"
    assert MU_STALL_ITERATIONS <= at < switched.stats["iterations"]
    assert switched.stats["mu_at_switch"] <= IPOPT_MU_MIN * (1 + 1e-6)
    assert "mu_switch_iteration" not in plain.stats
    assert switched.objective == pytest.approx(plain.objective, rel=1e-9)


def test_no_switch_on_an_easy_problem_and_the_same_numbers():
    default = ocp.solve("bryson-denham", solver="ipopt", verify=False)
    plain = ocp.solve("bryson-denham", solver="ipopt", verify=False, options={"mu_stall_iterations": None})
    assert "mu_switch_iteration" not in default.stats
    assert default.stats["iterations"] == plain.stats["iterations"]
    assert default.objective == plain.objective


def test_progress_is_reported_once_per_iteration_across_the_switch():
    seen = []
    sol = solve_switching(progress=lambda k, f, inf, extra: seen.append(k))
    assert "mu_switch_iteration" in sol.stats
    assert seen == list(range(sol.stats["iterations"] + 1))


def _switch_iteration() -> int:
    return solve_switching().stats["mu_switch_iteration"]


def test_sigint_in_the_continued_solve_is_honoured():
    at = _switch_iteration()

    def progress(k, f, inf, extra):
        if k == at + 2:
            os.kill(os.getpid(), signal.SIGINT)

    sol = solve_switching(progress=progress)
    assert sol.status == "interrupted" and not sol.success
    assert sol.stats["mu_switch_iteration"] == at
    assert sol.stats["iterations"] <= at + 3


def test_the_time_limit_holds_across_the_switch():
    at, limit = _switch_iteration(), 1.0

    def progress(k, f, inf, extra):
        if k > at:
            time.sleep(0.3)       # the continued solve runs out of the time its first part left

    sol = solve_switching(progress=progress,
                    options={"max_wall_time": limit})
    assert sol.status == "max_time" and not sol.success
    assert sol.stats["mu_switch_iteration"] == at
    assert at < sol.stats["iterations"] < solve_switching().stats["iterations"]
