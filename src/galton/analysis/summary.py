"""All analyses of one ensemble dataset, as a flat summary dict and the curves behind it.

The dataset is what :func:`galton.run_map` or :func:`galton.run_dem` returns (or
:func:`galton.io.load_ensemble` reads): per-drop ``release_x`` and ``exit_x`` and, for the
DEM, ``residence_time``, ``exited`` and histories ``x`` and ``vx`` over ``sample``. Board
facts come from the dataset's attributes (``height_m``, ``in_plane_gravity_m_s2``, ...).
"""

import numpy as np

from ..errors import ConfigError
from ..resources import check_bin_width
from ..map.model import REGIMES, diffusive_bound
from .diffusion import msd_diffusion, msd_from_lags, vacf_from_lags
from .streaming import HistoryLags
from .dispersion import dispersion_per_height, radial_dispersion, variance_diffusion
from .distribution import exit_distribution
from .velocities import drop_velocities, free_fall_bounds, mean_with_interval


def analyze(ds, fit_window=None, vacf_cutoff=None, convention="standard", residence_time=None, bin_width=None,
            lags=None):
    """Run every analysis that the ensemble's data supports.

    Parameters
    ----------
    ds : xarray.Dataset
        A DEM or map ensemble.
    fit_window : (float, float), optional
        MSD fit window (s for DEM; rows for the map).
    vacf_cutoff : float, optional
        Green-Kubo cutoff (s); DEM only.
    convention : {"standard", "reference"}
        ``"reference"`` applies the reference study's 3-D factors (SPEC §4 note).
    residence_time : float, optional
        Map only: a residence time (s) to turn per-row quantities into per-second ones.
    bin_width : float, optional
        Exit histogram bin width (m); default one pin pitch, bins centred on the last row's pins.
    lags : HistoryLags, optional
        DEM only: the histories' lag functions gathered while the run was in memory; the
        batches it lacks are read from ``ds`` (default: all of them).

    Returns
    -------
    summary : dict
        JSON-ready numbers, SI, unit-suffixed keys.
    curves : dict
        The result objects (``distribution``, ``radial``, ``msd``, ``vacf``) for figures.
    """
    model = ds.attrs.get("model")
    if model == "dem":
        return _analyze_dem(ds, fit_window, vacf_cutoff, convention, bin_width, lags)
    if model == "map":
        return _analyze_map(ds, fit_window, convention, residence_time, bin_width)
    raise ValueError(f"not a galton ensemble (attribute model = {model!r})")


def _distribution_summary(displacement, bin_width, ds):
    # Exits cluster around the last row's pins: by default one bin per pin, centred on it,
    # like the slots under a real Galton board.
    pitch = float(ds.attrs["pin_pitch_m"])
    check_bin_width(bin_width, np.ptp(displacement), "the exits' range")
    last_row_shift = ((int(ds.attrs["rows"]) - 1) % 2) * float(ds.attrs["row_offset"]) * pitch
    dist = exit_distribution(displacement, pitch if bin_width is None else bin_width, last_row_shift - 0.5 * pitch)
    return dist, {
        "exit_mean_m": dist.mean, "exit_std_m": dist.std, "exit_skewness": dist.skewness,
        "exit_excess_kurtosis": dist.excess_kurtosis, "normality": dist.normality,
        "exit_modes": dist.peaks, "exit_multimodal": dist.multimodal, "exit_u_shaped": dist.u_shaped,
    }


def _attempt(skipped, name, compute, *args, option=None):
    """``compute(*args)``, or None with the reason kept in ``skipped[name]`` when the data
    cannot support it (too few drops, no spread, too short histories). Where the user chose
    the option that made it impossible (``option`` = (key, value)), that is bad input."""
    try:
        return compute(*args)
    except ConfigError:
        raise
    except ValueError as exc:
        if option is not None and option[1] is not None:
            raise ConfigError(option[0], option[1], str(exc)) from None
        skipped[name] = str(exc)
        return None


def _exit_spread(summary, skipped, curves, displacement, height, bin_width, ds):
    """Dispersion per unit height and the exit distribution, where the data allow them."""
    if len(displacement) > 1 and height > 0:
        summary["dispersion_per_height_m"] = dispersion_per_height(displacement, height)
    elif len(displacement) > 1:
        skipped["dispersion_per_height"] = "a one-row board has no height"
    found = _attempt(skipped, "distribution", _distribution_summary, displacement, bin_width, ds)
    if found is not None:
        curves["distribution"], numbers = found
        summary.update(numbers)


def _analyze_map(ds, fit_window, convention, residence_time, bin_width):
    displacement = (ds.exit_x - ds.release_x).values
    rows = int(ds.attrs["rows"])
    height = float(ds.attrs["height_m"])
    regime = ds.regime.values
    skipped = {}
    summary = {
        "drops": int(ds.sizes["drop_id"]), "rows": rows, "c_m": float(ds.attrs["c_m"]),
        "exit_mean_m": float(displacement.mean()),
        "exit_std_m": float(displacement.std(ddof=1)) if len(displacement) > 1 else float("nan"),
        "regime_fraction": {name: float(np.mean(regime == code)) for code, name in enumerate(REGIMES)},
        "c_bound_m": diffusive_bound(float(ds.attrs["contact_distance_m"]), float(ds.attrs["pin_pitch_m"])),
    }
    curves = {}
    if len(displacement) > 1:
        summary["D_variance_m2_row"], summary["D_variance_stderr_m2_row"] = variance_diffusion(displacement, rows)
    _exit_spread(summary, skipped, curves, displacement, height, bin_width, ds)
    radial = _attempt(skipped, "radial", radial_dispersion, displacement, residence_time)
    if radial is not None:
        summary.update({"radial_slope_m2": radial.slope, "radial_slope_stderr_m2": radial.slope_stderr})
        curves["radial"] = radial
    if "trajectory" in ds:
        path = np.column_stack([ds.release_x.values, ds.trajectory.values])
        msd = _attempt(skipped, "msd", msd_diffusion, path, 1.0, fit_window, convention,
                       option=("--fit-window", fit_window))
        if msd is not None:
            summary.update({"D_msd_m2_row": msd.diffusion, "D_msd_stderr_m2_row": msd.diffusion_stderr,
                            "D_msd_fit_window_rows": list(msd.fit_window)})
            curves["msd"] = msd
    if residence_time is not None and len(displacement) > 1:
        per_row = residence_time / rows
        summary["residence_time_s"] = float(residence_time)
        if radial is not None:
            summary["D_radial_m2_s"] = radial.diffusion
        summary["D_variance_m2_s"], summary["D_variance_stderr_m2_s"] = variance_diffusion(displacement, residence_time)
        if "msd" in curves:
            summary["D_msd_m2_s"] = curves["msd"].diffusion / per_row
    if skipped:
        summary["skipped"] = skipped
    return summary, curves


def where_stopped(ds):
    """Where the drops still on the board at the time limit are, so that none leaves the
    statistics unseen: ``at_wall`` (the centre within 1 % of a radius of touching a side
    wall), ``on_pin`` (within 1 % of the contact distance of a pin centre; known from the
    histories' last sample), ``elsewhere``, and ``unknown`` (off the walls, in a run without
    histories)."""
    a = ds.attrs
    stuck = ~ds.exited.values.astype(bool)
    radius = 0.5 * float(a["particle_diameter_m"])
    x = ds.exit_x.values[stuck] + float(a["centre_x_m"])
    from_wall = np.minimum(x, float(a["width_m"]) - x)
    at_wall = from_wall <= 1.01 * radius
    counts = {"at_wall": int(at_wall.sum()), "on_pin": 0, "elsewhere": 0, "unknown": 0}
    if "y" not in ds:
        counts["unknown"] = int((~at_wall).sum())
        return counts
    y_history = ds.y.isel(drop_id=np.flatnonzero(stuck)).values  # only the stuck drops are read
    last = np.where(np.isfinite(y_history), np.arange(y_history.shape[1]), -1).max(axis=1)
    y = y_history[np.arange(len(last)), np.maximum(last, 0)]
    spacing, pitch = float(a["row_spacing_m"]), float(a["pin_pitch_m"])
    nearest = np.full(len(x), np.inf)
    for step in (0, 1):  # the rows just above and just below the ball
        row = np.clip(np.floor(-y / spacing) + step, 0, int(a["rows"]) - 1)
        offset = x - float(a["centre_x_m"]) - (row % 2) * float(a["row_offset"]) * pitch
        nearest = np.minimum(nearest, np.hypot(offset - pitch * np.rint(offset / pitch), y + row * spacing))
    below = -y > (int(a["rows"]) - 1) * spacing + float(a["contact_distance_m"])
    on_pin = ~at_wall & (nearest <= 1.01 * float(a["contact_distance_m"])) & ~below
    counts["on_pin"] = int(on_pin.sum())
    counts["elsewhere"] = int((~at_wall & ~on_pin).sum())
    return counts


def _analyze_dem(ds, fit_window, vacf_cutoff, convention, bin_width, lags=None):
    exited = ds.exited.values.astype(bool)
    n_exited = int(exited.sum())
    height = float(ds.attrs["height_m"])
    g_par = float(ds.attrs["in_plane_gravity_m_s2"])
    dt = float(ds.attrs["sample_interval_s"])
    speed_bound, time_bound = free_fall_bounds(height, g_par, convention)
    summary = {
        "drops": int(ds.sizes["drop_id"]), "exited": n_exited,
        "free_fall_speed_m_s": speed_bound, "free_fall_time_s": time_bound,
        "pin_contacts_mean": float(ds.pin_contacts.values[exited].mean()) if n_exited else float("nan"),
    }
    if "wall_contacts" in ds:  # drops whose spread the side walls cut short
        summary["drops_touching_walls"] = int((ds.wall_contacts.values > 0).sum())
    if n_exited < summary["drops"]:
        summary["not_exited_where"] = where_stopped(ds)
    curves = {}
    if n_exited < 2:
        summary["skipped"] = {"all": f"{n_exited} of {summary['drops']} drops exited before the time limit: "
                                     "too few to analyse"}
        summary["convention"] = convention
        return summary, curves
    displacement = (ds.exit_x - ds.release_x).values[exited]
    residence = ds.residence_time.values[exited]
    vx, vy = drop_velocities(displacement, residence, height)
    residence_mean = mean_with_interval(residence)
    summary.update(residence_mean.as_dict("residence_time_mean_s"))
    summary.update(mean_with_interval(vx).as_dict("vx_mean_m_s"))
    summary.update(mean_with_interval(np.abs(vx)).as_dict("vx_abs_mean_m_s"))
    summary.update(mean_with_interval(vy).as_dict("vy_mean_m_s"))
    t = residence_mean.mean
    d_var, d_var_err = variance_diffusion(displacement, t)
    summary.update({"exit_mean_m": float(displacement.mean()), "exit_std_m": float(displacement.std(ddof=1)),
                    "D_variance_m2_s": d_var, "D_variance_stderr_m2_s": d_var_err})
    skipped = {}
    _exit_spread(summary, skipped, curves, displacement, height, bin_width, ds)
    radial = None
    if n_exited < 8:  # as few as the distribution needs, for a slope worth reporting
        skipped["radial"] = f"the radial method is reported from 8 exited drops ({n_exited})"
    else:
        radial = _attempt(skipped, "radial", radial_dispersion, displacement, t)
    if radial is not None:
        summary.update({"radial_slope_m2": radial.slope, "radial_slope_stderr_m2": radial.slope_stderr,
                        "D_radial_m2_s": radial.diffusion})
        curves["radial"] = radial
    if "x" in ds:
        lags = HistoryLags() if lags is None else lags
        lags.complete(ds)
        ids, lengths, msd_per, vacf_per = lags.gathered()
        if not np.array_equal(ids, np.flatnonzero(exited)):
            raise ValueError("the lag functions handed to the analysis are of other drops than this ensemble's")
        msd = _attempt(skipped, "msd", msd_from_lags, msd_per, lengths, dt, fit_window, convention,
                       option=("--fit-window", fit_window))
        if msd is not None:
            summary.update({"D_msd_m2_s": msd.diffusion, "D_msd_stderr_m2_s": msd.diffusion_stderr,
                            "D_msd_fit_window_s": list(msd.fit_window)})
            curves["msd"] = msd
        vacf = _attempt(skipped, "vacf", vacf_from_lags, vacf_per, dt, vacf_cutoff, convention,
                        option=("--vacf-cutoff", vacf_cutoff))
        if vacf is not None:
            summary.update({"D_vacf_m2_s": vacf.diffusion, "D_vacf_stderr_m2_s": vacf.diffusion_stderr,
                            "vacf_cutoff_s": vacf.cutoff, "correlation_time_s": vacf.correlation_time,
                            "correlation_time_stderr_s": vacf.correlation_time_stderr})
            curves["vacf"] = vacf
    if skipped:
        summary["skipped"] = skipped
    summary["convention"] = convention
    return summary, curves
