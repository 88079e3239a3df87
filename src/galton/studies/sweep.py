"""The c sweep (SPEC §5): map ensembles over a range of kick amplitudes."""

import numpy as np
import xarray as xr

from ..analysis.dispersion import radial_dispersion
from ..map_model import REGIMES, MapParams, diffusive_bound, run_map


def c_sweep(board, release, c_values, drops, seed=0):
    """Map ensembles over a range of kick amplitudes.

    Parameters
    ----------
    board, release : Board, Release
    c_values : array_like
        Kick amplitudes (m).
    drops, seed : int

    Returns
    -------
    xarray.Dataset
        Over ``c`` (m): ``exit_mean``, ``exit_std`` (m), ``radial_slope`` (m²), their
        standard errors ``exit_std_stderr`` (σ / sqrt(2 (n - 1))) and ``radial_slope_stderr``,
        and ``fraction_<regime>``; the attribute ``c_bound_m`` is the diffusive bound, and
        ``skipped`` says what could not be computed (NaN in the data) and why.
    """
    c_values = np.asarray(c_values, dtype=float)
    rows = {name: [] for name in ("exit_mean", "exit_std", "exit_std_stderr", "radial_slope", "radial_slope_stderr",
                                  *(f"fraction_{r}" for r in REGIMES))}
    skipped = set()
    for c in c_values:
        ds = run_map(board, release, MapParams(c=float(c), drops=drops, seed=seed))
        displacement = (ds.exit_x - ds.release_x).values
        rows["exit_mean"].append(displacement.mean())
        sigma = displacement.std(ddof=1) if drops > 1 else np.nan
        rows["exit_std"].append(sigma)
        rows["exit_std_stderr"].append(sigma / np.sqrt(2 * (drops - 1)) if drops > 1 else np.nan)
        try:
            radial = radial_dispersion(displacement)
            rows["radial_slope"].append(radial.slope)
            rows["radial_slope_stderr"].append(radial.slope_stderr)
        except ValueError as exc:  # too few drops, or no spread at this c: NaN, and said why
            rows["radial_slope"].append(np.nan)
            rows["radial_slope_stderr"].append(np.nan)
            skipped.add(f"radial slope: {exc}")
        for code, name in enumerate(REGIMES):
            rows[f"fraction_{name}"].append(np.mean(ds.regime.values == code))
    units = {"exit_mean": "m", "exit_std": "m", "exit_std_stderr": "m", "radial_slope": "m2", "radial_slope_stderr": "m2"}
    return xr.Dataset({k: ("c", np.array(v), {"units": units.get(k, "1")}) for k, v in rows.items()},
                      coords={"c": ("c", c_values, {"units": "m"})},
                      attrs={"c_bound_m": diffusive_bound(board.contact_distance, board.pin_pitch),
                             "drops": drops, "seed": seed, "rows": board.rows, "skipped": "; ".join(sorted(skipped))})
