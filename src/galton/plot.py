"""Figures. The only module that imports matplotlib; each function takes ``ax=None`` and
returns the Axes. Axes are labelled in cm and seconds, as reports are."""

import numpy as np
from matplotlib.collections import EllipseCollection
from matplotlib.figure import Figure
from scipy import stats

from .analysis.estimates import QUANTITIES

CM = 100.0  # metres -> centimetres
#: Most points a scatter of drops draws (evenly thinned beyond).
MAX_POINTS = 5000


def new_axes(width=6.4, height=4.8):
    """A fresh Figure (Agg-backed, no pyplot state) and its Axes."""
    fig = Figure(figsize=(width, height), dpi=100, layout="constrained")
    return fig.add_subplot()


def save(ax, path):
    """Save the Axes' figure as PNG, whole or not at all."""
    from .io import atomic_output

    with atomic_output(path) as temporary:
        ax.figure.savefig(temporary, dpi=100)


def still_image(size, centres, radius, lines, background, disc_colour, line_colour):
    """An RGB array (height, width, 3) uint8 of discs of ``radius`` at ``centres`` ((n, 2)
    pixel coordinates, origin top left) and of ``lines`` ((x0, y0, x1, y1, width) in pixels)
    on ``background``: the still part of an animation's frame. Colours are RGB 0-255."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    width, height = size
    fig = Figure(figsize=(width / 100, height / 100), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, width)
    ax.set_ylim(height, 0)
    ax.axis("off")
    fig.patch.set_facecolor(np.array(background) / 255)
    diameters = np.full(len(centres), 2 * radius)
    ax.add_collection(EllipseCollection(diameters, diameters, 0.0, units="xy", offsets=centres,
                                        offset_transform=ax.transData, facecolors=np.array(disc_colour) / 255,
                                        edgecolors="none"))
    for x0, y0, x1, y1, line_width in lines:
        ax.plot([x0, x1], [y0, y1], color=np.array(line_colour) / 255, lw=line_width)
    fig.canvas.draw()
    return np.ascontiguousarray(np.asarray(fig.canvas.buffer_rgba())[:, :, :3])


def plot_pins(board, ax=None, x_range=None, y_range=None):
    """Draw the pins (circles of the pin diameter) within an optional window (m)."""
    ax = ax or new_axes()
    pins = board.pin_positions()
    keep = np.ones(len(pins), dtype=bool)
    if x_range is not None:
        keep &= (pins[:, 1] >= x_range[0]) & (pins[:, 1] <= x_range[1])
    if y_range is not None:
        keep &= (pins[:, 2] >= y_range[0]) & (pins[:, 2] <= y_range[1])
    size = np.full(keep.sum(), board.pin_diameter * CM)
    ax.add_collection(EllipseCollection(size, size, 0.0, units="xy", offsets=pins[keep, 1:] * CM,
                                        offset_transform=ax.transData, facecolors="0.55", edgecolors="none"))
    ax.set_aspect("equal")
    ax.set_xlabel("x (cm)")
    ax.set_ylabel("y (cm)")
    return ax


def plot_trajectory(board, x, y, ax=None, label=None, margin=None):
    """A trajectory (x, y in board coordinates, m) drawn over the pins around it."""
    ax = ax or new_axes(5.0, 8.0)
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    margin = 3 * board.pin_pitch if margin is None else margin
    x_range = (x.min() - margin, x.max() + margin)
    y_range = (min(y.min(), -board.height) - board.row_spacing, y.max() + board.row_spacing)
    plot_pins(board, ax, x_range, y_range)
    ax.plot(x * CM, y * CM, color="tab:red", lw=0.8, label=label)
    ax.plot(x[:1] * CM, y[:1] * CM, "o", color="tab:red", ms=4)
    ax.set_xlim(x_range[0] * CM, x_range[1] * CM)
    ax.set_ylim(y_range[0] * CM, y_range[1] * CM)
    if label:
        ax.legend(loc="lower right")
    return ax


def plot_exit_histogram(dist, ax=None, title=None):
    """Exit histogram (probability density) with the fitted Gaussian."""
    ax = ax or new_axes()
    edges = dist.bin_edges
    density = dist.counts / max(dist.counts.sum(), 1) / np.diff(edges)
    ax.stairs(density / CM, edges * CM, fill=True, alpha=0.6, label=f"{dist.counts.sum()} drops")
    grid = np.linspace(edges[0], edges[-1], 400)
    if dist.std > 0:
        ax.plot(grid * CM, stats.norm.pdf(grid, dist.mean, dist.std) / CM, "k-",
                label=f"Gaussian, σ = {dist.std * CM:.3g} cm")
    ax.set_xlabel("exit displacement (cm)")
    ax.set_ylabel("probability density (1/cm)")
    flag = " — multimodal" if dist.multimodal else ""
    ax.set_title((title or "Exit distribution") + flag)
    ax.legend()
    return ax


def plot_msd(msd, ax=None, time_unit="s"):
    """MSD against lag with the fit window shaded and the fitted line."""
    ax = ax or new_axes()
    # Lags reached by few trajectories, with few origins each, are noise: show the rest.
    widely_reached = msd.lag[msd.count >= 0.5 * msd.count.max()]
    shown = msd.lag <= max(0.8 * widely_reached.max(), msd.fit_window[1])
    ax.plot(msd.lag[shown], msd.msd[shown] * CM**2, lw=1, label="MSD")
    ax.axvspan(*msd.fit_window, color="tab:orange", alpha=0.15, label="fit window")
    lag = np.linspace(0, msd.fit_window[1], 50)
    ax.plot(lag, (msd.slope * lag + msd.intercept) * CM**2, "--", color="tab:orange",
            label=f"D = {msd.diffusion * CM**2:.3g} ± {msd.diffusion_stderr * CM**2:.2g} cm²/{time_unit}")
    ax.set_xlabel(f"lag τ ({time_unit})")
    ax.set_ylabel("MSD (cm²)")
    ax.legend()
    return ax


def plot_vacf(vacf, ax=None):
    """VACF with its running Green-Kubo integral (right axis) and the cutoff."""
    ax = ax or new_axes()
    ax.plot(vacf.lag, vacf.vacf * CM**2, lw=1, label="VACF")
    ax.axhline(0, color="0.6", lw=0.5)
    ax.axvline(vacf.cutoff, color="tab:red", ls=":", label=f"cutoff {vacf.cutoff:.3g} s")
    ax.set_xlabel("lag τ (s)")
    ax.set_ylabel("⟨vₓ(t) vₓ(t+τ)⟩ (cm²/s²)")
    right = ax.twinx()
    right.plot(vacf.lag, vacf.running_integral * CM**2, color="tab:green", lw=1)
    right.set_ylabel("∫ VACF dτ (cm²/s)", color="tab:green")
    ax.set_xlim(0, min(vacf.lag[-1], 5 * vacf.cutoff))
    ax.set_title(f"D = {vacf.diffusion * CM**2:.3g} cm²/s, τ_c = {vacf.correlation_time:.3g} s")
    ax.legend(loc="upper right")
    return ax


def plot_radial(radial, ax=None):
    """r² against ln(N0/(N0-N)) with the fitted line."""
    ax = ax or new_axes()
    shown = np.unique(np.linspace(0, len(radial.log_ratio) - 1, min(len(radial.log_ratio), MAX_POINTS)).astype(int))
    label = "drops" if len(shown) == len(radial.log_ratio) else f"drops (1 in {len(radial.log_ratio) // len(shown)} shown)"
    ax.plot(radial.log_ratio[shown], radial.r_squared[shown] * CM**2, ".", ms=2, label=label)
    fit_x = radial.log_ratio[radial.fit_mask][[0, -1]]
    ax.plot(fit_x, (radial.slope * fit_x + radial.intercept) * CM**2, "-", color="tab:orange",
            label=f"slope {radial.slope * CM**2:.3g} cm²")
    ax.set_xlabel("ln(N₀ / (N₀ − N))")
    ax.set_ylabel("r² (cm²)")
    ax.legend()
    return ax


def new_axes_column(count, width=7.0, height_each=3.2):
    """A Figure with ``count`` Axes stacked vertically, sharing x."""
    fig = Figure(figsize=(width, height_each * count), dpi=100, layout="constrained")
    return list(fig.subplots(count, 1, sharex=True))


def plot_sweep(sweep, ax=None):
    """Radial slope (log scale) and exit σ against c, with the diffusive bound.

    ``sweep`` is the dataset of :func:`galton.studies.c_sweep`.
    """
    ax = ax or new_axes(7.0, 4.0)
    c = sweep.c.values / 0.0254
    ax.semilogy(c, sweep.radial_slope.values * CM**2, "o-", ms=3, label="radial slope")
    ax.axvline(sweep.attrs["c_bound_m"] / 0.0254, color="k", ls="--", label="diffusive bound")
    ax.set_ylabel("r² vs ln(N₀/(N₀−N)) slope (cm²)")
    right = ax.twinx()
    right.semilogy(c, sweep.exit_std.values * CM, "s-", ms=3, color="tab:orange", label="exit σ")
    right.set_ylabel("exit σ (cm)", color="tab:orange")
    lines, more = ax.get_legend_handles_labels(), right.get_legend_handles_labels()
    ax.legend(lines[0] + more[0], lines[1] + more[1], loc="lower right", fontsize=8)
    ax.set_xlabel("c (in)")
    ax.set_title(f"Map c sweep, {sweep.attrs['drops']} drops per c")
    return ax


def plot_regimes(sweep, ax=None):
    """Fraction of diffusive, periodic/bounded and drifting trajectories against c."""
    ax = ax or new_axes(7.0, 3.0)
    c = sweep.c.values / 0.0254
    bottom = np.zeros(len(c))
    width = np.min(np.diff(c)) if len(c) > 1 else 0.01
    for name, colour in (("diffusive", "tab:green"), ("periodic_bounded", "tab:blue"), ("drifting", "tab:red")):
        share = sweep[f"fraction_{name}"].values
        ax.bar(c, share, width=width, bottom=bottom, color=colour, label=name.replace("_", "/"))
        bottom += share
    ax.axvline(sweep.attrs["c_bound_m"] / 0.0254, color="k", ls="--")
    ax.set_ylim(0, 1)
    ax.set_xlabel("c (in)")
    ax.set_ylabel("fraction of drops")
    ax.legend(loc="lower right", fontsize=8)
    return ax


#: Display scale and unit of the study observables (SI unit -> shown unit).
_DISPLAY = {"s": (1.0, "s"), "m/s": (CM, "cm/s"), "m": (CM, "cm"), "m²/s": (CM**2, "cm²/s"), "m²": (CM**2, "cm²")}


def plot_sensitivity(indices, axes=None):
    """One panel per observable: each factor's Morris μ* (or Sobol' ST and S1) as a bar with
    its 95 % interval, most influential at the top.

    ``indices`` is the dataset of :func:`galton.studies.sensitivity.run_sensitivity`.
    Returns the list of Axes.
    """
    observables = list(indices.observable.values)
    if axes is None:
        fig = Figure(figsize=(7.0, 1.2 + 0.35 * indices.sizes["factor"] * len(observables)), dpi=100,
                     layout="constrained")
        axes = list(np.atleast_1d(fig.subplots(len(observables), 1)))
    morris = indices.attrs["method"] == "morris"
    for ax, name in zip(axes, observables):
        row = indices.sel(observable=name)
        order = np.argsort(row["rank"].values)[::-1]
        labels = [str(f) for f in row.factor.values[order]]
        where = np.arange(len(order))
        if morris:
            scale, unit = _DISPLAY.get(str(row.observable_unit.values), (1.0, str(row.observable_unit.values)))
            ax.barh(where, row.mu_star.values[order] * scale, xerr=row.mu_star_conf.values[order] * scale,
                    color="tab:blue", capsize=3)
            ax.set_xlabel(f"Morris μ* of the {row.observable_label.values} ({unit}, over each factor's range)")
        else:
            ax.barh(where + 0.2, row.ST.values[order], height=0.4, xerr=row.ST_conf.values[order], capsize=3,
                    color="tab:blue", label="total ST")
            ax.barh(where - 0.2, row.S1.values[order], height=0.4, xerr=row.S1_conf.values[order], capsize=3,
                    color="tab:orange", label="first-order S1")
            ax.set_xlabel(f"Sobol' index of the {row.observable_label.values}")
            ax.legend(fontsize=7, loc="lower right")
        ax.set_yticks(where, labels, fontsize=8)
    axes[0].set_title(f"Sensitivity of the DEM ({indices.attrs['method']}, {indices.sizes['point']} ensembles)")
    return axes


def plot_calibration(result, axes=None):
    """Corner plot of a DEM calibration's posterior: each parameter's marginal (diagonal,
    68 % and 95 % intervals shaded) and each pair's joint samples (below), the trials as
    dots coloured by wave, the estimate as a cross. ``result`` is the dict of
    :func:`galton.studies.calibration.calibrate_dem`. Returns the list of Axes, the first
    holding the title."""
    keys = list(result["best"])
    k = len(keys)
    samples = np.asarray(result["posterior_samples"])
    if axes is None:
        size = 2.4 * k + 0.6
        fig = Figure(figsize=(max(size, 4.0), max(size, 3.2)), dpi=100, layout="constrained")
        grid = np.atleast_2d(fig.subplots(k, k, squeeze=False))
    else:
        grid = np.asarray(axes).reshape(k, k)
    trials = result["trials"]
    waves = np.array([t["wave"] for t in trials])
    for i, row_key in enumerate(keys):
        for j, column_key in enumerate(keys):
            ax = grid[i, j]
            if j > i:
                ax.set_axis_off()
                continue
            if i == j:
                ax.hist(samples[:, i], bins=40, color="tab:blue", alpha=0.7, density=True)
                for name, shade in (("intervals_95", 0.12), ("intervals", 0.25)):
                    entry = result[name][row_key]
                    ax.axvspan(entry["low"], entry["high"], color="tab:green", alpha=shade, lw=0)
                ax.axvline(result["best"][row_key], color="k", ls="--", lw=1)
                ax.set_yticks([])
            else:
                ax.plot(samples[:, j], samples[:, i], ",", color="tab:blue", alpha=0.3)
                ax.scatter([t[column_key] for t in trials], [t[row_key] for t in trials], c=waves, cmap="viridis",
                           s=10, edgecolors="none", label="trials (colour: wave)")
                ax.plot(result["best"][column_key], result["best"][row_key], "kx", ms=8, mew=2)
                if j == 0:
                    ax.set_ylabel(row_key, fontsize=8)
            if i == k - 1:
                ax.set_xlabel(column_key, fontsize=8)
            ax.tick_params(labelsize=7)
    title = (f"DEM calibration: {len(samples)} posterior samples (MCMC over GP emulators), {len(trials)} trials\n"
             "shaded: 68 % and 95 % intervals; × and dashed: the estimate; dots: trials by wave")
    grid[0, 0].figure.suptitle(title, fontsize=8)
    return [grid[0, 0]] + [ax for ax in grid.ravel()[1:]]


def plot_prediction(prediction, verdicts=None, board_name="", axes=None):
    """A calibration's predictions: each quantity's predictive median with 68 % and 95 %
    intervals, divided by the median so that all share one axis, with measurements where
    given (top); the exit histogram's median share per bin and its 95 % band (bottom)."""
    if axes is None:
        axes = list(Figure(figsize=(7.0, 7.0), dpi=100, layout="constrained").subplots(2, 1))
    verdicts = verdicts or {}
    names = [n for n, e in prediction["quantities"].items() if e.get("median") is not None]
    top = axes[0]
    labels = []
    for row, name in enumerate(names):
        entry = prediction["quantities"][name]
        centre, sd = entry["median"], (entry["high68"] - entry["low68"]) / 2 or 1.0
        for (low, high), width, alpha in (((entry["low95"], entry["high95"]), 2, 0.5),
                                          ((entry["low68"], entry["high68"]), 5, 1.0)):
            top.plot([(low - centre) / sd, (high - centre) / sd], [row, row], color="tab:blue", lw=width, alpha=alpha)
        top.plot(0, row, "o", color="k", ms=4)
        label, _, display, scale = QUANTITIES.get(name, (name, "", "SI", 1.0))
        labels.append(f"{label}: {centre * scale:.3g} [{entry['low95'] * scale:.3g}, {entry['high95'] * scale:.3g}] "
                      f"{display}")
        if name in verdicts:
            v = verdicts[name]
            labelled = any(h.get_label() == "measured (95 %)" for h in top.get_legend_handles_labels()[0])
            top.errorbar((v["measured"] - centre) / sd, row + 0.25, xerr=1.96 * v["measured_uncertainty"] / sd,
                         fmt="s", color="tab:red", ms=4, label=None if labelled else "measured (95 %)")
    top.set_yticks(range(len(names)), labels, fontsize=7)
    top.set_xlabel("(value − predicted median) / predictive s.d.; labels: median [95 %]")
    top.set_title(f"Predictions{' for ' + board_name if board_name else ''}: "
                  f"{len(prediction['draws'])} posterior draws × {prediction['drops']} drops\nbars: 68 % and 95 %",
                  fontsize=9)
    if verdicts:
        top.legend(fontsize=8)
    hist = prediction["histogram"]
    edges = np.asarray(hist["edges"]) * CM
    bottom = axes[1]
    bottom.stairs(hist["median"], edges, color="tab:blue", label="median share")
    bottom.fill_between(edges[:-1], hist["low95"], hist["high95"], step="post", color="tab:blue", alpha=0.25,
                        label="95 % band")
    bottom.set_xlabel("exit x from the centre line (cm)")
    bottom.set_ylabel("share of drops per bin")
    bottom.legend(fontsize=8)
    return axes


def plot_height(study, axes=None):
    """The height study: σ²/H against board height H with 95 % bootstrap error bars and
    the weighted mean (top); σ against H with the √H growth of diffusion through the first
    point (bottom)."""
    axes = axes or new_axes_column(2)
    height_cm = study.height.values * CM
    ratio = study.sigma2_per_height.values * CM
    error = [ratio - study.sigma2_per_height_low.values * CM, study.sigma2_per_height_high.values * CM - ratio]
    top, bottom = axes
    top.errorbar(height_cm, ratio, yerr=error, fmt="o", capsize=3, label="σ²/H")
    top.axhline(study.attrs["sigma2_per_height_mean_m"] * CM, color="k", ls="--", lw=1, label="weighted mean")
    top.set_ylabel("σ²/H (cm)")
    verdict = "constant: diffusive" if study.attrs["diffusive"] else "not constant: not diffusive"
    top.set_title(f"Height study ({study.attrs['model']}, {study.attrs['drops']} drops per height): σ²/H {verdict} "
                  f"(p = {study.attrs['flat_p_value']:.2g})", fontsize=9)
    top.legend(fontsize=8)
    sigma = study.exit_std.values * CM
    bottom.errorbar(height_cm, sigma, yerr=[sigma - study.exit_std_low.values * CM,
                                            study.exit_std_high.values * CM - sigma], fmt="s", capsize=3,
                    color="tab:orange", label="exit σ")
    bottom.plot(height_cm, sigma[0] * np.sqrt(height_cm / height_cm[0]), "k:", label="∝ √H (diffusive)")
    bottom.set_xlabel("board height H (cm)")
    bottom.set_ylabel("σ (cm)")
    bottom.legend(fontsize=8)
    return axes


def plot_convergence(study, axes=None):
    """σ (top), every D route (middle) and the residence time (bottom, DEM) against the
    number of drops, with 95 % bands."""
    panels = [["exit_std"], [k for k in ("D_msd", "D_vacf", "D_radial", "D_variance", "D_msd_row", "D_variance_row")
                             if k in study], ["residence_time"] if "residence_time" in study else []]
    panels = [p for p in panels if p]
    axes = axes or new_axes_column(len(panels))
    n = study.drops.values
    labels = {"exit_std": ("σ", CM, "σ (cm)"), "residence_time": ("residence time", 1.0, "residence time (s)"),
              "D_msd": ("MSD", CM**2, None), "D_vacf": ("VACF", CM**2, None), "D_radial": ("radial", CM**2, None),
              "D_variance": ("exit variance", CM**2, None), "D_msd_row": ("MSD", CM**2, None),
              "D_variance_row": ("exit variance", CM**2, None)}
    for ax, names in zip(axes, panels):
        for name in names:
            label, scale, _ = labels[name]
            line, = ax.plot(n, study[name].values * scale, "o-", ms=3, label=label)
            ax.fill_between(n, study[f"{name}_low"].values * scale, study[f"{name}_high"].values * scale,
                            color=line.get_color(), alpha=0.2)
        unit = "cm²/row" if names[0].endswith("_row") else "cm²/s"
        ax.set_ylabel(labels[names[0]][2] or f"D ({unit})")
        ax.set_xscale("log")
        if len(names) > 1 or names[0].startswith("D"):
            ax.legend(fontsize=8, title="D by", title_fontsize=8)
    axes[0].set_title(f"Convergence with the number of drops ({study.attrs['model']} run); bands: 95 %", fontsize=9)
    axes[-1].set_xlabel("drops in the subset")
    return axes


def plot_ergodicity(result, ax=None):
    """Time-origin-averaged MSD of single trajectories against the ensemble MSD from
    release, with the fit window and the ratio of their D."""
    ax = ax or new_axes()
    tamsd = result.time_averaged
    ax.plot(tamsd.lag, tamsd.msd * CM**2, lw=1.2, label=f"time-averaged, D = {tamsd.diffusion * CM**2:.3g} cm²/s")
    ax.plot(result.lag, result.ensemble * CM**2, lw=1.2,
            label=f"ensemble from release, D = {result.ensemble_diffusion * CM**2:.3g} cm²/s")
    ax.axvspan(*tamsd.fit_window, color="tab:orange", alpha=0.12, label="fit window")
    ax.set_xlabel("lag τ (s)")
    ax.set_ylabel("MSD (cm²)")
    ax.set_title(f"Ergodicity: D ratio (time / ensemble) = {result.ratio:.3f} ± {result.ratio_stderr:.3f}", fontsize=9)
    ax.legend(fontsize=8)
    return ax


def plot_map_calibration(sweep, result, axes=None):
    """The map's quantity against c with its 95 % band and the target's (top), and the
    mismatch z in combined standard errors (bottom); matching windows shaded, the chosen c
    marked."""
    axes = axes or new_axes_column(2)
    top, bottom = axes
    quantity = result["quantity"]
    name, scale, unit = ("radial_slope", CM**2, "cm²") if quantity == "slope" else ("exit_std", CM, "cm")
    c = sweep.c.values / 0.0254
    value, error = sweep[name].values * scale, sweep[f"{name}_stderr"].values * scale
    top.plot(c, value, "-", lw=1, label="map")
    top.fill_between(c, value - 1.96 * error, value + 1.96 * error, alpha=0.25)
    target, target_error = result["target"] * scale, result["target_stderr"] * scale
    top.axhspan(target - 1.96 * target_error, target + 1.96 * target_error, color="tab:green", alpha=0.2)
    top.axhline(target, color="tab:green", lw=1, label="target")
    bottom.plot(c, sweep.z.values, "-", lw=1, color="tab:purple")
    half_step = 0.5 * float(np.median(np.diff(c))) if len(c) > 1 else 0.0
    for ax in (top, bottom):
        for k, window in enumerate(result["windows"]):
            ax.axvspan(window["c_low_m"] / 0.0254 - half_step, window["c_high_m"] / 0.0254 + half_step, color="gold",
                       alpha=0.5 if k == result["chosen"] else 0.2, label="matching c" if ax is top and k == 0 else None)
        if result["chosen"] is not None:
            ax.axvline(result["c_m"] / 0.0254, color="tab:red", ls="--",
                       label=f"chosen c = {result['c_m'] / 0.0254:.4g} in" if ax is top else None)
    bottom.axhspan(-1.96, 1.96, color="0.85")
    bottom.set_ylim(-10, 10)
    label = "radial slope" if quantity == "slope" else "exit σ"
    top.set_yscale("log")
    top.set_ylabel(f"{label} ({unit})")
    top.set_title(f"Map calibration: c matching the target's {label} ({len(result['windows'])} window(s))", fontsize=9)
    top.legend(fontsize=8)
    bottom.set_ylabel("(map - target) / error")
    bottom.set_xlabel("c (in)")
    return axes


def plot_pour(ds, axes=None):
    """A pour on two panels: the balls at rest in each bin, with the ideal board's binomial
    counts and the exits' Gaussian; and the balls leaving the board per second, with the
    set and the realised feed rate."""
    from .analysis.pour import bin_counts, bin_edges_of, binomial_counts, feed_rate_realised, flux, gaussian_counts

    if axes is None:
        fig = Figure(figsize=(7.0, 6.8), dpi=100, layout="constrained")
        axes = list(fig.subplots(2, 1))
    edges = bin_edges_of(ds) * 100
    centres = 0.5 * (edges[1:] + edges[:-1])
    counts = bin_counts(ds)
    ax = axes[0]
    ax.bar(centres, counts, width=np.diff(edges) * 0.9, color="0.7", label=f"in the bins ({counts.sum()} balls)")
    ax.step(centres, binomial_counts(ds), where="mid", color="C0", label="binomial (p = 1/2 per row)")
    ax.plot(centres, gaussian_counts(ds), color="C3", label="Gaussian of the exits")
    ax.set_xlabel("bin centre (cm from the centre line)")
    ax.set_ylabel("balls")
    ax.set_title(f"{ds.sizes['ball_id']} balls poured at {ds.attrs['feed_rate_per_s']:g}/s: {ds.attrs['outcome']}")
    ax.legend(fontsize="small")
    times, rates = flux(ds)
    ax = axes[1]
    ax.plot(times, rates, drawstyle="steps-mid", color="C0", label="leaving the board")
    ax.axhline(ds.attrs["feed_rate_per_s"], color="0.5", ls="--", label="feed rate set")
    ax.axhline(feed_rate_realised(ds), color="C2", ls=":", label="feed rate realised")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("balls per second")
    ax.legend(fontsize="small")
    return axes


def plot_feed_rate(study, axes=None):
    """The feed-rate study: exit σ and the mean residence time (95 % bars) against the
    realised feed rate; a clogged pour marked."""
    if axes is None:
        fig = Figure(figsize=(6.4, 6.0), dpi=100, layout="constrained")
        axes = list(fig.subplots(2, 1, sharex=True))
    rate = study.feed_rate_realised.values
    clogged = study.outcome.values == "clogged"
    for ax, name, error_name, scale, label in ((axes[0], "exit_sigma", "exit_sigma_se", 100, "exit σ (cm)"),
                                               (axes[1], "residence_mean", "residence_se", 1, "mean residence time (s)")):
        error = study[error_name].values
        ax.errorbar(rate, study[name].values * scale, yerr=1.96 * error * scale, marker="o", capsize=3)
        if clogged.any():
            ax.plot(rate[clogged], study[name].values[clogged] * scale, "rx", ms=10, label="clogged")
            ax.legend(fontsize="small")
        ax.set_ylabel(label)
    axes[1].set_xlabel("feed rate realised (balls/s)")
    axes[1].set_xscale("log")
    labelled = []  # each rate on the axis, but none crowding the one before it
    for value in np.sort(rate[np.isfinite(rate)]):
        if not labelled or value > 1.15 * labelled[-1]:
            labelled.append(value)
    axes[1].set_xticks(labelled, [f"{value:.3g}" for value in labelled])
    axes[1].set_xticks([], minor=True)
    axes[0].set_title(f"{study.attrs['balls']} balls per pour, {study.attrs['config_name']}")
    return axes
