"""All analyses of one ensemble dataset, as a flat summary dict and the curves behind it.

The dataset is what :func:`galton.run_map` or :func:`galton.run_dem` returns (or
:func:`galton.io.load_ensemble` reads): per-drop ``release_x`` and ``exit_x`` and, for the
DEM, ``residence_time``, ``exited`` and histories ``x`` and ``vx`` over ``sample``. Board
facts come from the dataset's attributes (``height_m``, ``in_plane_gravity_m_s2``, ...).
"""

import numpy as np

from ..map_model import REGIMES, diffusive_bound
from .diffusion import msd_diffusion, vacf_diffusion
from .dispersion import dispersion_per_height, radial_dispersion, variance_diffusion
from .distribution import exit_distribution
from .velocities import drop_velocities, free_fall_bounds, mean_with_interval


def analyze(ds, fit_window=None, vacf_cutoff=None, convention="standard", residence_time=None, bin_width=None):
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

    Returns
    -------
    summary : dict
        JSON-ready numbers, SI, unit-suffixed keys.
    curves : dict
        The result objects (``distribution``, ``radial``, ``msd``, ``vacf``) for figures.
    """
    model = ds.attrs.get("model")
    if model == "dem":
        return _analyze_dem(ds, fit_window, vacf_cutoff, convention, bin_width)
    if model == "map":
        return _analyze_map(ds, fit_window, convention, residence_time, bin_width)
    raise ValueError(f"not a galton ensemble (attribute model = {model!r})")


def _distribution_summary(displacement, bin_width, ds):
    # Exits cluster around the last row's pins: by default one bin per pin, centred on it,
    # like the slots under a real Galton board.
    pitch = float(ds.attrs["pin_pitch_m"])
    last_row_shift = ((int(ds.attrs["rows"]) - 1) % 2) * float(ds.attrs["row_offset"]) * pitch
    dist = exit_distribution(displacement, pitch if bin_width is None else bin_width, last_row_shift - 0.5 * pitch)
    return dist, {
        "exit_mean_m": dist.mean, "exit_std_m": dist.std, "exit_skewness": dist.skewness,
        "exit_excess_kurtosis": dist.excess_kurtosis, "normality": dist.normality,
        "exit_modes": dist.peaks, "exit_multimodal": dist.multimodal, "exit_u_shaped": dist.u_shaped,
    }


def _analyze_map(ds, fit_window, convention, residence_time, bin_width):
    displacement = (ds.exit_x - ds.release_x).values
    rows = int(ds.attrs["rows"])
    height = float(ds.attrs["height_m"])
    dist, summary = _distribution_summary(displacement, bin_width, ds)
    regime = ds.regime.values
    radial = radial_dispersion(displacement, residence_time)
    summary.update({
        "drops": int(ds.sizes["drop_id"]), "rows": rows, "c_m": float(ds.attrs["c_m"]),
        "radial_slope_m2": radial.slope, "radial_slope_stderr_m2": radial.slope_stderr,
        "regime_fraction": {name: float(np.mean(regime == code)) for code, name in enumerate(REGIMES)},
        "c_bound_m": diffusive_bound(float(ds.attrs["contact_distance_m"]), float(ds.attrs["pin_pitch_m"])),
        "dispersion_per_height_m": dispersion_per_height(displacement, height),
        "D_variance_m2_row": variance_diffusion(displacement, rows)[0],
    })
    curves = {"distribution": dist, "radial": radial}
    if "trajectory" in ds:
        path = np.column_stack([ds.release_x.values, ds.trajectory.values])
        msd = msd_diffusion(path, 1.0, fit_window, convention)
        summary.update({"D_msd_m2_row": msd.diffusion, "D_msd_stderr_m2_row": msd.diffusion_stderr,
                        "D_msd_fit_window_rows": list(msd.fit_window)})
        curves["msd"] = msd
    if residence_time is not None:
        per_row = residence_time / rows
        summary["residence_time_s"] = float(residence_time)
        summary["D_radial_m2_s"] = radial.diffusion
        summary["D_variance_m2_s"], summary["D_variance_stderr_m2_s"] = variance_diffusion(displacement, residence_time)
        if "msd" in curves:
            summary["D_msd_m2_s"] = curves["msd"].diffusion / per_row
    return summary, curves


def _analyze_dem(ds, fit_window, vacf_cutoff, convention, bin_width):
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
    curves = {}
    if n_exited < 2:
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
                    "D_variance_m2_s": d_var, "D_variance_stderr_m2_s": d_var_err,
                    "dispersion_per_height_m": dispersion_per_height(displacement, height)})
    if n_exited >= 8:  # enough for a distribution, its tests and the radial curve
        dist, dist_summary = _distribution_summary(displacement, bin_width, ds)
        summary.update(dist_summary)
        radial = radial_dispersion(displacement, t)
        summary.update({"radial_slope_m2": radial.slope, "radial_slope_stderr_m2": radial.slope_stderr,
                        "D_radial_m2_s": radial.diffusion})
        curves.update({"distribution": dist, "radial": radial})
    if "x" in ds:
        x = ds.x.values[exited]
        msd = msd_diffusion(x, dt, fit_window, convention)
        vacf = vacf_diffusion(ds.vx.values[exited], dt, vacf_cutoff, convention)
        summary.update({
            "D_msd_m2_s": msd.diffusion, "D_msd_stderr_m2_s": msd.diffusion_stderr,
            "D_msd_fit_window_s": list(msd.fit_window),
            "D_vacf_m2_s": vacf.diffusion, "D_vacf_stderr_m2_s": vacf.diffusion_stderr,
            "vacf_cutoff_s": vacf.cutoff, "correlation_time_s": vacf.correlation_time,
            "correlation_time_stderr_s": vacf.correlation_time_stderr,
        })
        curves.update({"msd": msd, "vacf": vacf})
    summary["convention"] = convention
    return summary, curves
