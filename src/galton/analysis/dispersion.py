"""Dispersion of exit positions: the radial method, the exit variance and σ² per height.

Inputs are displacements from the release point (m), times (s) and heights (m).
"""

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

#: Points of the radial curve used in its fit: those with N / N0 at most this.
RADIAL_FIT_FRACTION = 0.95
#: Bootstrap resamples of the radial slope's standard error, and most drops per resample.
RADIAL_BOOTSTRAP = 100
RADIAL_BOOTSTRAP_SIZE = 20_000


@dataclass(frozen=True)
class RadialResult:
    """The radial dispersion curve and its fit.

    Attributes
    ----------
    r_squared : ndarray, shape (n,)
        Sorted squared exit distances r² (m²).
    log_ratio : ndarray, shape (n,)
        ln(N0 / (N0 - N)) with N the drops within |x| < r (N0 in all).
    fit_mask : ndarray of bool, shape (n,)
        Points used in the fit (N / N0 ≤ 0.95: the last few carry a divergent logarithm).
    slope, slope_stderr, intercept : float
        r² ≈ slope ln(N0/(N0-N)) + intercept (m², m², m²); slope = 4 D t; the slope's
        standard error is a bootstrap over drops.
    diffusion : float or None
        slope / (4 t) (m²/s) when a residence time t was given, else None.
    """

    r_squared: np.ndarray
    log_ratio: np.ndarray
    fit_mask: np.ndarray
    slope: float
    slope_stderr: float
    intercept: float
    diffusion: float | None


def radial_dispersion(displacement, residence_time=None):
    """The radial dispersion method of packed-bed percolation experiments.

    Sort |r| of the exit displacements; for each r let N be the number of drops within
    |x| < r of N0 in all. For a two-dimensional isotropic Gaussian spread of variance
    2 D t per axis, r² = 4 D t ln(N0 / (N0 - N)) exactly, so the slope is 4 D t and
    D = slope / (4 t).

    Applied to one-dimensional exit positions (a Galton board) the curve is not a straight
    line: for a 1-D Gaussian of variance σ² the fitted slope over N/N0 ≤ 0.95 is about
    1.22 σ² (intercept -0.27 σ²) instead of 2 σ², so D_radial ≈ 0.61 D (tested). Compare radial
    slopes with radial slopes (map against DEM or experiment), as the reference study did;
    for D itself prefer the exit variance.

    Parameters
    ----------
    displacement : array_like, shape (n,) or (n, 2)
        Exit displacements from the release point (m); rows of (x, y) for a 2-D spread.
    residence_time : float, optional
        Mean residence time t (s).

    Returns
    -------
    RadialResult

    Examples
    --------
    >>> spread = np.random.default_rng(0).normal(0, np.sqrt(2 * 1e-4 * 3.0), (50_000, 2))
    >>> round(radial_dispersion(spread, residence_time=3.0).diffusion / 1e-4, 1)
    1.0
    """
    displacement = np.asarray(displacement, dtype=float)
    radius = np.abs(displacement) if displacement.ndim == 1 else np.hypot(*displacement.T)
    radius = radius[np.isfinite(radius)]
    n0 = len(radius)
    if n0 < 3:
        raise ValueError("the radial method needs at least 3 drops")
    r_squared, log_ratio, fit_mask, (slope, intercept) = _radial_fit(radius)
    diffusion = None if residence_time is None else float(slope / (4.0 * residence_time))
    return RadialResult(r_squared, log_ratio, fit_mask, float(slope), _slope_stderr(radius), float(intercept),
                        diffusion)


def _radial_fit(radius):
    radius = np.sort(radius)
    n0 = len(radius)
    # N(r_k) counts drops strictly inside r_k: with sorted radii and no ties, k of them.
    inside = np.searchsorted(radius, radius, side="left")
    log_ratio = np.log(n0 / (n0 - inside))
    fit_mask = inside / n0 <= RADIAL_FIT_FRACTION
    return radius**2, log_ratio, fit_mask, _line(log_ratio[fit_mask], radius[fit_mask] ** 2)


def _line(x, y):
    """Least-squares (slope, intercept) of y on x, by scipy.stats.linregress's own arithmetic
    (the same numbers bit for bit) without its per-call checks, which cost 30 times the fit
    in the bootstrap's hundred fits per ensemble."""
    if len(x) == 0 or np.amax(x) == np.amin(x):  # as linregress refuses them
        raise ValueError("cannot fit a line: all x values are identical" if len(x) else "no points to fit")
    ssxm, ssxym, _, _ = np.cov(x, y, bias=1).flat
    slope = ssxym / ssxm
    return slope, np.mean(y, None) - slope * np.mean(x, None)


def _slope_stderr(radius, resamples=RADIAL_BOOTSTRAP, largest=RADIAL_BOOTSTRAP_SIZE, seed=0):
    """Bootstrap standard error of the radial slope over drops. (The fit's own error is far
    too small: the sorted points are strongly correlated.) Ensembles over ``largest`` drops
    are resampled ``largest`` at a time and the error scaled by sqrt(largest / n), as for
    any statistic whose error falls as 1/sqrt(n). The resamples are fitted together, as
    rows of arrays (8 ms for a c sweep's 2000 drops, against 22 ms one at a time)."""
    rng = np.random.default_rng(seed)
    radius = np.sort(radius)
    size = min(len(radius), largest)
    block = max(1, min(resamples, 200_000 // size))  # a block's arrays stay in the cache
    slopes = []
    for start in range(0, resamples, block):
        picks = rng.integers(0, len(radius), (min(block, resamples - start), size))
        picks.sort(axis=1)  # drops in order of radius: each resample sorted
        slopes.append(_radial_slopes(radius[picks]))
    return float(np.std(np.concatenate(slopes), ddof=1) * np.sqrt(size / len(radius)))


@njit(cache=True)
def _radial_slopes(radii):
    """The radial fit's slope (m²) of each row of ``radii`` (sorted radii, m), with ties as
    :func:`_radial_fit` counts them: N(r) counts the drops strictly inside r. One pass per
    row over the fitted points, not a dozen over arrays of every resample: the bootstrap of a
    2000-drop ensemble took 8.9 ms so in NumPy, most of a c sweep's analysis."""
    rows, n0 = radii.shape
    slopes = np.empty(rows)
    log_ratio = np.empty(n0)
    for row in range(rows):
        inside = 0
        count = 0
        sum_x = sum_y = 0.0
        for j in range(n0):
            if j > 0 and radii[row, j] != radii[row, j - 1]:
                inside = j
            if inside / n0 > RADIAL_FIT_FRACTION:
                break  # inside only grows: no later point is fitted
            log_ratio[j] = math.log(n0 / (n0 - inside))
            sum_x += log_ratio[j]
            sum_y += radii[row, j] ** 2
            count += 1
        mean_x, mean_y = sum_x / count, sum_y / count
        sxx = sxy = 0.0
        for j in range(count):
            dx = log_ratio[j] - mean_x
            sxx += dx * dx
            sxy += dx * (radii[row, j] ** 2 - mean_y)
        if not sxx > 0.0:  # as _line refuses them
            raise ValueError("cannot fit a line: all x values are identical")
        slopes[row] = sxy / sxx
    return slopes


def variance_diffusion(displacement, residence_time):
    """D from the exit variance, σ² = 2 D t (m²/s), and its standard error.

    Parameters
    ----------
    displacement : array_like, shape (n,)
        Exit displacements (m).
    residence_time : float
        Mean residence time t (s, or rows for the map model).

    Returns
    -------
    (float, float)
        D and its standard error, from the variance's error σ² sqrt(2/(n-1)) for
        near-Gaussian data.

    Examples
    --------
    >>> x = np.random.default_rng(0).normal(0, np.sqrt(2 * 1e-4 * 6.0), 20_000)
    >>> d, err = variance_diffusion(x, 6.0)
    >>> bool(abs(d - 1e-4) < 3 * err)
    True
    """
    displacement = np.asarray(displacement, dtype=float)
    variance = np.var(displacement, ddof=1)
    d = variance / (2.0 * residence_time)
    return float(d), float(d * np.sqrt(2.0 / (len(displacement) - 1)))


def dispersion_per_height(displacement, height):
    """σ² / (2 H): exit variance per unit board height (m), comparable across boards."""
    return float(np.var(np.asarray(displacement, dtype=float), ddof=1) / (2.0 * height))
