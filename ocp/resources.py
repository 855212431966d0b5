"""Resource checks before anything is allocated: the NLP a mesh gives against the memory limit.

A transcription counts the variables and constraints of its NLP from its schemes, without
building anything (:meth:`transcriptions.base.Transcription.size_estimate`); the memory that
NLP takes through transcription, IPOPT and MUMPS is estimated at :data:`BYTES_PER_VARIABLE`
(measured, see below) and compared with the limit: ``OCPKIT_MEMORY_LIMIT`` (bytes, or with a
``K``/``M``/``G`` suffix) when set, else the memory this machine has available
(``MemAvailable`` of ``/proc/meminfo``; no check where that is unknown).  A mesh over the limit
is an :class:`ocp.errors.ResourceLimitError` naming the size, the estimate and the limit,
before the first byte of it is allocated (10^6 LG intervals took 7.3 GB and 51 s before
``std::bad_alloc``; 10^6 trapezoidal nodes aborted the process in METIS).
"""

from __future__ import annotations

import os

from .errors import MethodOptionError, ResourceLimitError

#: Peak memory per NLP variable of a solve with IPOPT (transcription, derivatives, MUMPS' factors),
#: measured as the growth of the peak RSS between two mesh sizes, 5 IPOPT iterations each:
#: quadrotor LG 10 x 100 -> 10 x 400 intervals (17,213 -> 68,813 variables) 181 -> 470 MB, 5.6 kB;
#: trapezoidal 2,000 -> 8,000 nodes (32,017 -> 128,017) 228 -> 622 MB, 4.1 kB; brachistochrone
#: LG 10 x 100 -> 10 x 1,600 (4,304 -> 68,804) 130 -> 431 MB, 4.7 kB.
BYTES_PER_VARIABLE = 5600
#: The environment variable that sets the limit (e.g. ``OCPKIT_MEMORY_LIMIT=64G``).
LIMIT_VARIABLE = "OCPKIT_MEMORY_LIMIT"


def available_memory() -> int | None:
    """Bytes of memory available now (``MemAvailable``), None where unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def memory_limit() -> tuple[int | None, str]:
    """(bytes, where the figure comes from) of the limit an NLP must fit in."""
    given = os.environ.get(LIMIT_VARIABLE, "").strip()
    if given:
        scale = {"K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}.get(given[-1:].upper(), 1)
        try:
            return int(float(given[:-1] if scale > 1 else given) * scale), f"{LIMIT_VARIABLE}={given}"
        except ValueError:
            raise MethodOptionError(f"{LIMIT_VARIABLE}={given!r} is not a size (e.g. 64G, 500M)") from None
    return available_memory(), "the memory available on this machine"


def gigabytes(n: float) -> str:
    return f"{n / (1 << 30):.3g} GB"


def check_nlp_size(what: str, variables: int, constraints: int) -> None:
    """Raise :class:`ocp.errors.ResourceLimitError` when an NLP of this size would not fit the limit."""
    limit, source = memory_limit()
    need = BYTES_PER_VARIABLE * int(variables)
    if limit is None or need <= limit:
        return
    raise ResourceLimitError(
        f"{what}: the NLP would have {variables:,} variables and {constraints:,} constraints, an estimated "
        f"{gigabytes(need)} of memory ({BYTES_PER_VARIABLE} bytes per variable with IPOPT), more than the "
        f"{gigabytes(limit)} of {source}; use fewer nodes or intervals (mesh refinement places them where "
        f"the error is) or set {LIMIT_VARIABLE}")
