"""BLAS threads during a solve (solvers/threads.py)."""

from __future__ import annotations

import sys

import pytest

import ocp
from solvers.ipopt import Ipopt
from solvers.threads import blas_threads, casadi_openblas


def _openblas_or_skip():
    lib = casadi_openblas()
    if lib is None:  # pragma: no cover - the CasADi wheels bundle it
        pytest.skip("this CasADi has no bundled OpenBLAS")
    return lib


def test_one_openblas_is_loaded_the_one_mumps_uses():
    """The wheel ships separate copies of the library; the handle must be the copy IPOPT's MUMPS
    is linked to (loading another starts a second OpenBLAS whose setting changes nothing)."""
    if not sys.platform.startswith("linux"):
        pytest.skip("reads /proc/self/maps")
    ocp.solve("double-integrator", verify=False)          # loads IPOPT and MUMPS
    _openblas_or_skip()
    with open("/proc/self/maps") as fh:
        files = {line.split()[-1] for line in fh if "libcasadi-tp-openblas" in line}
    assert len(files) == 1, files


def test_threads_are_set_inside_and_restored_after():
    lib = _openblas_or_skip()
    before = lib.openblas_get_num_threads()
    with blas_threads(1):
        assert lib.openblas_get_num_threads() == 1
    assert lib.openblas_get_num_threads() == before


@pytest.mark.parametrize("setting, expect", [(1, 1), (None, "unchanged")])
def test_ipopt_solves_with_the_option_s_thread_count(setting, expect):
    lib = _openblas_or_skip()
    before = lib.openblas_get_num_threads()
    seen = []
    sol = ocp.solve("double-integrator", solver="ipopt", verify=False, blas_threads=setting,
                    progress=lambda *a: seen.append(lib.openblas_get_num_threads()))
    assert sol.success and seen
    assert set(seen) == ({1} if expect == 1 else {before})
    assert lib.openblas_get_num_threads() == before


@pytest.mark.parametrize("bad", [0, -2, 1.5, "one", True])
def test_bad_blas_threads_is_refused(bad):
    with pytest.raises(ocp.MethodOptionError, match="blas_threads"):
        Ipopt(blas_threads=bad)
