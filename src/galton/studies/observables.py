"""What a DEM study measures of one ensemble: the quantities a real board's experiment reports.

Shared by the sensitivity study and the DEM calibration, so that both see the same numbers
the ``galton run`` summary does (computed by :func:`galton.analysis.analyze`).
"""

import numpy as np

from ..analysis import analyze
from ..dem.runner import run_dem
from ..state import STATE

#: Observable key (as in summary.json) -> (label for tables and figures, unit, key of its
#: 95 % interval or standard error in the summary, "ci95" or "stderr").
OBSERVABLES = {
    "residence_time_mean_s": ("residence time", "s", "residence_time_mean_s_ci95", "ci95"),
    "vy_mean_m_s": ("V_y", "m/s", "vy_mean_m_s_ci95", "ci95"),
    "exit_std_m": ("exit σ", "m", None, None),
    "D_variance_m2_s": ("D (exit variance)", "m²/s", "D_variance_stderr_m2_s", "stderr"),
    "radial_slope_m2": ("radial slope", "m²", "radial_slope_stderr_m2", "stderr"),
}


def dem_observables(config, drops, seed, client=None):
    """Run a DEM ensemble (no histories) and measure every :data:`OBSERVABLES` entry.

    Parameters
    ----------
    config : Config
    drops, seed : int
        Ensemble size and seed; one seed for every point of a study (common random numbers),
        so that differences between points come from the parameters, not the release noise.
    client : distributed.Client, optional
        Run the ensemble's batches on this Dask cluster.

    Returns
    -------
    (dict, dict)
        Values (SI, keys of :data:`OBSERVABLES`; NaN where fewer than 8 drops exited) and
        their standard errors (same keys). The error of σ is σ / sqrt(2 (n - 1)).
    """
    ds = run_dem(config, drops=drops, seed=seed, histories=False, client=client)
    summary, _ = analyze(ds.drop_vars(list(STATE)))
    values, errors = {}, {}
    n = summary.get("exited", 0)
    for key, (_, _, error_key, kind) in OBSERVABLES.items():
        value = summary.get(key)
        values[key] = float(value) if value is not None and n >= 8 else float("nan")
        if key == "exit_std_m":
            errors[key] = values[key] / np.sqrt(2 * (n - 1)) if n >= 2 else float("nan")
        elif kind == "ci95":
            low, high = summary.get(error_key, (np.nan, np.nan))
            errors[key] = (high - low) / (2 * 1.96)
        else:
            errors[key] = float(summary.get(error_key, np.nan))
    return values, errors
