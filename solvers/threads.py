"""One BLAS thread while a backend solves.

The factorisations and dense kernels of a solve here are small (MUMPS' frontal matrices, the
dense blocks of a pseudospectral interval), and a multi-threaded BLAS spends more time waking
and spinning its threads than it saves (docs/benchmarks.md, "BLAS threads",
``benchmarks/blas_threads.py``: the quadrotor on one LG interval of 40 nodes, IPOPT on 2
cores, 3.68 s wall / 7.33 s CPU with CasADi's OpenBLAS at 2 threads against 3.45 / 3.59 s at
one).

Two BLAS libraries can be in the process:

* numpy's and scipy's, limited through ``threadpoolctl`` (an optional dependency: without
  it they are left alone);
* CasADi's own OpenBLAS (``libcasadi-tp-openblas``, which IPOPT's and the sqp backend's MUMPS
  call), which ``threadpoolctl`` does not find: it is set through its
  ``openblas_set_num_threads`` and put back afterwards.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import glob
import os
from typing import Iterator

@functools.cache
def casadi_openblas():
    """CasADi's bundled OpenBLAS as a ctypes library with ``openblas_set_num_threads``, or
    None (a CasADi built against another BLAS).

    The copy IPOPT's MUMPS is linked to is the one loaded under its soname
    (``libcasadi-tp-openblas.so.0``); the wheel has other, separate files of the same library
    (not symbolic links), and loading one of those would start a second OpenBLAS.  Found once
    per process."""
    try:
        import casadi
    except ImportError:  # pragma: no cover - casadi is a dependency
        return None
    found = sorted(glob.glob(os.path.join(os.path.dirname(casadi.__file__), "libcasadi-tp-openblas*")))
    found.sort(key=lambda p: not p.endswith(".so.0"))      # the soname's copy first
    for path in found:
        try:
            lib = ctypes.CDLL(path)
            lib.openblas_get_num_threads.restype = ctypes.c_int
            lib.openblas_set_num_threads.argtypes = [ctypes.c_int]
            return lib
        except (OSError, AttributeError):
            continue
    return None


@contextlib.contextmanager
def blas_threads(n: int | None = 1) -> Iterator[None]:
    """Run the block with ``n`` BLAS threads in numpy's and CasADi's BLAS (None: as they are)."""
    if n is None:
        yield
        return
    n = int(n)
    lib = casadi_openblas()
    before = None
    if lib is not None:
        before = int(lib.openblas_get_num_threads())
        if before != n:
            lib.openblas_set_num_threads(n)
    try:
        with _numpy_limit(n):
            yield
    finally:
        if lib is not None and before is not None and before != n:
            lib.openblas_set_num_threads(before)


@functools.cache
def _numpy_controller():
    """threadpoolctl's controller, found once per process (its library scan: 5 ms), or None."""
    try:
        from threadpoolctl import ThreadpoolController
    except ImportError:  # optional dependency
        return None
    return ThreadpoolController()


def _numpy_limit(n: int):
    ctl = _numpy_controller()
    return contextlib.nullcontext() if ctl is None else ctl.limit(limits=n, user_api="blas")
