"""Diffusion coefficient from time histories: mean square displacement and Green-Kubo.

Input units are metres, metres per second and seconds (or rows, for map ensembles, with
``dt = 1``); outputs are m²/s (or m²/row). The one-dimensional forms are used:
``MSD(τ) → 2 D τ`` and ``D = ∫ VACF dτ``. ``convention="reference"`` reproduces the
reference study's three-dimensional factors applied to x alone (``MSD/6τ`` and ``⅓ ∫ VACF``).
"""

from dataclasses import dataclass

import numpy as np
from scipy import integrate, stats

from .correlation import as_padded, ensemble_mean, per_series

#: Factor k in D = slope / k for the MSD and in D = (1/m) ∫ VACF for each convention.
CONVENTIONS = {"standard": (2.0, 1.0), "reference": (6.0, 3.0)}
BOOTSTRAP_SAMPLES = 200


def _factors(convention):
    if convention not in CONVENTIONS:
        raise ValueError(f"convention must be one of {', '.join(CONVENTIONS)}, not {convention!r}")
    return CONVENTIONS[convention]


@dataclass(frozen=True)
class MsdResult:
    """Mean square displacement and the diffusion coefficient fitted to it.

    Attributes
    ----------
    lag : ndarray, shape (n_lags,)
        Lag τ (s, or rows).
    msd : ndarray, shape (n_lags,)
        Ensemble mean of the time-origin-averaged MSD (m²).
    stderr : ndarray, shape (n_lags,)
        Its standard error across trajectories (m²).
    count : ndarray, shape (n_lags,)
        Trajectories reaching each lag.
    fit_window : tuple of float
        (τ_start, τ_end) of the linear fit (s).
    slope, intercept : float
        Fit MSD ≈ slope τ + intercept (m²/s, m²).
    diffusion : float
        D = slope / 2 (m²/s), or slope / 6 under the reference convention.
    diffusion_stderr : float
        Standard error of D from a bootstrap over trajectories (m²/s).
    fit_stderr : float
        The regression's own standard error of D (m²/s); smaller, as MSD points correlate.
    """

    lag: np.ndarray
    msd: np.ndarray
    stderr: np.ndarray
    count: np.ndarray
    fit_window: tuple
    slope: float
    intercept: float
    diffusion: float
    diffusion_stderr: float
    fit_stderr: float


@dataclass(frozen=True)
class VacfResult:
    """Velocity autocorrelation, its running Green-Kubo integral and the cutoff.

    Attributes
    ----------
    lag : ndarray, shape (n_lags,)
        Lag τ (s).
    vacf : ndarray, shape (n_lags,)
        ⟨v(t) v(t+τ)⟩ (m²/s²).
    stderr : ndarray, shape (n_lags,)
        Its standard error across trajectories (m²/s²).
    running_integral : ndarray, shape (n_lags,)
        ∫₀^τ VACF (m²/s), trapezoidal.
    cutoff : float
        Upper limit of the integral (s).
    diffusion : float
        D = ∫₀^cutoff VACF dτ (m²/s), or a third of it under the reference convention.
    diffusion_stderr : float
        Bootstrap standard error of D over trajectories (m²/s).
    correlation_time : float
        ∫₀^cutoff VACF / VACF(0) dτ (s).
    correlation_time_stderr : float
        Bootstrap standard error of the correlation time (s).
    """

    lag: np.ndarray
    vacf: np.ndarray
    stderr: np.ndarray
    running_integral: np.ndarray
    cutoff: float
    diffusion: float
    diffusion_stderr: float
    correlation_time: float
    correlation_time_stderr: float


def _bootstrap_rows(n, seed=0, samples=BOOTSTRAP_SAMPLES):
    rng = np.random.default_rng(seed)
    return rng.integers(0, n, size=(samples, n))


def _bootstrap_means(per_trajectory, seed):
    """NaN-ignoring means over trajectories (rows) of each bootstrap resample, shape
    (resamples, columns): ``np.nanmean(per_trajectory[rows], axis=0)`` for each row set of
    :func:`_bootstrap_rows`, as two matrix products with each resample's draw counts (a
    trajectory drawn k times weighs k), instead of a copy of the data per resample."""
    n = len(per_trajectory)
    rows = _bootstrap_rows(n, seed)
    counts = np.zeros((len(rows), n))
    np.add.at(counts, (np.arange(len(rows))[:, None], rows), 1.0)
    finite = np.isfinite(per_trajectory)
    totals = counts @ np.where(finite, per_trajectory, 0.0)
    alive = counts @ finite.astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(alive > 0, totals / alive, np.nan)


def _bootstrap_slopes(per_trajectory, lag, seed):
    """Slopes of the trajectory-averaged curve against ``lag`` over bootstrap resamples of
    the trajectories (rows of ``per_trajectory``; NaN where a trajectory has ended)."""
    slopes = []
    for sample in _bootstrap_means(per_trajectory, seed):
        ok = np.isfinite(sample)
        if ok.sum() >= 2:
            slopes.append(np.polyfit(lag[ok], sample[ok], 1)[0])
    return slopes


def msd_diffusion(positions, dt=1.0, fit_window=None, convention="standard", max_lag=None, seed=0):
    """Mean square displacement of x and D from its long-lag slope.

    The MSD is averaged over time origins within each trajectory, then over the
    trajectories that reach each lag, and computed by FFT in O(N log N).

    Parameters
    ----------
    positions : ndarray (n_traj, n_samples) or sequence of 1-D arrays
        x of each trajectory at a fixed interval (m); NaN pads ended trajectories.
    dt : float
        Sampling interval (s; 1 for rows).
    fit_window : (float, float), optional
        Lag range of the linear fit (s). Default: 20 % to 50 % of the median trajectory
        duration, the long-lag end where every lag still averages many origins.
    convention : {"standard", "reference"}
    max_lag : int, optional
        Number of lags computed.
    seed : int
        Seed of the bootstrap.

    Returns
    -------
    MsdResult

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> walks = np.cumsum(rng.normal(0, np.sqrt(2 * 0.5), (200, 400)), axis=1)
    >>> r = msd_diffusion(walks)
    >>> bool(abs(r.diffusion - 0.5) < 4 * r.diffusion_stderr)
    True
    """
    values, lengths = as_padded(positions)
    return msd_from_lags(per_series(values, lengths, "msd", max_lag), lengths, dt, fit_window, convention, seed)


def msd_from_lags(per, lengths, dt=1.0, fit_window=None, convention="standard", seed=0):
    """:func:`msd_diffusion` from the per-trajectory time-origin-averaged MSDs.

    Parameters
    ----------
    per : ndarray, shape (n_traj, n_lags)
        Each trajectory's MSD at lags 0, dt, ... (m²; NaN beyond its length), as
        :func:`galton.analysis.correlation.per_series` or
        :class:`galton.analysis.streaming.HistoryLags` give them.
    lengths : ndarray of int, shape (n_traj,)
        Samples in each trajectory.
    dt, fit_window, convention, seed
        As for :func:`msd_diffusion`.

    Returns
    -------
    MsdResult
    """
    msd_factor, _ = _factors(convention)
    mean, stderr, count = ensemble_mean(per)
    lag = np.arange(per.shape[1]) * dt
    if fit_window is None:
        duration = np.median(lengths - 1) * dt
        fit_window = (0.2 * duration, 0.5 * duration)
    fit_window = (float(fit_window[0]), float(fit_window[1]))
    in_window = (lag >= fit_window[0]) & (lag <= fit_window[1]) & (count > 0)
    if in_window.sum() < 2:
        raise ValueError(f"the MSD fit window {fit_window} holds fewer than two lags")
    fit = stats.linregress(lag[in_window], mean[in_window])
    slopes = _bootstrap_slopes(per[:, in_window], lag[in_window], seed)
    return MsdResult(lag, mean, stderr, count, fit_window, float(fit.slope), float(fit.intercept),
                     float(fit.slope / msd_factor), float(np.std(slopes, ddof=1) / msd_factor),
                     float(fit.stderr / msd_factor))


@dataclass(frozen=True)
class ErgodicityResult:
    """The time-averaged MSD of single trajectories against the ensemble MSD from release.

    Attributes
    ----------
    time_averaged : MsdResult
        MSD over every time origin of each trajectory, then averaged over trajectories.
    lag : ndarray (s)
    ensemble : ndarray (m²)
        MSD from the release only, <(x(τ) - x(0))²> over the trajectories alive at τ.
    ensemble_stderr : ndarray (m²)
    ensemble_diffusion, ensemble_diffusion_stderr : float
        D from the ensemble MSD's slope over the same fit window (m²/s), and its bootstrap
        standard error.
    ratio, ratio_stderr : float
        D (time-averaged) / D (ensemble): 1 for an ergodic process.
    """

    time_averaged: MsdResult
    lag: np.ndarray
    ensemble: np.ndarray
    ensemble_stderr: np.ndarray
    ensemble_diffusion: float
    ensemble_diffusion_stderr: float
    ratio: float
    ratio_stderr: float


def ergodicity(positions, dt=1.0, fit_window=None, convention="standard", seed=0, time_averaged=None):
    """The ergodicity test: D from time-origin-averaged MSDs against D from the ensemble MSD
    from release, fitted over the same lag window.

    Parameters
    ----------
    positions : ndarray (n_traj, n_samples)
        x of each trajectory at a fixed interval (m); NaN pads ended trajectories.
    dt, fit_window, convention, seed
        As for :func:`msd_diffusion`.
    time_averaged : MsdResult, optional
        :func:`msd_diffusion` of ``positions`` with these options, when already computed.

    Returns
    -------
    ErgodicityResult

    Examples
    --------
    >>> rng = np.random.default_rng(2)
    >>> walks = np.cumsum(rng.normal(0, 1.0, (300, 300)), axis=1)
    >>> r = ergodicity(walks)
    >>> bool(abs(r.ratio - 1) < 3 * r.ratio_stderr)
    True
    """
    if time_averaged is None:
        time_averaged = msd_diffusion(positions, dt, fit_window, convention, seed=seed)
    if not (isinstance(positions, np.ndarray) and positions.ndim == 2):
        positions = as_padded(positions)[0]
    values = positions[:, : len(time_averaged.lag)]  # float32 histories stay so: read as float64
    ensemble, ensemble_stderr, alive = ensemble_mean(values, from_release=True)
    ensemble[alive < 2] = np.nan  # lags that one trajectory alone reaches have no spread to report
    lag = time_averaged.lag[: values.shape[1]]
    window = (lag >= time_averaged.fit_window[0]) & (lag <= time_averaged.fit_window[1]) & (alive > 1)
    if window.sum() < 2:
        raise ValueError("the ensemble MSD has fewer than two lags in the fit window")
    msd_factor, _ = _factors(convention)
    slope = np.polyfit(lag[window], ensemble[window], 1)[0]
    columns = np.flatnonzero(window)
    squared = (values[:, columns].astype(float) - values[:, :1]) ** 2
    slopes = _bootstrap_slopes(squared, lag[window], seed)
    d_ensemble = slope / msd_factor
    d_ensemble_stderr = float(np.std(slopes, ddof=1) / msd_factor)
    ratio = time_averaged.diffusion / d_ensemble
    ratio_stderr = abs(ratio) * np.hypot(time_averaged.diffusion_stderr / time_averaged.diffusion,
                                         d_ensemble_stderr / d_ensemble)
    return ErgodicityResult(time_averaged, lag, ensemble, ensemble_stderr, float(d_ensemble), d_ensemble_stderr,
                            float(ratio), float(ratio_stderr))


def vacf_diffusion(velocities, dt, cutoff=None, convention="standard", max_lag=None, seed=0):
    """Velocity autocorrelation, D by the Green-Kubo integral and the correlation time.

    Parameters
    ----------
    velocities : ndarray (n_traj, n_samples) or sequence of 1-D arrays
        v_x of each trajectory at a fixed interval (m/s); NaN pads ended trajectories.
    dt : float
        Sampling interval (s).
    cutoff : float, optional
        Upper limit of the integrals (s). Default: where the running integral levels off,
        the first lag τ from which the VACF stays within two standard errors of zero for
        at least 90 % of the lags up to 2τ. Unlike the first zero crossing this keeps the
        negative lobe of back-scattering from the pins, which lowers D.
    convention : {"standard", "reference"}
    max_lag : int, optional
    seed : int

    Returns
    -------
    VacfResult

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> v = rng.normal(0, 1.0, (100, 1000))  # white noise: VACF = δ(τ), D = dt/2 by the trapezoid
    >>> r = vacf_diffusion(v, dt=0.01)
    >>> bool(abs(r.diffusion - 0.005) < 4 * r.diffusion_stderr)
    True
    """
    values, lengths = as_padded(velocities)
    return vacf_from_lags(per_series(values, lengths, "acf", max_lag), dt, cutoff, convention, seed)


def vacf_from_lags(per, dt, cutoff=None, convention="standard", seed=0):
    """:func:`vacf_diffusion` from the per-trajectory time-origin-averaged VACFs.

    Parameters
    ----------
    per : ndarray, shape (n_traj, n_lags)
        Each trajectory's VACF at lags 0, dt, ... (m²/s²; NaN beyond its length).
    dt, cutoff, convention, seed
        As for :func:`vacf_diffusion`.

    Returns
    -------
    VacfResult
    """
    _, vacf_factor = _factors(convention)
    mean, stderr, _ = ensemble_mean(per)
    lag = np.arange(per.shape[1]) * dt
    finite = np.isfinite(mean)
    running = np.full(mean.shape, np.nan)
    running[finite] = integrate.cumulative_trapezoid(mean[finite], lag[finite], initial=0.0)
    if cutoff is None:
        cutoff_index = _plateau_index(mean, stderr)
    else:
        cutoff_index = int(np.clip(np.searchsorted(lag, float(cutoff), side="right") - 1, 1, len(lag) - 1))
    if cutoff_index < 1:
        raise ValueError("the VACF cutoff leaves nothing to integrate")
    span = slice(0, cutoff_index + 1)

    def integrals(curve):
        area = integrate.trapezoid(curve[span], lag[span])
        return area / vacf_factor, area / curve[0]

    diffusion, correlation_time = integrals(mean)
    boot = [integrals(sample) for sample in _bootstrap_means(per[:, span], seed) if np.all(np.isfinite(sample))]
    boot = np.array(boot).reshape(-1, 2)
    return VacfResult(lag, mean, stderr, running, float(lag[cutoff_index]), float(diffusion),
                      float(np.std(boot[:, 0], ddof=1)), float(correlation_time), float(np.std(boot[:, 1], ddof=1)))


def _plateau_index(curve, stderr, share=0.9):
    """First index i ≥ 1 from which ``curve`` is within 2 stderr of 0 for ``share`` of [i, 2i]."""
    quiet = np.isfinite(curve) & (np.abs(curve) <= 2.0 * np.nan_to_num(stderr, nan=np.inf))
    quiet[0] = False
    total = np.concatenate([[0], np.cumsum(quiet)])
    n = len(curve)
    for i in range(1, n // 2):
        if quiet[i] and total[2 * i + 1] - total[i] >= share * (i + 1):
            return i
    noisy_from = np.flatnonzero(quiet)
    return int(noisy_from[0]) if len(noisy_from) else n - 1
