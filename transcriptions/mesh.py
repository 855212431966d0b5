"""Meshes: the partition of the normalised time [-1, 1] into intervals."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ocp.errors import MethodOptionError


def mesh_boundaries(intervals: int = 1, fractions: Sequence[float] | None = None) -> np.ndarray:
    """Interval boundaries in normalised time tau in [-1, 1].

    Parameters
    ----------
    intervals : int
        Number of uniform intervals (used when ``fractions`` is None).
    fractions : sequence of float, optional
        Relative interval lengths (positive; normalised to sum 1).

    Returns
    -------
    numpy.ndarray
        ``K + 1`` increasing values from -1 to 1.
    """
    if fractions is None:
        if isinstance(intervals, bool) or not isinstance(intervals, (int, np.integer)):
            raise MethodOptionError(f"intervals must be a whole number >= 1, got {intervals!r}")
        if intervals < 1:
            raise MethodOptionError(f"intervals must be >= 1, got {intervals}")
        return np.linspace(-1.0, 1.0, int(intervals) + 1)
    fr = np.asarray(fractions, dtype=float).reshape(-1)
    if fr.size == 0 or not np.all(np.isfinite(fr)) or np.any(fr <= 0):
        raise MethodOptionError(
            f"mesh fractions must be positive finite numbers, got {list(fractions)!r}"
        )
    edges = np.concatenate([[0.0], np.cumsum(fr) / fr.sum()])
    b = -1.0 + 2.0 * edges
    b[0], b[-1] = -1.0, 1.0
    return b


def as_degrees(nodes, n_intervals: int, minimum: int = 1) -> list[int]:
    """Broadcast ``nodes`` (an int or one int per interval) to a list of ints."""
    if isinstance(nodes, (int, np.integer)) and not isinstance(nodes, bool):
        degs = [int(nodes)] * n_intervals
    else:
        try:
            degs = [int(n) for n in nodes]
        except TypeError:
            raise MethodOptionError(f"nodes must be a whole number >= {minimum}, got {nodes!r}") from None
        if len(degs) != n_intervals:
            raise MethodOptionError(
                f"nodes lists {len(degs)} values but the mesh has {n_intervals} intervals"
            )
    for d in degs:
        if d < minimum:
            raise MethodOptionError(f"nodes must be >= {minimum} for this transcription, got {d}")
    return degs
