"""The wall-time limit of the SQP method, checked inside its inner loops."""

from __future__ import annotations

import time


class DeadlineReached(Exception):
    """The solver's wall-time limit passed inside an inner loop (factorisations, OSQP, the
    line search); the SQP loop catches it and returns the last accepted iterate."""


def check_deadline(deadline: float | None) -> None:
    if deadline is not None and time.perf_counter() > deadline:
        raise DeadlineReached
