"""The c sweep (SPEC §5): map ensembles over a range of kick amplitudes."""

import numpy as np
import xarray as xr

from ..analysis.dispersion import radial_dispersion
from ..map.model import REGIMES, MapParams, diffusive_bound
from ..map.runner import run_map


def c_sweep(board, release, c_values, drops, seed=0, client=None, device="cpu"):
    """Map ensembles over a range of kick amplitudes.

    Parameters
    ----------
    board, release : Board, Release
    c_values : array_like
        Kick amplitudes (m).
    drops, seed : int
    client : distributed.Client, optional
        Run the c values as tasks on this Dask cluster (see :mod:`galton.cluster`).
    device : str
        "cpu" or "gpu" (:mod:`galton.map.gpu`).

    Returns
    -------
    xarray.Dataset
        Over ``c`` (m): ``exit_mean``, ``exit_std`` (m), ``radial_slope`` (m²), their
        standard errors ``exit_std_stderr`` (σ / sqrt(2 (n - 1))) and ``radial_slope_stderr``,
        and ``fraction_<regime>``; the attribute ``c_bound_m`` is the diffusive bound, and
        ``skipped`` says what could not be computed (NaN in the data) and why.
    """
    from ..cluster import run_points

    c_values = np.asarray(c_values, dtype=float)
    points = [None] * len(c_values)
    arguments = [(board, release, float(c), drops, seed, device) for c in c_values]
    for index, point in run_points(sweep_point, arguments, client, "c-sweep"):
        points[index] = point
    skipped = {point.pop("skipped") for point in points} - {""}
    units = {"exit_mean": "m", "exit_std": "m", "exit_std_stderr": "m", "radial_slope": "m2", "radial_slope_stderr": "m2"}
    return xr.Dataset({k: ("c", np.array([point[k] for point in points]), {"units": units.get(k, "1")})
                       for k in points[0]},
                      coords={"c": ("c", c_values, {"units": "m"})},
                      attrs={"c_bound_m": diffusive_bound(board.contact_distance, board.pin_pitch),
                             "drops": drops, "seed": seed, "rows": board.rows, "skipped": "; ".join(sorted(skipped))})


def sweep_point(board, release, c, drops, seed, device="cpu"):
    """One c of the sweep: the exit spread, the radial slope and the regime fractions of a
    map ensemble (dict; ``skipped`` says what could not be computed, or is empty)."""
    ds = run_map(board, release, MapParams(c=c, drops=drops, seed=seed), device=device)
    displacement = (ds.exit_x - ds.release_x).values
    sigma = displacement.std(ddof=1) if drops > 1 else np.nan
    point = {"exit_mean": displacement.mean(), "exit_std": sigma,
             "exit_std_stderr": sigma / np.sqrt(2 * (drops - 1)) if drops > 1 else np.nan, "skipped": ""}
    try:
        radial = radial_dispersion(displacement)
        point["radial_slope"], point["radial_slope_stderr"] = radial.slope, radial.slope_stderr
    except ValueError as exc:  # too few drops, or no spread at this c: NaN, and said why
        point["radial_slope"] = point["radial_slope_stderr"] = np.nan
        point["skipped"] = f"radial slope: {exc}"
    for code, name in enumerate(REGIMES):
        point[f"fraction_{name}"] = np.mean(ds.regime.values == code)
    return point
