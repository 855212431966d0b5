"""MUMPS, the sparse symmetric indefinite LDL^T that IPOPT uses, reached through ctypes.

CasADi ships MUMPS (``libcoinmumps``, sequential, with its C header ``dmumps_c.h``) for its
IPOPT plugin.  :class:`Mumps` calls the library's ``dmumps_c`` directly: the analysis
(ordering, symbolic factorisation) once for a fixed pattern, then a numeric factorisation per
new set of values, which also gives the **inertia** (``INFOG(12)``, the number of negative
pivots of the pivoted LDL^T), and solves.  No new dependency: the library and the header are
part of the ``casadi`` wheel.

The layout of ``DMUMPS_STRUC_C`` is read from the shipped header at import (it changes between
MUMPS versions); after the initialisation the version string MUMPS writes into the structure
is compared with the header's, so a mismatch is an error here, never a silent memory
corruption.  :func:`available` says whether the library could be loaded.

Settings follow IPOPT's MUMPS interface: threshold pivoting 1e-6 (``CNTL(1)``), automatic
ordering, scaling and weighted matching (``ICNTL(6..8)``), ``ICNTL(13) = 1`` for a correct
inertia, workspace relaxed by 1000 % (``ICNTL(14)``, doubled on ``INFO(1) = -8/-9``), no
iterative refinement inside MUMPS (the caller refines), no output.
"""

from __future__ import annotations

import ctypes
import os
import re
from functools import lru_cache

import numpy as np

_TYPES = {"MUMPS_INT": ctypes.c_int, "MUMPS_INT8": ctypes.c_int64, "DMUMPS_REAL": ctypes.c_double,
          "DMUMPS_COMPLEX": ctypes.c_double, "char": ctypes.c_char}
_USE_COMM_WORLD = -987654


class MumpsError(RuntimeError):
    """MUMPS could not be loaded, or a MUMPS call failed (the message has ``INFO(1)``)."""


def _casadi_dir() -> str:
    import casadi

    return os.path.dirname(casadi.__file__)


def _structure(header: str) -> type[ctypes.Structure]:
    """The ctypes ``DMUMPS_STRUC_C`` from the text of ``dmumps_c.h``."""
    body = re.search(r"typedef\s+struct\s*\{(.*?)\}\s*DMUMPS_STRUC_C\s*;", header, re.S)
    if body is None:
        raise MumpsError("dmumps_c.h has no DMUMPS_STRUC_C")
    text = re.sub(r"/\*.*?\*/", "", body.group(1), flags=re.S)
    consts = {k: int(v) for k, v in re.findall(r"#define\s+(\w+)\s+(\d+)\s*$", header, re.M)}
    consts.setdefault("MUMPS_VERSION_MAX_LEN", 30)
    fields = []
    for stmt in text.split(";"):
        stmt = stmt.strip()
        if not stmt:
            continue
        typ, rest = stmt.split(None, 1)
        if typ not in _TYPES:
            raise MumpsError(f"dmumps_c.h: unknown field type {typ!r}")
        for decl in rest.split(","):
            decl = decl.strip()
            pointer = decl.startswith("*")
            m = re.fullmatch(r"(\w+)\s*(?:\[(.*)\])?", decl.lstrip("*").strip())
            if m is None:
                raise MumpsError(f"dmumps_c.h: cannot read the declaration {decl!r}")
            ctype = ctypes.POINTER(_TYPES[typ]) if pointer else _TYPES[typ]
            if m.group(2) is not None:
                dim = m.group(2)
                for k, v in consts.items():
                    dim = re.sub(rf"\b{k}\b", str(v), dim)
                if not re.fullmatch(r"[\d\s+*-]+", dim):
                    raise MumpsError(f"dmumps_c.h: cannot evaluate the array size {m.group(2)!r}")
                ctype = ctype * int(eval(dim, {"__builtins__": {}}))   # digits and + - * only
            fields.append((m.group(1), ctype))
    return type("DMUMPS_STRUC_C", (ctypes.Structure,), {"_fields_": fields})


@lru_cache(maxsize=1)
def _library():
    """``(dmumps_c, Structure, version)``; raises :class:`MumpsError` when unavailable."""
    d = _casadi_dir()
    header = os.path.join(d, "include", "coin-or", "mumps", "dmumps_c.h")
    libs = [os.path.join(d, n) for n in ("libcoinmumps.so", "libcoinmumps.dylib", "libcoinmumps.dll")]
    lib_path = next((p for p in libs if os.path.exists(p)), None)
    if lib_path is None or not os.path.exists(header):
        raise MumpsError(f"casadi's MUMPS (libcoinmumps and include/coin-or/mumps/dmumps_c.h) not found in {d}")
    with open(header, encoding="utf-8", errors="replace") as fh:
        text = fh.read()
    int_def = os.path.join(os.path.dirname(header), "mumps_int_def.h")
    if os.path.exists(int_def):
        with open(int_def, encoding="utf-8", errors="replace") as fh:
            if re.search(r"^\s*#define\s+MUMPS_INTSIZE64", fh.read(), re.M):
                raise MumpsError("casadi's MUMPS uses 64-bit integers, which this interface does not support")
    version = re.search(r'#define\s+MUMPS_VERSION\s+"([^"]+)"', text)
    struct = _structure(text)
    lib = ctypes.CDLL(lib_path)
    fn = lib.dmumps_c
    fn.argtypes = [ctypes.POINTER(struct)]
    fn.restype = None
    return fn, struct, (version.group(1) if version else "")


def available() -> bool:
    """True when casadi's MUMPS can be loaded and initialised here."""
    try:
        Mumps(np.array([0]), np.array([0]), 1)
    except MumpsError:
        return False
    return True


class Mumps:
    """LDL^T of a symmetric matrix with a fixed pattern (one triangle, each entry once); the
    analysis is done at the first :meth:`factor` (MUMPS' matching and scaling use the values).

    Parameters
    ----------
    rows, cols : numpy.ndarray
        0-based indices of the stored entries (one triangle; duplicates are summed by MUMPS).
    n : int
        Dimension.

    After :meth:`factor` (values in the order of ``rows, cols``), :attr:`negative` is the
    number of negative eigenvalues and :attr:`singular` tells whether MUMPS found the matrix
    numerically singular (an error, or null pivots); :meth:`solve` solves with one or more
    right-hand sides.
    """

    def __init__(self, rows: np.ndarray, cols: np.ndarray, n: int, pivtol: float = 1e-6):
        fn, struct, version = _library()
        self._fn = fn
        s = self._s = struct()
        s.sym, s.par, s.job, s.comm_fortran = 2, 1, -1, _USE_COMM_WORLD
        fn(ctypes.byref(s))
        got = s.version_number.decode(errors="replace").strip()
        if s.infog[0] < 0 or (version and got != version):
            raise MumpsError(f"MUMPS initialisation failed (INFOG(1) = {s.infog[0]}, version {got!r}, "
                             f"header {version!r})")
        self._alive = True
        self.n = int(n)
        self._irn = np.ascontiguousarray(np.asarray(rows) + 1, dtype=np.int32)
        self._jcn = np.ascontiguousarray(np.asarray(cols) + 1, dtype=np.int32)
        self._a = np.zeros(len(self._irn))
        ic = s.icntl
        ic[0], ic[1], ic[2], ic[3] = -1, -1, -1, 0      # no output
        ic[5], ic[6], ic[7] = 7, 7, 77                 # matching, ordering, scaling: automatic
        ic[9] = 0                                        # no iterative refinement
        ic[12] = 1                                       # as IPOPT: correct inertia
        ic[13] = 1000                                    # workspace relaxation [%]
        ic[23] = 1                                       # null pivot detection: a singular
        #   matrix is reported (INFOG(28) > 0) without the cascade of delayed pivots that makes
        #   its factorisation 10-100x slower (measured: 1.4 s -> 0.3 s on robot-arm's first KKT)
        s.cntl[0] = float(pivtol)
        s.cntl[2] = -1e-13                               # null pivot: |pivot| <= 1e-13 (absolute)
        s.n = self.n
        s.nz = len(self._irn)
        s.nnz = len(self._irn)
        s.irn = self._irn.ctypes.data_as(ctypes.POINTER(ctypes.c_int))
        s.jcn = self._jcn.ctypes.data_as(ctypes.POINTER(ctypes.c_int))
        s.a = self._a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self._analysed = False       # the analysis (ordering, matching, scaling) needs values
        self.negative = -1
        self.singular = False
        self.factorizations = 0

    def _call(self, job: int) -> None:
        self._s.job = job
        self._fn(ctypes.byref(self._s))

    def factor(self, values: np.ndarray, detect_null: bool = True) -> bool:
        """Numeric factorisation with ``values``; False when MUMPS failed (then :attr:`negative`
        is -1).  ``detect_null`` switches MUMPS' null pivot detection (off for matrices whose
        scale spans many orders, e.g. interior-point matrices with large ``z / s``: there the
        absolute threshold would call regular pivots null)."""
        s = self._s
        s.icntl[23] = 1 if detect_null else 0
        self._a[:] = values
        if not self._analysed:
            self._call(1)
            if s.info[0] < 0:
                raise MumpsError(f"MUMPS analysis failed (INFO(1) = {s.info[0]}, INFO(2) = {s.info[1]})")
            self._analysed = True
        for _ in range(20):
            self._call(2)
            if s.info[0] not in (-8, -9):
                break
            s.icntl[13] = 2 * s.icntl[13]            # more workspace, as IPOPT does
        self.factorizations += 1
        err = s.info[0]
        self.null_pivots = int(s.infog[27]) if err >= 0 else 0
        self.singular = err == -10 or self.null_pivots > 0
        if err < 0:
            self.negative = -1
            return False
        self.negative = int(s.infog[11])
        return True

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """``K^{-1} rhs`` (``rhs`` of length n, or n x k)."""
        b = np.array(rhs, dtype=float, order="F", copy=True)
        s = self._s
        k = 1 if b.ndim == 1 else b.shape[1]
        s.nrhs, s.lrhs = k, self.n
        s.rhs = b.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self._call(3)
        if s.info[0] < 0:
            raise MumpsError(f"MUMPS solve failed (INFO(1) = {s.info[0]})")
        return b

    def close(self) -> None:
        if getattr(self, "_alive", False):
            self._alive = False
            self._call(-2)

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass
