"""A run folder's files: summary.json, CSV tables, figures and the VTK export.

Wires analyses to io and plot; used by ``galton run``, ``galton map`` and ``galton analyze``.
"""

from pathlib import Path

import numpy as np

from . import io, plot
from .analysis import analyze
from .errors import ConfigError

#: Trajectories written to the .vtu file of a DEM run.
VTK_TRAJECTORIES = 10


def analyze_run(ds, out, board, fit_window=None, vacf_cutoff=None, convention="standard", residence_time=None,
                bin_width=None, extra=None, lags=None):
    """Analyse an ensemble, merge the numbers into ``out/summary.json``, write the figures.

    Parameters
    ----------
    ds : xarray.Dataset
        A DEM or map ensemble.
    out : Path
        The run folder.
    board : Board
        The board the ensemble ran on (for the trajectory figure).
    fit_window, vacf_cutoff, convention, residence_time, bin_width
        Passed to :func:`galton.analysis.analyze`.
    extra : dict, optional
        More summary entries (wall time, step counts).
    lags : HistoryLags, optional
        The histories' lag functions gathered during the run (see :func:`galton.analysis.analyze`).

    Returns
    -------
    dict
        The summary written.
    """
    out = Path(out)
    numbers, curves = analyze(ds, fit_window=fit_window, vacf_cutoff=vacf_cutoff, convention=convention,
                              residence_time=residence_time, bin_width=bin_width, lags=lags)
    # Rewritten whole: the run's own record, from the ensemble, then this analysis; nothing
    # left over from an earlier analysis with other options.
    summary = {**provenance(ds), **(extra or {}), **numbers}
    io.write_summary(summary, out / "summary.json")
    title = "DEM" if ds.attrs["model"] == "dem" else f"Map, c = {ds.attrs['c_m'] / 0.0254:.3g} in"
    if "distribution" in curves:
        plot.save(plot.plot_exit_histogram(curves["distribution"], title=title), out / "exit_histogram.png")
    if "radial" in curves:
        plot.save(plot.plot_radial(curves["radial"]), out / "radial.png")
    if "msd" in curves:
        unit = "s" if ds.attrs["model"] == "dem" else "row"
        plot.save(plot.plot_msd(curves["msd"], time_unit=unit), out / "msd.png")
    if "vacf" in curves:
        plot.save(plot.plot_vacf(curves["vacf"]), out / "vacf.png")
    trajectory_figure(ds, board, out / "trajectory.png")
    return summary


def provenance(ds):
    """The run's own record, kept in the ensemble: seed, time step, simulation wall time and
    steps (DEM), so that any later analysis reports them unchanged."""
    record = {"seed": ds.attrs.get("seed"), "wall_time_s": ds.attrs.get("wall_time_s")}
    if ds.attrs.get("model") == "dem":
        steps = int(ds.steps.sum())
        wall = float(ds.compute_time.sum()) if "compute_time" in ds else ds.attrs.get("wall_time_s")
        record.update({"time_step_s": ds.attrs.get("time_step_s"), "wall_time_s": wall, "ball_steps": steps,
                       "ball_steps_per_s": steps / wall if wall else None})
    if "software_versions" in ds.attrs:
        import json

        record["software_versions"] = json.loads(ds.attrs["software_versions"])
    return {k: v for k, v in record.items() if v is not None}


def write_sweep(sweep, out, wall_time):
    """A c sweep's summary.json (one entry per c), sweep.nc and the two-panel sweep.png."""
    out = Path(out)
    summary = {"drops": sweep.attrs["drops"], "rows": sweep.attrs["rows"], "seed": sweep.attrs["seed"],
               "c_bound_m": sweep.attrs["c_bound_m"], "wall_time_s": wall_time,
               **({"skipped": sweep.attrs["skipped"]} if sweep.attrs.get("skipped") else {}),
               "sweep": [{"c_m": float(c), **{k: float(sweep[k].sel(c=c)) for k in sweep.data_vars}}
                         for c in sweep.c.values]}
    io.write_summary(summary, out / "summary.json")
    io.save_netcdf(sweep, out / "sweep.nc")
    top, bottom = plot.new_axes_column(2)
    plot.plot_sweep(sweep, top)
    plot.plot_regimes(sweep, bottom)
    plot.save(top, out / "sweep.png")


def trajectory_figure(ds, board, path):
    """Drop 0 of an ensemble drawn over the pins (nothing when it has no history)."""
    if ds.attrs["model"] == "dem":
        if "x" not in ds or int(ds.n_samples[0]) < 2:
            return
        n = int(ds.n_samples[0])
        first = ds[["x", "y"]].isel(drop_id=0, sample=slice(0, n)).load()  # one read of its batch
        x, y = first.x.values, first.y.values
    else:
        if "trajectory" not in ds:
            return
        x = np.concatenate([[ds.release_x.values[0]], ds.trajectory[0].values]) + board.centre_x
        y = np.concatenate([[board.contact_distance], board.row_y()])
    plot.save(plot.plot_trajectory(board, x, y, label="drop 0"), path)


#: Ensembles of more drops write exits.csv only when asked: ensemble.zarr holds the same
#: numbers, and a text table of millions of rows takes longer to write than the run.
MAX_TABLE_ROWS = 100_000


def write_tables(ds, out, board, tables="auto"):
    """exits.csv (``tables``: "yes", "no", or "auto": up to :data:`MAX_TABLE_ROWS` drops);
    for the DEM also trajectory_0.csv and board.vtu (pins and the first paths).

    Returns
    -------
    str or None
        Why exits.csv was not written, if it was not.
    """
    out = Path(out)
    skipped = None
    drops = ds.sizes["drop_id"]
    if tables == "yes" or (tables == "auto" and drops <= MAX_TABLE_ROWS):
        io.write_exit_csv(ds, out / "exits.csv")
    else:
        skipped = (f"not written for {drops} drops (more than {MAX_TABLE_ROWS}); ensemble.zarr holds the same "
                   "numbers; --tables yes writes it") if tables == "auto" else "not asked for (--tables no)"
    if ds.attrs["model"] == "dem" and "x" in ds:
        export_drops(ds, out, board, range(min(VTK_TRAJECTORIES, ds.sizes["drop_id"])), csv_drops=[0])
    return skipped


def export_drops(ds, out, board, drops, csv_drops=None, vtk_name="board.vtu"):
    """Write trajectory_N.csv for each of ``csv_drops`` (default: all of ``drops``) and one
    VTK file of the pins with the paths of ``drops`` (DEM: x, y, z; map: x by row), making
    ``out`` if needed once the request is checked."""
    out = Path(out)
    drops = list(drops)
    size = ds.sizes["drop_id"]
    for drop in drops:
        if not 0 <= drop < size:
            raise ConfigError("--drop", drop, f"the run has drops 0 to {size - 1}")
    if Path(vtk_name).suffix != ".vtu" or Path(vtk_name).name != str(vtk_name):
        raise ConfigError("--vtk", vtk_name, "must be a file name ending in .vtu (VTK XML UnstructuredGrid)")
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    if ds.attrs["model"] == "dem":  # read together: the drops share the stored batches
        longest = int(ds.n_samples[drops].max()) if drops else 0
        chosen = ds[["x", "y", "z", "n_samples"]].isel(drop_id=drops, sample=slice(0, longest)).load()
    for k, drop in enumerate(drops):
        if ds.attrs["model"] == "dem":
            n = int(chosen.n_samples[k])
            paths.append(np.column_stack([chosen[name][k].values[:n] for name in ("x", "y", "z")]))
        else:
            x = ds.trajectory[drop].values + board.centre_x
            paths.append(np.column_stack([x, board.row_y(),
                                          np.full(board.rows, 0.5 * board.plate_gap)]))
    for drop in drops if csv_drops is None else csv_drops:
        io.write_trajectory_csv(ds, drop, out / f"trajectory_{drop}.csv")
    io.write_vtu(board, out / vtk_name, paths)


def write_sensitivity(indices, out, wall_time, drops):
    """A sensitivity study's sensitivity.json (indices and ranks per observable),
    sensitivity.nc, evaluations.csv (every point's inputs and outputs) and sensitivity.png."""
    out = Path(out)
    morris = indices.attrs["method"] == "morris"
    fields = ("mu_star", "mu_star_conf", "sigma", "mu") if morris else ("S1", "S1_conf", "ST", "ST_conf")
    summary = {"method": indices.attrs["method"], "points": int(indices.sizes["point"]), "drops_per_point": drops,
               "seed": indices.attrs["seed"], "wall_time_s": wall_time,
               "factors": {str(f): {"low": float(indices.factor_low.sel(factor=f)),
                                    "high": float(indices.factor_high.sel(factor=f)),
                                    "unit": str(indices.factor_unit.sel(factor=f).values)}
                           for f in indices.factor.values},
               "indices": {str(o): {"unit": str(indices.observable_unit.sel(observable=o).values),
                                    "ranking": [str(f) for f in indices.factor.values[
                                        np.argsort(indices["rank"].sel(observable=o).values)]],
                                    **{str(f): {name: float(indices[name].sel(observable=o, factor=f))
                                                for name in fields} for f in indices.factor.values}}
                           for o in indices.observable.values}}
    io.write_summary(summary, out / "sensitivity.json")
    io.save_netcdf(indices, out / "sensitivity.nc")
    columns = [str(f) for f in indices.factor.values] + [str(o) for o in indices.observable.values]
    table = np.column_stack([indices.inputs.values, indices.outputs.values])
    io.write_text_atomic(out / "evaluations.csv", ",".join(columns) + "\n" + "\n".join(
        ",".join(f"{v:.10g}" for v in row) for row in table) + "\n")
    axes = plot.plot_sensitivity(indices)
    plot.save(axes[0], out / "sensitivity.png")
    return summary


def write_calibration(result, out, wall_time, measured_info):
    """A DEM calibration's calibration.json (estimate, posterior intervals, directions,
    confirmation residuals, degeneracies), trials.csv, posterior.nc (the posterior samples,
    which ``galton predict`` reads) and calibration.png (a corner plot)."""
    import xarray as xr

    out = Path(out)
    kept = ("trials", "posterior_samples", "posterior_log_prob")
    summary = {"measured": measured_info, "wall_time_s": wall_time, **{k: v for k, v in result.items() if k not in kept}}
    io.write_summary(summary, out / "calibration.json")
    columns = list(dict.fromkeys(c for t in result["trials"] for c in t))
    io.write_text_atomic(out / "trials.csv", ",".join(columns) + "\n" + "\n".join(
        ",".join("" if t.get(c) is None else f"{t[c]:.10g}" for c in columns) for t in result["trials"]) + "\n")
    keys = list(result["best"])
    posterior = xr.Dataset({"samples": (("sample", "factor"), np.asarray(result["posterior_samples"])),
                            "log_prob": ("sample", np.asarray(result["posterior_log_prob"]))},
                           coords={"factor": keys, "factor_unit": ("factor", [result["factor_units"][k] for k in keys])},
                           attrs={"what": "posterior samples of the calibrated parameters (SI)"})
    io.save_netcdf(posterior, out / "posterior.nc")
    axes = plot.plot_calibration(result)
    plot.save(axes[0], out / "calibration.png")
    return summary


def write_prediction(prediction, verdicts, out, wall_time, calibration_folder, board_name):
    """A prediction's prediction.json (each quantity's median and intervals, the exit
    histogram's band, each draw, the verdict against measurements) and prediction.png."""
    out = Path(out)
    summary = {"calibration": str(calibration_folder), "board": board_name, "wall_time_s": wall_time,
               **prediction, "measured": verdicts}
    io.write_summary(summary, out / "prediction.json")
    axes = plot.plot_prediction(prediction, verdicts, board_name)
    plot.save(axes[0], out / "prediction.png")
    return summary


def write_height(study, out, wall_time):
    """A height study's height.json (per height: σ, σ²/H, D with 95 % intervals, wall
    contacts; the flatness test), height.nc and height.png."""
    out = Path(out)
    per_height = [{"height_m": float(h), **{k: (float(study[k].sel(height=h)) if study[k].dtype.kind == "f"
                                                 else int(study[k].sel(height=h))) for k in study.data_vars}}
                  for h in study.height.values]
    summary = {"model": study.attrs["model"], "drops": study.attrs["drops"], "seed": study.attrs["seed"],
               "diffusive": bool(study.attrs["diffusive"]), "flat_p_value": study.attrs["flat_p_value"],
               "sigma2_per_height_mean_m": study.attrs["sigma2_per_height_mean_m"], "wall_time_s": wall_time,
               "heights": per_height}
    touched = [h for h in per_height if h["drops_touching_walls"]]
    if touched:
        summary["walls_reached"] = {f"{h['multiple']}h": h["drops_touching_walls"] for h in touched}
    io.write_summary(summary, out / "height.json")
    io.save_netcdf(study, out / "height.nc")
    plot.save(plot.plot_height(study)[0], out / "height.png")
    return summary


def write_convergence(study, ergodicity, out, run_folder):
    """A convergence study's convergence.json, convergence.nc, convergence.png and, for DEM
    runs with histories, ergodicity.png."""
    out = Path(out)
    summary = {"run": str(run_folder), "model": study.attrs["model"], "total_drops": study.attrs["total_drops"],
               "subsets": [{"drops": int(n), **{k: float(study[k].sel(drops=n)) for k in study.data_vars}}
                           for n in study.drops.values]}
    if ergodicity is not None:
        summary.update({"ergodicity_ratio": ergodicity.ratio, "ergodicity_ratio_stderr": ergodicity.ratio_stderr,
                        "D_time_averaged_m2_s": ergodicity.time_averaged.diffusion,
                        "D_ensemble_m2_s": ergodicity.ensemble_diffusion,
                        "fit_window_s": list(ergodicity.time_averaged.fit_window)})
        plot.save(plot.plot_ergodicity(ergodicity), out / "ergodicity.png")
    io.write_summary(summary, out / "convergence.json")
    io.save_netcdf(study, out / "convergence.nc")
    plot.save(plot.plot_convergence(study)[0], out / "convergence.png")
    return summary


def write_map_calibration(sweep, result, out, wall_time, source):
    """A map calibration's map_calibration.json, map_calibration.nc and map_calibration.png."""
    out = Path(out)
    io.write_summary({**result, "target_source": source, "wall_time_s": wall_time}, out / "map_calibration.json")
    io.save_netcdf(sweep, out / "map_calibration.nc")
    plot.save(plot.plot_map_calibration(sweep, result)[0], out / "map_calibration.png")


def write_pour_outputs(ds, out):
    """A pour's summary.json, bins.csv (counts beside the binomial and the Gaussian),
    balls.csv (one row per ball) and pour.png; returns the summary."""
    from .analysis.pour import bin_counts, bin_edges_of, binomial_counts, gaussian_counts, pour_summary

    out = Path(out)
    ds = ds.drop_vars([name for name in ds.data_vars if "frame" in ds[name].dims]).load()  # per ball, read once
    summary = pour_summary(ds)
    io.write_summary(summary, out / "summary.json")
    edges = bin_edges_of(ds)
    table = np.column_stack([edges[:-1], edges[1:], bin_counts(ds), binomial_counts(ds), gaussian_counts(ds)])
    io.write_csv(out / "bins.csv", table, "left_m,right_m,balls,binomial,gaussian")
    columns = ("release_time", "exit_time", "residence_time", "exit_x", "rest_x", "rest_y", "bin", "pin_contacts",
               "ball_contacts")
    io.write_csv(out / "balls.csv", np.column_stack([ds["ball_id"].values] + [ds[name].values for name in columns]),
                 "ball_id," + ",".join(columns))
    plot.save(plot.plot_pour(ds)[0], out / "pour.png")
    return summary
