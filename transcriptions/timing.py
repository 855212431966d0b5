"""How the points' times, the quadrature weights and the interval lengths depend on the mesh.

A layout's point ``j`` of interval ``k`` (local time ``xi_j`` in [-1, 1]) sits at the
normalised time::

    tau_j = b_k + (xi_j + 1)/2 (b_{k+1} - b_k)

and the interval's collocation defect and quadrature carry its length through
``d tau / d xi = (b_{k+1} - b_k)/2``: the defect ``A X - (h_k/2) B F`` has
``h_k/2 = (t_f - t_0)/2 * d tau/d xi`` and the running cost's weights in tau are
``d tau/d xi * w``.  On a fixed mesh the boundaries ``b`` are numbers and all of this
is folded into constant matrices.  With free mesh points (Agamawi, Hager & Rao 2020)
some interior boundaries are decision variables; ``tau``, the weights and the lengths
are then linear in ``b`` (all ``K + 1`` boundaries)::

    tau = T b,    weights = W b,    d tau/d xi of interval k = (b_{k+1} - b_k)/2

(``T`` the layout's ``tau_map``, ``W`` its ``quad_map``; a collocation point shared by
two intervals (trapezoidal, Hermite-Simpson) takes each interval's own length), and the
neighbouring free boundaries are kept in order by the rows ``b_{k+1} - b_k >= gap``.

:class:`FixedMesh` and :class:`FreeMesh` answer the same questions (:class:`MeshTiming`)
for the stages of :meth:`transcriptions.base.Transcription.transcribe`, each in its own
way; :func:`mesh_timing` gives the one a layout needs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
from scipy.sparse import csr_matrix

from ocp.errors import MethodOptionError

if TYPE_CHECKING:
    from .base import Layout


def sparse_matrix(rows, cols, vals, m: int, n: int) -> csr_matrix:
    """A scipy CSR matrix (m, n) from triplets (duplicates summed)."""
    return csr_matrix((np.asarray(vals, float), (np.asarray(rows, int), np.asarray(cols, int))), shape=(m, n))


#: how far (relative) a boundary may lie outside bounds given explicitly and count as on them:
#: rounding of the bounds' arithmetic, never a real violation
BOUND_ROUNDING = 1e-12


def check_free_boundaries(free, boundaries: np.ndarray, gap: float) -> dict[int, tuple[float, float]]:
    """Normalise ``free_boundaries`` to {k: (lower, upper)} in tau (interior boundaries only).

    ``free`` is None, a sequence of boundary ids ``k`` (1..K-1; bounds: the
    neighbouring boundaries +- ``gap``) or a dict ``{k: (lower, upper)}`` with
    bounds in tau in (-1, 1).  Neighbouring free boundaries are kept in order by
    a linear constraint ``b_{k+1} - b_k >= gap``.

    A boundary closer than ``gap`` to a neighbour (where an earlier solve left it: the NLP keeps
    the gap to its constraint tolerance, and ``b_{k-1} + gap`` may round above ``b_k``) widens its
    derived bounds to include where it is; one outside bounds given explicitly by more than
    :data:`BOUND_ROUNDING` (relative) is an error, as is a boundary outside its neighbours.
    """
    if free is None:
        return {}
    K = len(boundaries) - 1
    items = free.items() if isinstance(free, dict) else ((k, None) for k in free)
    out: dict[int, tuple[float, float]] = {}
    for k, bd in items:
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not (0 < int(k) < K):
            raise MethodOptionError(
                f"free_boundaries: {k!r} is not an interior mesh boundary (1..{K - 1} for {K} intervals)")
        k = int(k)
        at = float(boundaries[k])
        if bd is None:
            if not (boundaries[k - 1] < at < boundaries[k + 1]):
                raise MethodOptionError(
                    f"free_boundaries: boundary {k} at tau = {at:.17g} is not between its neighbours "
                    f"{boundaries[k - 1]:.17g} and {boundaries[k + 1]:.17g}")
            lo, up = float(boundaries[k - 1]) + gap, float(boundaries[k + 1]) - gap
            lo, up = max(lo, -1.0 + gap), min(up, 1.0 - gap)
            lo, up = min(lo, at), max(up, at)              # closer than the gap: where it is
        else:
            lo, up = (float(v) for v in bd)
            lo, up = max(lo, -1.0 + gap), min(up, 1.0 - gap)
            slack = BOUND_ROUNDING * max(1.0, abs(at))
            if not (lo - slack <= at <= up + slack):
                raise MethodOptionError(
                    f"free_boundaries: boundary {k} at tau = {at:.17g} lies outside its bounds "
                    f"[{lo:.17g}, {up:.17g}]")
            lo, up = min(lo, at), max(up, at)
        out[k] = (lo, up)
    return out


def lay_out_free_boundaries(layout: "Layout", free: dict[int, tuple[float, float]]) -> None:
    """Make the boundaries ``free`` ({k: (lower, upper)}) decision variables of ``layout``.

    They take the last entries of the decision vector (``b_index``, ``layout.n`` grows);
    ``tau_map`` and ``quad_map`` are the matrices ``T`` and ``W`` of the module docstring.
    """
    K = len(layout.schemes)
    ids = sorted(free)
    layout.free_boundaries = ids
    layout.b_index = np.arange(layout.n, layout.n + len(ids))
    layout.n = layout.n + len(ids)
    layout.b_lower = np.array([free[k][0] for k in ids])
    layout.b_upper = np.array([free[k][1] for k in ids])
    tr_, tc_, tv_ = [], [], []
    for k, sc in enumerate(layout.schemes):
        w = (sc.points + 1.0) * 0.5
        for j, pid in enumerate(layout.interval_points[k]):
            if k > 0 and j == 0:
                continue                     # shared with the previous interval (= b_k)
            tr_ += [pid, pid]; tc_ += [k, k + 1]; tv_ += [1.0 - w[j], w[j]]
    layout.tau_map = sparse_matrix(tr_, tc_, tv_, len(layout.tau), K + 1)
    wr_, wc_, wv_ = [], [], []
    for k, (sc, cids) in enumerate(zip(layout.schemes, layout.interval_colloc)):
        for c, w in zip(cids, sc.weights):
            wr_ += [int(c), int(c)]; wc_ += [k, k + 1]; wv_ += [-0.5 * w, 0.5 * w]
    layout.quad_map = sparse_matrix(wr_, wc_, wv_, len(layout.colloc), K + 1)


@dataclass
class MeshSymbols:
    """The mesh quantities of one NLP as expressions of its decision vector.

    ``tau`` (1 x n_points) and ``weights`` (n_colloc x 1, the quadrature weights in
    tau); ``half_lengths`` (K x 1): ``d tau/d xi`` of each interval where it is not
    folded into the defect matrix (free mesh points), else None.
    """

    tau: Any
    weights: Any
    half_lengths: Any = None


class MeshTiming:
    """What the stages of a transcription ask about the mesh's boundaries (see the module
    docstring); :class:`FixedMesh` and :class:`FreeMesh` answer."""

    #: the NLP has the structure of :mod:`transcriptions.derivatives` (a constant ``tau``)
    structured: bool = False

    def __init__(self, layout: "Layout"):
        self.layout = layout

    def fraction(self, k: int) -> float:
        """The ``d tau/d xi`` of interval ``k`` folded into its defect matrix ``B``."""
        raise NotImplementedError

    def quadrature(self) -> np.ndarray:
        """The quadrature weights in tau of the collocation points at the layout's boundaries
        (n_colloc,)."""
        raise NotImplementedError

    def symbols(self, Vp: ca.MX) -> MeshSymbols:
        """``tau``, the weights and the lengths as expressions of the physical decision vector."""
        raise NotImplementedError

    def dynamics_term(self, mesh: MeshSymbols, half, BF, defect_interval: np.ndarray):
        """``(h/2) B F`` of every defect row (nx x n_defects) from ``half = (tf - t0)/2``,
        ``BF = F B^T`` and the interval of each defect row."""
        raise NotImplementedError

    def start(self, lbx: np.ndarray, ubx: np.ndarray, x0: np.ndarray) -> None:
        """Write the bounds and start of the free boundaries into the (physical) vectors."""
        raise NotImplementedError

    def order_rows(self, Vp: ca.MX, gap: float) -> list[tuple[Any, float]]:
        """``(b_{k+1} - b_k, gap)`` for each pair of neighbouring free boundaries."""
        raise NotImplementedError

    def solved(self, xphys: np.ndarray, quadrature: np.ndarray) -> tuple["Layout", np.ndarray]:
        """The layout and quadrature weights of the solved mesh (``xphys`` the physical
        solution; ``quadrature`` the weights the NLP was built with)."""
        raise NotImplementedError


class FixedMesh(MeshTiming):
    """The boundaries are numbers: every length is folded into the constant matrices."""

    structured = True

    def fraction(self, k: int) -> float:
        b = self.layout.boundaries
        return 0.5 * (b[k + 1] - b[k])

    def quadrature(self) -> np.ndarray:
        lay = self.layout
        wq = np.zeros(len(lay.colloc))
        for k, (sc, cids) in enumerate(zip(lay.schemes, lay.interval_colloc)):
            np.add.at(wq, cids, self.fraction(k) * sc.weights)
        return wq

    def symbols(self, Vp: ca.MX) -> MeshSymbols:
        return MeshSymbols(ca.DM(self.layout.tau).T, ca.DM(self.quadrature()))

    def dynamics_term(self, mesh: MeshSymbols, half, BF, defect_interval: np.ndarray):
        return half * BF

    def start(self, lbx: np.ndarray, ubx: np.ndarray, x0: np.ndarray) -> None:
        return None                   # no boundary is a variable

    def order_rows(self, Vp: ca.MX, gap: float) -> list[tuple[Any, float]]:
        return []

    def solved(self, xphys: np.ndarray, quadrature: np.ndarray) -> tuple["Layout", np.ndarray]:
        return self.layout, quadrature


class FreeMesh(MeshTiming):
    """Some boundaries are variables (``layout.b_index``): ``tau``, the weights and the
    lengths are linear in them."""

    structured = False

    def fraction(self, k: int) -> float:
        return 1.0        # applied symbolically (MeshSymbols.half_lengths)

    def quadrature(self, boundaries: np.ndarray | None = None) -> np.ndarray:
        """The weights ``W b`` at ``boundaries`` (default: the layout's)."""
        b = self.layout.boundaries if boundaries is None else boundaries
        return np.asarray(self.layout.quad_map @ b, float).reshape(-1)

    def boundary_symbols(self, Vp: ca.MX) -> ca.MX:
        """All K + 1 boundaries, the free ones the decision variables."""
        lay = self.layout
        bsym = [ca.MX(float(x)) for x in lay.boundaries]
        for i, k in enumerate(lay.free_boundaries):
            bsym[k] = Vp[int(lay.b_index[i])]
        return ca.vertcat(*bsym)

    def symbols(self, Vp: ca.MX) -> MeshSymbols:
        lay = self.layout
        b = self.boundary_symbols(Vp)
        K = len(lay.schemes)
        ks = np.arange(K)
        halves = sparse_matrix(np.repeat(ks, 2), np.c_[ks, ks + 1].ravel(), np.tile([-0.5, 0.5], K), K, K + 1)
        return MeshSymbols(ca.mtimes(ca.DM(lay.tau_map), b).T, ca.mtimes(ca.DM(lay.quad_map), b),
                           ca.mtimes(ca.DM(halves), b))

    def dynamics_term(self, mesh: MeshSymbols, half, BF, defect_interval: np.ndarray):
        # each defect row belongs to one interval: scale its B term by that interval's length
        rows = mesh.half_lengths[np.asarray(defect_interval, int).tolist()].T
        return half * BF * ca.repmat(rows, BF.size1(), 1)

    def start(self, lbx: np.ndarray, ubx: np.ndarray, x0: np.ndarray) -> None:
        lay = self.layout
        x0[lay.b_index] = lay.boundaries[lay.free_boundaries]
        lbx[lay.b_index], ubx[lay.b_index] = lay.b_lower, lay.b_upper

    def order_rows(self, Vp: ca.MX, gap: float) -> list[tuple[Any, float]]:
        lay = self.layout
        ids = lay.free_boundaries
        return [(Vp[int(lay.b_index[i + 1])] - Vp[int(lay.b_index[i])], gap)
                for i in range(len(ids) - 1) if ids[i + 1] == ids[i] + 1]

    def solved(self, xphys: np.ndarray, quadrature: np.ndarray) -> tuple["Layout", np.ndarray]:
        """A copy of the layout on the optimised boundaries, and its quadrature weights."""
        import copy

        lay = self.layout
        bnd = np.array(lay.boundaries, float)
        bnd[lay.free_boundaries] = xphys[lay.b_index]
        out = copy.copy(lay)
        out.boundaries = bnd
        out.tau = np.asarray(lay.tau_map @ bnd, float).reshape(-1)
        return out, self.quadrature(bnd)


def mesh_timing(layout: "Layout") -> MeshTiming:
    """The timing of ``layout``: :class:`FreeMesh` when it has free mesh points."""
    return FreeMesh(layout) if len(layout.b_index) else FixedMesh(layout)
