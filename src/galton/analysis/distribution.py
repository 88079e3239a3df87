"""Exit distribution: histogram, fitted Gaussian, moments, normality tests, shape flags.

Input: exit displacements from the release point (m).
"""

from dataclasses import dataclass, field

import numpy as np
from scipy import signal, stats

#: Shapiro-Wilk is defined for at most this many points; larger samples are thinned evenly.
SHAPIRO_MAX = 5000


@dataclass(frozen=True)
class ExitDistribution:
    """Summary of an exit distribution.

    Attributes
    ----------
    bin_edges : ndarray, shape (n_bins + 1,)
        Histogram bin edges (m).
    counts : ndarray, shape (n_bins,)
        Drops per bin.
    mean, std : float
        Maximum-likelihood Gaussian: mean and standard deviation (m).
    skewness, excess_kurtosis : float
        Sample moments (0 and 0 for a Gaussian).
    normality : dict
        Test name → {"statistic", "p_value"}: Shapiro-Wilk, D'Agostino-Pearson,
        Kolmogorov-Smirnov against the fitted Gaussian, and Anderson-Darling (p-value
        interpolated from its tables).
    peaks : int
        Modes of a kernel density estimate (:func:`density_estimate`) with prominence at
        least 10 % of its maximum.
    multimodal : bool
        More than one mode, or a U shape.
    u_shaped : bool
        The density at the median is below 3/4 of the highest density on each side of it.
    """

    bin_edges: np.ndarray
    counts: np.ndarray
    mean: float
    std: float
    skewness: float
    excess_kurtosis: float
    normality: dict = field(default_factory=dict)
    peaks: int = 1
    multimodal: bool = False
    u_shaped: bool = False


def exit_distribution(displacement, bin_width=None, bin_origin=0.0):
    """Histogram, Gaussian fit, moments, normality tests and shape flags.

    Parameters
    ----------
    displacement : array_like, shape (n,)
        Exit displacements from the release point (m), n ≥ 8.
    bin_width : float, optional
        Histogram bin width (m). Default: the Freedman-Diaconis rule.
    bin_origin : float
        A bin edge (m) when ``bin_width`` is given: bins are ``origin + k * width``.

    Returns
    -------
    ExitDistribution

    Examples
    --------
    >>> dist = exit_distribution(np.random.default_rng(0).normal(0, 0.04, 2000))
    >>> round(dist.std, 2), dist.multimodal
    (0.04, False)
    """
    x = np.asarray(displacement, dtype=float)
    x = x[np.isfinite(x)]
    if len(x) < 8:
        raise ValueError("an exit distribution needs at least 8 drops")
    if bin_width is not None:
        if bin_width <= 0:
            raise ValueError(f"bin width must be positive, not {bin_width}")
        low = bin_origin + np.floor((x.min() - bin_origin) / bin_width) * bin_width
        count = int(np.floor((x.max() - low) / bin_width)) + 1
        edges = low + bin_width * np.arange(count + 1)
    else:
        edges = np.histogram_bin_edges(x, bins="fd") if np.ptp(x) > 0 else np.array([x[0] - 0.5, x[0] + 0.5])
    counts, edges = np.histogram(x, bins=edges)
    mean, std = stats.norm.fit(x)
    normality = {}
    if np.ptp(x) > 0:
        thinned = x[np.linspace(0, len(x) - 1, min(len(x), SHAPIRO_MAX)).astype(int)] if len(x) > SHAPIRO_MAX else x
        w = stats.shapiro(thinned)
        normality["shapiro_wilk"] = {"statistic": float(w.statistic), "p_value": float(w.pvalue)}
        if len(x) >= 20:
            k2 = stats.normaltest(x)
            normality["dagostino_pearson"] = {"statistic": float(k2.statistic), "p_value": float(k2.pvalue)}
        # the exact distribution costs seconds at a million drops; the asymptotic one is exact enough there
        ks = stats.kstest(x, "norm", args=(mean, std), method="auto" if len(x) <= 100_000 else "asymp")
        normality["kolmogorov_smirnov"] = {"statistic": float(ks.statistic), "p_value": float(ks.pvalue)}
        normality["anderson_darling"] = _anderson_darling(x)
    peaks, u_shaped = _shape(x)
    return ExitDistribution(edges, counts, float(mean), float(std), float(stats.skew(x)),
                            float(stats.kurtosis(x)), normality, peaks, bool(peaks > 1 or u_shaped), u_shaped)


#: Points of the grid the density estimate is evaluated on.
KDE_POINTS = 512


def density_estimate(x, points=KDE_POINTS):
    """Gaussian kernel density estimate of ``x`` on an even grid over its range, with
    Scott's bandwidth (as ``scipy.stats.gaussian_kde``), computed from the histogram on that
    grid by FFT convolution: O(n + grid log grid) instead of O(n x grid), the same density
    to within the grid spacing (tested).

    Returns
    -------
    (ndarray, ndarray, float)
        Grid (m), density (1/m) and the bandwidth (m).
    """
    bandwidth = np.std(x, ddof=1) * len(x) ** -0.2
    edges = np.linspace(x.min(), x.max(), points + 1)
    counts, _ = np.histogram(x, edges)
    spacing = edges[1] - edges[0]
    half = int(np.ceil(5 * bandwidth / spacing))
    offsets = np.arange(-half, half + 1) * spacing
    kernel = np.exp(-0.5 * (offsets / bandwidth) ** 2) / (np.sqrt(2 * np.pi) * bandwidth * len(x))
    density = signal.fftconvolve(counts, kernel)[half: half + points]
    return 0.5 * (edges[1:] + edges[:-1]), np.maximum(density, 0.0), float(bandwidth)


def _shape(x):
    """Number of prominent modes of a KDE and whether it is U-shaped."""
    if np.ptp(x) == 0 or np.std(x) == 0:
        return 1, False
    grid, density, _ = density_estimate(x)
    padded = np.concatenate([[0.0], density, [0.0]])
    peaks, _ = signal.find_peaks(padded, prominence=0.1 * density.max())
    centre = np.median(x)
    flank = min(density[grid <= centre].max(initial=0.0), density[grid >= centre].max(initial=0.0))
    u_shaped = np.interp(centre, grid, density) < 0.75 * flank
    return max(1, len(peaks)), bool(u_shaped)


def _anderson_darling(x):
    """Anderson-Darling normality statistic and p-value (interpolated from its tables)."""
    try:
        ad = stats.anderson(x, dist="norm", method="interpolate")
        return {"statistic": float(ad.statistic), "p_value": float(ad.pvalue)}
    except TypeError:  # SciPy < 1.17 gives critical values only
        ad = stats.anderson(x, dist="norm")
        exceeded = ad.significance_level[ad.statistic > ad.critical_values]
        return {"statistic": float(ad.statistic), "p_value": float(exceeded.min() / 100) if len(exceeded) else 0.15}
