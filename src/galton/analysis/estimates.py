"""Each reported quantity of a run's summary as a value with its 95 % interval.

Shared by ``galton compare`` (one table of runs and measurements) and the predictions of a
calibration (:mod:`galton.studies.prediction`), so both read a summary the same way.
"""

import math
from dataclasses import dataclass

from ..errors import ConfigError

Z95 = 1.959963984540054  # two-sided 95 % point of the normal distribution

#: Table rows: quantity -> (label, SI unit, display unit, display scale).
QUANTITIES = {
    "vx": ("V_x", "m/s", "cm/s", 100.0),
    "vy": ("V_y", "m/s", "cm/s", 100.0),
    "residence_time": ("residence time", "s", "s", 1.0),
    "exit_std": ("exit σ", "m", "cm", 100.0),
    "radial_slope": ("radial slope", "m²", "cm²", 1e4),
    "D_msd": ("D by MSD", "m²/s", "cm²/s", 1e4),
    "D_vacf": ("D by VACF", "m²/s", "cm²/s", 1e4),
    "D_radial": ("D by radial method", "m²/s", "cm²/s", 1e4),
    "D_variance": ("D by exit variance", "m²/s", "cm²/s", 1e4),
    "D_msd_row": ("D by MSD, per row", "m²/row", "cm²/row", 1e4),
    "D_variance_row": ("D by exit variance, per row", "m²/row", "cm²/row", 1e4),
}


@dataclass(frozen=True)
class Estimate:
    """A value and its 95 % interval (SI); ``low`` and ``high`` are NaN where unknown."""

    value: float
    low: float = math.nan
    high: float = math.nan


def symmetric(value, stderr):
    if value is None:
        return None
    if stderr is None or not math.isfinite(stderr):
        return Estimate(float(value))
    return Estimate(float(value), value - Z95 * stderr, value + Z95 * stderr)


def _interval(summary, key):
    value, bounds = summary.get(key), summary.get(f"{key}_ci95")
    if value is None:
        return None
    return Estimate(float(value), *map(float, bounds)) if bounds else Estimate(float(value))


def _sigma(summary, count):
    """σ with the normal-theory interval σ (1 ± z / sqrt(2 (n - 1)))."""
    sigma = summary.get("exit_std_m")
    if sigma is None or count < 2:
        return None
    return symmetric(sigma, sigma / math.sqrt(2 * (count - 1)))


def _relative(value, reference, reference_stderr):
    """``value`` (a quantity proportional to ``reference``) with its relative error."""
    if value is None or not reference or reference_stderr is None:
        return symmetric(value, None)
    return symmetric(value, abs(value) * reference_stderr / abs(reference))


def summary_estimates(summary, model):
    """The table's quantities from one run's summary.json (SI), with 95 % intervals.

    DEM intervals are the summary's own (confidence intervals of the means, standard errors
    of the fits); σ's is the normal-theory one. A map run gives its D per row, and per second
    where it was analysed with a residence time.
    """
    if model == "dem":
        count = summary.get("exited", 0)
        found = {"vx": _interval(summary, "vx_mean_m_s"), "vy": _interval(summary, "vy_mean_m_s"),
                 "residence_time": _interval(summary, "residence_time_mean_s")}
    elif model == "map":
        count = summary.get("drops", 0)
        residence = summary.get("residence_time_s")
        found = {"residence_time": None if residence is None else Estimate(float(residence)),
                 "D_msd_row": symmetric(summary.get("D_msd_m2_row"), summary.get("D_msd_stderr_m2_row")),
                 "D_variance_row": symmetric(summary.get("D_variance_m2_row"),
                                              summary.get("D_variance_stderr_m2_row"))}
    else:
        raise ConfigError("RUN_DIR", model, "is not a DEM or map run")
    slope, slope_stderr = summary.get("radial_slope_m2"), summary.get("radial_slope_stderr_m2")
    found.update({
        "exit_std": _sigma(summary, count),
        "radial_slope": symmetric(slope, slope_stderr),
        "D_msd": symmetric(summary.get("D_msd_m2_s"), summary.get("D_msd_stderr_m2_s")) if model == "dem" else
        _relative(summary.get("D_msd_m2_s"), summary.get("D_msd_m2_row"), summary.get("D_msd_stderr_m2_row")),
        "D_vacf": symmetric(summary.get("D_vacf_m2_s"), summary.get("D_vacf_stderr_m2_s")),
        "D_radial": _relative(summary.get("D_radial_m2_s"), slope, slope_stderr),
        "D_variance": symmetric(summary.get("D_variance_m2_s"), summary.get("D_variance_stderr_m2_s")),
    })
    return {name: estimate for name, estimate in found.items() if estimate is not None}


def standard_error(estimate):
    """The standard error of an :class:`Estimate` (its 95 % half-width / 1.96; NaN if unknown)."""
    return (estimate.high - estimate.low) / (2 * Z95)
