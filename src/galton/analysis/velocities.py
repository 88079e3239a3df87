"""Per-drop averages and their ensemble means: velocities and residence time.

Inputs: net horizontal displacement r (m), residence time t (s), board height H (m).
"""

from dataclasses import dataclass

import numpy as np
from scipy import stats


@dataclass(frozen=True)
class MeanWithInterval:
    """An ensemble mean with its 95 % confidence interval (Student t), in the input's units."""

    mean: float
    low: float
    high: float
    n: int

    def as_dict(self, name):
        """``{name: mean, name_ci95: [low, high]}`` for a summary file."""
        return {name: self.mean, f"{name}_ci95": [self.low, self.high]}


def mean_with_interval(values, confidence=0.95):
    """Mean of the finite values and its Student-t confidence interval."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    n = len(values)
    mean = float(np.mean(values)) if n else float("nan")
    if n < 2:
        return MeanWithInterval(mean, float("nan"), float("nan"), n)
    half = stats.t.ppf(0.5 + confidence / 2, n - 1) * stats.sem(values)
    return MeanWithInterval(mean, float(mean - half), float(mean + half), n)


def drop_velocities(displacement, residence_time, height):
    """Per-drop mean velocities: V_x = r / t and V_y = H / t (m/s), arrays of shape (n,)."""
    t = np.asarray(residence_time, dtype=float)
    return np.asarray(displacement, dtype=float) / t, height / t


def free_fall_bounds(height, in_plane_gravity, convention="standard"):
    """Fastest possible passage of a board: free fall over H under g∥.

    Returns
    -------
    (float, float)
        Largest speed ``sqrt(2 g∥ H)`` (m/s) and shortest time ``sqrt(2 H / g∥)`` (s); under
        ``convention="reference"`` the reference study's ``sqrt(H / 2 g∥)`` for the time.

    Examples
    --------
    >>> [round(v, 3) for v in free_fall_bounds(0.3929, 9.80665)]
    [2.776, 0.283]
    """
    speed = np.sqrt(2.0 * in_plane_gravity * height)
    if convention == "reference":
        return float(speed), float(np.sqrt(height / (2.0 * in_plane_gravity)))
    return float(speed), float(np.sqrt(2.0 * height / in_plane_gravity))
