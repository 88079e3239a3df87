"""The convergence study (SPEC §5): how the answers settle as drops are added, and whether
a drop's own history tells what the ensemble does (ergodicity). Reads a finished run;
simulates nothing."""

import numpy as np
import xarray as xr
from scipy import stats

from ..analysis import analyze, ergodicity
from ..analysis.diffusion import msd_from_lags
from ..analysis.streaming import HistoryLags

#: Bootstrap resamples of σ and of the mean residence time at each subset size.
BOOTSTRAP = 1000

#: Quantity -> (summary key, key of its standard error or 95 % interval, unit).
ROUTES = {
    "exit_std": ("exit_std_m", None, "m"),
    "residence_time": ("residence_time_mean_s", "residence_time_mean_s_ci95", "s"),
    "D_msd": ("D_msd_m2_s", "D_msd_stderr_m2_s", "m2/s"),
    "D_vacf": ("D_vacf_m2_s", "D_vacf_stderr_m2_s", "m2/s"),
    "D_radial": ("D_radial_m2_s", "radial_slope_stderr_m2", "m2/s"),
    "D_variance": ("D_variance_m2_s", "D_variance_stderr_m2_s", "m2/s"),
    "D_msd_row": ("D_msd_m2_row", "D_msd_stderr_m2_row", "m2/row"),
    "D_variance_row": ("D_variance_m2_row", "D_variance_stderr_m2_row", "m2/row"),
}


def subset_sizes(total, smallest=10):
    """Nested subset sizes 10, 20, 50, 100, 200, 500, ... below ``total``, then ``total``."""
    sizes, decade = [], smallest
    while decade < total:
        sizes += [n for n in (decade, 2 * decade, 5 * decade) if n < total]
        decade *= 10
    return sizes + [total]


def bootstrap_band(values, statistic, sizes, seed=0, resamples=BOOTSTRAP):
    """95 % percentile bootstrap interval of ``statistic`` over the first n ``values`` for
    each n in ``sizes``: (low, high) arrays. ``statistic(array, axis)`` must reduce along
    ``axis``."""
    rng = np.random.default_rng(seed)
    low, high = [], []
    for n in sizes:
        result = stats.bootstrap((np.asarray(values[:n]),), statistic, n_resamples=resamples, method="percentile",
                                 random_state=rng, vectorized=True)
        low.append(result.confidence_interval.low)
        high.append(result.confidence_interval.high)
    return np.array(low), np.array(high)


def _sigma(x, axis=-1):
    return np.std(x, ddof=1, axis=axis)


def history_lags(ds):
    """The lag functions of a DEM run's histories (:class:`HistoryLags`), read once for
    every subset and the ergodicity test; None for a map run or one without histories."""
    if ds.attrs["model"] != "dem" or "x" not in ds:
        return None
    lags = HistoryLags()
    lags.complete(ds)
    return lags


def convergence(ds, seed=0, lags=None):
    """Every quantity the run supports on its first n drops, for nested n.

    Parameters
    ----------
    ds : xarray.Dataset
        A finished DEM or map ensemble.
    seed : int
        Seed of the bootstraps.
    lags : HistoryLags, optional
        From :func:`history_lags` (default: read here); each subset takes its drops' rows.

    Returns
    -------
    xarray.Dataset
        Over ``drops`` (subset size): each quantity of :data:`ROUTES` the run supports, with
        ``_low`` and ``_high`` (95 %: bootstrap for σ and the residence time; for the D
        routes, the analyses' own bootstrap or fit errors, ± 1.96 standard errors).
    """
    model = ds.attrs["model"]
    total = ds.sizes["drop_id"]
    if model == "dem":  # analyses use exited drops: subsets are of those
        order = np.flatnonzero(ds.exited.values.astype(bool))
    else:
        order = np.arange(total)
    if len(order) < 10:
        raise ValueError(f"a convergence study needs at least 10 exited drops ({len(order)})")
    sizes = subset_sizes(len(order))
    lags = history_lags(ds) if lags is None else lags
    table = {}
    for n in sizes:
        summary, _ = analyze(ds.isel(drop_id=order[:n]), lags=None if lags is None else lags.subset(order[:n]))
        for name, (key, error_key, _) in ROUTES.items():
            value = summary.get(key)
            if value is None:
                continue
            low = high = np.nan
            if error_key and error_key.endswith("_ci95") and summary.get(error_key):
                low, high = summary[error_key]
            elif error_key and summary.get(error_key) is not None:
                error = summary[error_key]
                if name == "D_radial":  # the slope's relative error
                    error = value * error / summary["radial_slope_m2"]
                low, high = value - 1.959963984540054 * error, value + 1.959963984540054 * error
            table.setdefault(name, {})[n] = (value, low, high)
    displacement = (ds.exit_x - ds.release_x).values[order]
    table["exit_std"] = {n: (table["exit_std"][n][0], lo, hi) for n, lo, hi in
                         zip(sizes, *bootstrap_band(displacement, _sigma, sizes, seed))}
    if model == "dem":
        residence = ds.residence_time.values[order]
        table["residence_time"] = {n: (table["residence_time"][n][0], lo, hi) for n, lo, hi in
                                   zip(sizes, *bootstrap_band(residence, np.mean, sizes, seed))}
    data = {}
    for name, by_size in table.items():
        unit = ROUTES[name][2]
        for part, index in (("", 0), ("_low", 1), ("_high", 2)):
            data[name + part] = ("drops", np.array([by_size.get(n, (np.nan,) * 3)[index] for n in sizes], dtype=float),
                                 {"units": unit})
    return xr.Dataset(data, coords={"drops": ("drops", np.array(sizes))},
                      attrs={"model": model, "seed": seed, "total_drops": total})


def ergodicity_of_run(ds, seed=0, lags=None):
    """The ergodicity test (:func:`galton.analysis.ergodicity`) on a DEM run's exited drops'
    x histories (their time-averaged MSDs from ``lags``, :func:`history_lags`, when given);
    None for a run without histories."""
    if ds.attrs["model"] != "dem" or "x" not in ds:
        return None
    dt = float(ds.attrs["sample_interval_s"])
    if lags is None:
        return ergodicity(ds.x.values[ds.exited.values.astype(bool)], dt, seed=seed)
    _, lengths, msd, _ = lags.gathered()
    return ergodicity(lags.positions(), dt, seed=seed, time_averaged=msd_from_lags(msd, lengths, dt, seed=seed))
