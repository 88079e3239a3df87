"""Time-origin-averaged lag functions of ensembles of unequal-length series, by FFT.

Both the mean square displacement and the velocity autocorrelation are averages, over
time origins within a series and then over the series that reach a lag, of a lagged
product. Series come as a 2-D array (series, samples) padded with NaN after each series'
end (the layout of galton's ensemble files), or as a list of 1-D arrays.
"""

import numpy as np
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


def _autocorrelation_sums(values, max_lag):
    """Σ_i a_i a_{i+τ} for τ < max_lag, per row, with NaN taken as 0. Shape (rows, max_lag)."""
    n = values.shape[1]
    size = fft.next_fast_len(2 * n)
    spectrum = fft.rfft(np.nan_to_num(values), n=size, axis=1)
    return fft.irfft(spectrum * spectrum.conj(), n=size, axis=1)[:, :max_lag]


def per_series(values, lengths, kind, max_lag=None, chunk=256):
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
        Series transformed at once (bounds memory).

    Returns
    -------
    ndarray, shape (n_series, max_lag)
        NaN where τ ≥ the series' length.
    """
    n_series, n_samples = values.shape
    max_lag = n_samples if max_lag is None else min(int(max_lag), n_samples)
    out = np.full((n_series, max_lag), np.nan)
    lag = np.arange(max_lag)
    for start in range(0, n_series, chunk):
        block = values[start:start + chunk]
        n = lengths[start:start + chunk, None]
        origins = n - lag[None, :]
        products = _autocorrelation_sums(block, max_lag)
        if kind == "msd":
            squares = np.nan_to_num(block) ** 2
            cumulative = np.concatenate([np.zeros((len(block), 1)), np.cumsum(squares, axis=1)], axis=1)
            # Σ_{i<N-τ} a_i² + Σ_{i≥τ} a_i² - 2 Σ a_i a_{i+τ}, each over the series' own N.
            head = np.take_along_axis(cumulative, np.clip(origins, 0, None), axis=1)
            tail = np.take_along_axis(cumulative, np.clip(n, 0, None), axis=1) - cumulative[:, lag]
            sums = head + tail - 2.0 * products
            sums = np.maximum(sums, 0.0)  # round-off can leave tiny negatives at short lags
        elif kind == "acf":
            sums = products
        else:
            raise ValueError(f"kind must be 'msd' or 'acf', not {kind!r}")
        with np.errstate(invalid="ignore", divide="ignore"):
            out[start:start + chunk] = np.where(origins > 0, sums / origins, np.nan)
    return out


def ensemble_mean(per_series_values):
    """Mean over series at each lag, of the series that reach it; also their count.

    Returns
    -------
    mean : ndarray, shape (max_lag,)
    stderr : ndarray, shape (max_lag,)
        Standard error of that mean across series (NaN where fewer than 2 series).
    count : ndarray of int, shape (max_lag,)
    """
    finite = np.isfinite(per_series_values)
    count = finite.sum(axis=0)
    values = np.where(finite, per_series_values, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = values.sum(axis=0) / count
        squares = (np.where(finite, per_series_values - mean, 0.0) ** 2).sum(axis=0)
        stderr = np.sqrt(squares / (count - 1) / count)
    mean = np.where(count > 0, mean, np.nan)
    stderr = np.where(count > 1, stderr, np.nan)
    return mean, stderr, count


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
