"""Time-origin-averaged lag functions of ensembles of unequal-length series, by FFT.

Both the mean square displacement and the velocity autocorrelation are averages, over
time origins within a series and then over the series that reach a lag, of a lagged
product. Series come as a 2-D array (series, samples) padded with NaN after each series'
end (the layout of galton's ensemble files), or as a list of 1-D arrays.
"""

import numpy as np
from numba import njit
from scipy import fft


def as_padded(series):
    """Series as a float array (n_series, n_samples), NaN after each one's end, and lengths.

    Parameters
    ----------
    series : ndarray (n_series, n_samples) or sequence of 1-D arrays
        NaN marks samples after a series' end; a NaN inside a series is not allowed.

    Returns
    -------
    values : ndarray, shape (n_series, n_samples)
    lengths : ndarray of int, shape (n_series,)
    """
    if isinstance(series, np.ndarray) and series.ndim == 2:
        values = np.asarray(series, dtype=float)
    else:
        rows = [np.asarray(s, dtype=float).ravel() for s in series]
        values = np.full((len(rows), max((len(r) for r in rows), default=0)), np.nan)
        for i, r in enumerate(rows):
            values[i, : len(r)] = r
    finite = np.isfinite(values)
    if np.any(finite[:, 1:] & ~finite[:, :-1]):
        raise ValueError("a series has a gap: NaN may only pad the end of a series")
    lengths = finite.sum(axis=1)
    return values[:, : int(lengths.max(initial=0))], lengths


def _autocorrelation_sums(values, max_lag, workers=None):
    """Σ_i a_i a_{i+τ} for τ < max_lag, per row of ``values`` (zero, not NaN, past each
    series' end). Shape (rows, max_lag). ``workers``: threads of the transforms (SciPy's;
    -1 every core)."""
    n = values.shape[1]
    size = fft.next_fast_len(2 * n)
    spectrum = fft.rfft(values, n=size, axis=1, workers=workers)
    np.multiply(spectrum, spectrum.conj(), out=spectrum)
    return fft.irfft(spectrum, n=size, axis=1, workers=workers, overwrite_x=True)[:, :max_lag]


def per_series(values, lengths, kind, max_lag=None, chunk=16, workers=None, out=None):
    """Per-series time-origin average of a lagged quantity, computed in O(N log N).

    Parameters
    ----------
    values : ndarray, shape (n_series, n_samples)
        Positions (``kind="msd"``) or velocities (``kind="acf"``), NaN-padded.
    lengths : ndarray of int, shape (n_series,)
    kind : {"msd", "acf"}
        ``"msd"``: mean over origins of (a_{i+τ} - a_i)²; ``"acf"``: mean of a_i a_{i+τ}.
    max_lag : int, optional
        Number of lags, τ = 0 ... max_lag - 1 (default: the longest series).
    chunk : int
        Series transformed at once, of like lengths.
    workers : int, optional
        Threads of the transforms (-1: every core); the result does not depend on it.
    out : ndarray, shape (n_series, ≥ max_lag), optional
        Where to write the result (rows of a larger array), NaN already: only each series'
        own lags are written.

    Returns
    -------
    ndarray, shape (n_series, max_lag)
        NaN where τ ≥ the series' length (``out`` itself, when given).
    """
    if kind not in ("msd", "acf"):
        raise ValueError(f"kind must be 'msd' or 'acf', not {kind!r}")
    n_series, n_samples = values.shape
    max_lag = n_samples if max_lag is None else min(int(max_lag), n_samples)
    out = np.full((n_series, max_lag), np.nan) if out is None else out
    lengths = np.asarray(lengths, dtype=np.int64)
    # Series of like length are transformed together, each block at its own longest length:
    # a third less work than padding every series to the longest (DEM drops differ 2x).
    order = np.argsort(lengths, kind="stable")
    for start in range(0, n_series, chunk):
        rows = order[start:start + chunk]
        width = int(lengths[rows].max())
        block = np.nan_to_num(values[rows, :width], copy=False)  # a copy already: the rows are picked
        products = _autocorrelation_sums(block, min(max_lag, width), workers)
        _origin_means(block, lengths[rows], products, kind == "msd", out, rows)
    return out


@njit(cache=True)
def _origin_means(values, lengths, products, msd, out, rows):
    """Divide each series' lag sums by its number of time origins, N - τ, into row
    ``rows[s]`` of ``out`` (whose entries past the lags given stay as they are); for the MSD
    first Σ_{i<N-τ} a_i² + Σ_{i≥τ} a_i² - 2 Σ a_i a_{i+τ}, each over the series' own N (one
    pass, where NumPy took six over the whole block)."""
    cumulative = np.zeros(values.shape[1] + 1)
    for s in range(values.shape[0]):
        n = lengths[s]
        if msd:
            for i in range(values.shape[1]):
                cumulative[i + 1] = cumulative[i] + values[s, i] * values[s, i]
        for lag in range(products.shape[1]):
            origins = n - lag
            if origins <= 0:
                out[rows[s], lag] = np.nan
                continue
            total = products[s, lag]
            if msd:
                # round-off can leave tiny negatives at short lags
                total = max(cumulative[origins] + cumulative[n] - cumulative[lag] - 2.0 * total, 0.0)
            out[rows[s], lag] = total / origins


def ensemble_mean(per_series_values, from_release=False):
    """Mean over series at each lag, of the series that reach it; also their count.

    With ``from_release``, of each series' squared displacement from its first sample,
    (a(t) - a(0))², computed as it is read (the ensemble MSD from release, without an
    array of it: 125 MB for a run's 1500 histories).

    Returns
    -------
    mean : ndarray, shape (max_lag,)
    stderr : ndarray, shape (max_lag,)
        Standard error of that mean across series (NaN where fewer than 2 series).
    count : ndarray of int, shape (max_lag,)
    """
    values = np.asarray(per_series_values)  # a view of rows, as it is: no copy
    if values.dtype.kind != "f":
        values = values.astype(float)
    mean, stderr, count = np.empty(values.shape[1]), np.empty(values.shape[1]), np.zeros(values.shape[1], np.int64)
    _column_statistics(values, from_release, mean, stderr, count)
    return mean, stderr, count


@njit(cache=True, inline="always")
def _entry(values, s, j, from_release):
    if from_release:
        return (np.float64(values[s, j]) - np.float64(values[s, 0])) ** 2
    return np.float64(values[s, j])


@njit(cache=True)
def _column_statistics(values, from_release, mean, stderr, count):
    """Per column, over its finite entries: the mean and the standard error of the mean (two
    passes, row by row, so that the large array is read in memory order)."""
    total = np.zeros(values.shape[1])
    for s in range(values.shape[0]):
        for j in range(values.shape[1]):
            value = _entry(values, s, j, from_release)
            if np.isfinite(value):
                total[j] += value
                count[j] += 1
    for j in range(values.shape[1]):
        mean[j] = total[j] / count[j] if count[j] > 0 else np.nan
    squares = np.zeros(values.shape[1])
    for s in range(values.shape[0]):
        for j in range(values.shape[1]):
            value = _entry(values, s, j, from_release)
            if np.isfinite(value):
                squares[j] += (value - mean[j]) ** 2
    for j in range(values.shape[1]):
        stderr[j] = np.sqrt(squares[j] / (count[j] - 1) / count[j]) if count[j] > 1 else np.nan


def per_series_direct(values, lengths, kind, max_lag=None):
    """The O(N²) definition of :func:`per_series`, for tests."""
    n_series, n_samples = values.shape
    max_lag = n_samples if max_lag is None else min(int(max_lag), n_samples)
    out = np.full((n_series, max_lag), np.nan)
    for s in range(n_series):
        a = values[s, : lengths[s]]
        for tau in range(min(max_lag, len(a))):
            if kind == "msd":
                out[s, tau] = np.mean((a[tau:] - a[: len(a) - tau]) ** 2)
            else:
                out[s, tau] = np.mean(a[tau:] * a[: len(a) - tau])
    return out
