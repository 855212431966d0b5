"""Automatic scaling of NLP variables, constraints and objective.

Scale factors are derived from the bounds and, where a bound is infinite,
from the magnitude of the initial guess.  The NLP is built in scaled variables
(physical = scale * scaled); constraint rows are divided by their scale.  The
rules are plain functions so they can be tested and reused by any transcription.
"""

from __future__ import annotations

import numpy as np

_MIN_SCALE = 1e-8


def variable_scale(lower: np.ndarray, upper: np.ndarray, guess_magnitude: np.ndarray,
                   hint: np.ndarray | None = None, user: np.ndarray | None = None) -> np.ndarray:
    """Scale factor of each variable.

    Parameters
    ----------
    lower, upper : array
        Bounds (may be infinite).
    guess_magnitude : array
        Largest absolute value of the guess of each variable.
    hint : array, optional
        Scale suggested by the declaration (``Variable.scale`` or bounds).
    user : array, optional
        Explicit scales (NaN where not given); they win.

    Returns
    -------
    numpy.ndarray
        Positive factors: the largest finite bound magnitude when both bounds
        are finite, else the guess magnitude, else 1.
    """
    lower = np.asarray(lower, float)
    upper = np.asarray(upper, float)
    g = np.abs(np.asarray(guess_magnitude, float))
    both = np.isfinite(lower) & np.isfinite(upper)
    bound_mag = np.where(both, np.maximum(np.abs(np.where(both, lower, 0)), np.abs(np.where(both, upper, 0))), 0.0)
    scale = np.where(bound_mag > 0, bound_mag, np.where(g > 0, g, 1.0))
    # a one-sided bound is a magnitude hint when the guess says nothing
    one = np.isfinite(lower) ^ np.isfinite(upper)
    onemag = np.where(one, np.abs(np.where(np.isfinite(lower), lower, np.where(np.isfinite(upper), upper, 0))), 0)
    scale = np.where(one & (g == 0) & (onemag > 0), onemag, scale)
    if hint is not None:
        hint = np.asarray(hint, float)
        scale = np.where(np.isfinite(hint) & (hint > 0) & ~both & (g == 0), hint, scale)
    if user is not None:
        user = np.asarray(user, float)
        scale = np.where(np.isfinite(user) & (user > 0), user, scale)
    return np.maximum(scale, _MIN_SCALE)


def constraint_scale(lower: np.ndarray, upper: np.ndarray, value_at_guess: np.ndarray) -> np.ndarray:
    """Scale factor of each inequality/equality row from its bounds or its value at the guess."""
    lower = np.asarray(lower, float)
    upper = np.asarray(upper, float)
    v = np.abs(np.asarray(value_at_guess, float))
    mag = np.zeros_like(lower)
    for b in (lower, upper):
        fin = np.isfinite(b)
        mag = np.where(fin, np.maximum(mag, np.abs(np.where(fin, b, 0.0))), mag)
    # rows with zero bounds: scaled down by a large value at the guess, never amplified (a row
    # the guess satisfies to rounding error would otherwise get the 1e-6 floor, i.e. x 1e6)
    scale = np.where(mag > 0, mag, np.where(np.isfinite(v) & (v > 1.0), v, 1.0))
    return np.maximum(scale, 1e-6)


def objective_scale(value_at_guess: float) -> float:
    """Scale of the objective: its magnitude at the guess, clipped to [1, 1e8]."""
    v = abs(float(value_at_guess)) if np.isfinite(value_at_guess) else 1.0
    return float(min(max(v, 1.0), 1e8))
