"""The ``galton`` command: parses, loads and wires; it computes nothing itself."""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from . import __version__
from .config import DEVICES, INTEGRATORS, PRESETS, load_config, preset_path
from .io import locked_folder, settings_to_toml
from .errors import ConfigError
from .units import to_si

#: Map ensembles at most this many drops x rows keep their trajectories by default.
AUTO_TRAJECTORY_VALUES = 20_000_000


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr and exit status 2."""

    def error(self, message):
        sys.stderr.write(f"{self.prog}: error: {message} (see --help)\n")
        sys.exit(2)


def _add_source(parser):
    parser.add_argument("config", nargs="?", help="a TOML config file (see `galton preset njit-90`)")
    parser.add_argument("--preset", choices=PRESETS, help="a built-in board (default njit-90)")


def _source(args):
    if args.config and args.preset:
        raise ConfigError("config", args.config, "give a config file or --preset, not both")
    return args.config or args.preset


def _sweep_values(text, key="--sweep"):
    parts = text.split(":")
    if len(parts) != 3:
        raise ConfigError(key, text, "write START:STOP:STEP with units, e.g. 0.1in:0.9in:0.1in")
    start, stop, step = (to_si(key, part, "length") for part in parts)
    if step <= 0 or stop < start or start <= 0:
        raise ConfigError(key, text, "need 0 < START <= STOP and STEP > 0")
    count = int(np.floor((stop - start) / step + 1e-9)) + 1
    if count > 1000:
        raise ConfigError(key, text, f"{count} values; at most 1000")
    return start + step * np.arange(count)


def cmd_map(args):
    from . import report
    from .studies import c_sweep

    overrides = {f"map.{key}": getattr(args, key) for key in ("c", "drops", "seed") if getattr(args, key) is not None}
    config = load_config(_source(args), overrides)
    board, release, params = config.board, config.release, config.map
    analysis = _analysis_options(args, rows=True)
    _check_device_here(args, args.device, "--device")
    if args.sweep:
        from .map_model import check_kick

        c_values = _sweep_values(args.sweep)
        check_kick(c_values[-1], board, "--sweep")
        with _cluster(args) as client, locked_folder(args.out or f"out/map-{config.name}", "sweep") as out:
            started = time.perf_counter()
            sweep = c_sweep(board, release, c_values, params.drops, params.seed, client, args.device)
            report.write_sweep(sweep, out, wall_time=time.perf_counter() - started)
        print(f"c sweep: {len(sweep.c)} values x {params.drops} drops; "
              f"diffusive bound c = {sweep.attrs['c_bound_m'] / 0.0254:.4f} in; wrote {out}")
        return 0
    from .map_model import check_map_memory

    keep = {"yes": True, "no": False}.get(args.trajectories, params.drops * board.rows <= AUTO_TRAJECTORY_VALUES)
    check_map_memory(board, params, keep)
    with _cluster(args) as client, locked_folder(args.out or f"out/map-{config.name}", "map") as out:
        return _map_run(config, analysis, out, keep, args.tables, args.device, client)


def _map_run(config, analysis, out, keep, tables="auto", device="cpu", client=None):
    from . import io, report
    from .map_model import MapParams, run_map

    board, release, params = config.board, config.release, config.map
    started = time.perf_counter()
    ds = run_map(board, release, params, trajectories=keep, device=device, client=client)
    wall = time.perf_counter() - started
    ds.attrs.update({"config_toml": settings_to_toml(config.settings), "galton_version": __version__,
                     "software_versions": io.software_versions(), "config_name": config.name, "wall_time_s": wall,
                     "seed": params.seed})
    io.save_ensemble(ds, out / "ensemble.zarr")
    skipped = report.write_tables(ds, out, board, tables)
    if skipped:
        print(f"galton: exits.csv {skipped}", file=sys.stderr)
    summary = report.analyze_run(ds, out, board, **analysis, extra={"exits_csv": skipped} if skipped else None)
    if not keep:  # drop 0 alone, run again with its path: the same drop as in the ensemble
        sample = run_map(board, release, MapParams(params.c, 1, params.seed), trajectories=True)
        report.trajectory_figure(sample, board, out / "trajectory.png")
    fractions = ", ".join(f"{k} {v:.3f}" for k, v in summary["regime_fraction"].items())
    print(f"map: {params.drops} drops x {board.rows} rows in {wall:.2f} s; exit σ = {summary['exit_std_m'] * 100:.3f} cm; "
          f"{fractions}; wrote {out}")
    return 0


def cmd_run(args):
    if args.replay:
        return _replay(args)
    overrides = {f"dem.{key}": getattr(args, key) for key in ("drops", "seed", "integrator", "device")
                 if getattr(args, key) is not None}
    config = load_config(_source(args), overrides)
    analysis = _analysis_options(args)
    if args.batch_size < 1:
        raise ConfigError("--batch-size", args.batch_size, "must be positive")
    from .analysis.summary import check_bin_width
    from .dem.runner import check_ensemble_memory

    # a DEM drop exits between the walls: refused before the run, not after it
    check_bin_width(analysis["bin_width"], config.board.width - config.board.particle_diameter, "the board's width")
    check_ensemble_memory(config.dem_drops)
    _check_device_here(args, config.dem.device, "dem.device")
    with _cluster(args) as client, locked_folder(args.out or f"out/dem-{config.name}", "dem") as out:
        _warn_of_wall_pockets(config.board)  # once the request is accepted: a refusal stays one line
        return _dem_run(config, args, analysis, out, client)


def _warn_of_wall_pockets(board):
    """One line on stderr where a side wall and its outermost pins can hold a ball."""
    from .geometry import pocket_free_width, wall_pockets

    pockets = wall_pockets(board)
    if pockets:
        first = pockets[0]
        rows = "even" if first["parity"] == 0 else "odd"
        width = pocket_free_width(board)
        cure = (f"a board.width of {width * 100:.5g} cm or board.wall_pins = true avoids it" if width
                else "board.wall_pins = true avoids it")
        print(f"galton: warning: board.width = {board.width * 100:.5g} cm: the outermost pins of {rows} rows stand "
              f"{first['distance'] * 1e3:.4g} mm from the {'walls' if len(pockets) > 1 else first['wall'] + ' wall'}, "
              f"a {first['gap'] * 1e3:.3g} mm gap narrower than the ball ({board.particle_diameter * 1e3:.4g} mm), "
              f"where a ball can come to rest against the wall; {cure}", file=sys.stderr)


def _replay(args):
    import tempfile

    from .io import open_finished_run
    from .replay import replay

    given = [flag for flag, value in (("CONFIG", args.config), ("--preset", args.preset), ("--drops", args.drops),
                                      ("--seed", args.seed), ("--integrator", args.integrator),
                                      ("--device", args.device), ("--scheduler", args.scheduler),
                                      ("--workers", args.workers),
                                      ("--resume", args.resume)) if value]
    if given:
        raise ConfigError("--replay", args.replay, f"replays the run's own record; {given[0]} cannot be given with it")
    folder = Path(args.replay)
    original = open_finished_run(folder, "--replay")
    with tempfile.TemporaryDirectory(prefix="galton-replay-") as scratch:
        with locked_folder(args.out or Path(scratch) / "replay", original.attrs["model"]) as out:
            if (out / "ensemble.zarr").exists():
                raise ConfigError("--out", str(out), "holds a run already; choose a new --out for the replay")
            print(f"replaying {folder} into {out}", file=sys.stderr)
            result = replay(original, out, progress=not args.no_progress)
    for name, (recorded, now) in result["versions"].items():
        print(f"note: {name} {recorded or 'not recorded'} then, {now} now", file=sys.stderr)
    what = f"{result['model']} run of {result['drops']} drops, seed {result['seed']}"
    if result["identical"]:
        print(f"replay of {folder}: bit-identical ({what}: every per-drop result and history)")
        return 0
    listed = "; ".join(f"{name} in {entry['drops']} drops (largest difference {entry['largest']:.3g})"
                       for name, entry in result["differences"].items())
    print(f"replay of {folder}: NOT identical ({what}): {listed}")
    return 1


def _dem_run(config, args, analysis, out, client=None):
    from . import report
    from .dem.runner import RunInterrupted, run_dem

    store = out / "ensemble.zarr"
    if store.exists() and not args.resume:
        raise ConfigError("--out", str(out), "holds a run already; add --resume to complete it, or choose a new --out")
    if args.resume and not store.exists():
        print(f"galton: {out} holds no run to resume; starting a new one", file=sys.stderr)
    elif args.resume:
        from .dem.runner import check_resumable

        check_resumable(config, store, args.batch_size)  # refused before the banner, on one line
    print(f"DEM: {config.dem_drops} drops on {config.name}, dt = {config.dem.time_step:.3g} s "
          f"(t_c / {config.dem.collision_time / config.dem.time_step:.1f}); writing {out}", file=sys.stderr)
    try:
        ds = run_dem(config, store=store, resume=args.resume, batch_size=args.batch_size,
                     progress=not args.no_progress, client=client)
    except RunInterrupted as stop:
        sys.stderr.write(f"galton: {stop}\n")
        return 130
    try:
        report.write_tables(ds, out, config.board)
        summary = report.analyze_run(ds, out, config.board, **analysis)
    except KeyboardInterrupt:
        sys.stderr.write(f"galton: interrupted during the analysis; every drop is saved in {out}: "
                         f"`galton analyze {out}` finishes it\n")
        return 130
    stuck = _where_stuck(summary, config.dem.time_limit)
    if "residence_time_mean_s" not in summary:
        print(f"DEM: {summary['exited']} of {summary['drops']} drops exited before the time limit "
              f"({config.dem.time_limit:g} s), too few to analyse{stuck}; wrote {out}")
        return 0
    print(f"DEM: {summary['exited']} of {summary['drops']} drops exited{stuck}; residence "
          f"{summary['residence_time_mean_s']:.3g} s; exit σ = {summary['exit_std_m'] * 100:.3g} cm; wrote {out}")
    return 0


def _where_stuck(summary, time_limit):
    """Where the drops still on the board stopped, for the run's last line ('' if none)."""
    where = summary.get("not_exited_where")
    if not where:
        return ""
    said = ", ".join(f"{count} {name.replace('_', ' ')}" for name, count in where.items() if count)
    return (f" ({summary['drops'] - summary['exited']} still on the board at the {time_limit:g} s limit: {said}; "
            "the analyses use the exited drops)")


def cmd_analyze(args):
    from . import report
    from .config import config_from_toml

    folder = Path(args.run_dir)
    ds = _open_run(folder)
    config = config_from_toml(ds.attrs["config_toml"])
    options = _analysis_options(args, rows=ds.attrs["model"] == "map")
    with locked_folder(folder, key="RUN_DIR"):
        summary = report.analyze_run(ds, folder, config.board, **options)
    keys = [k for k in ("D_msd_m2_s", "D_vacf_m2_s", "D_radial_m2_s", "D_variance_m2_s", "D_msd_m2_row") if summary.get(k)]
    print(", ".join(f"{k} = {summary[k]:.4g}" for k in keys) + f"; wrote {folder / 'summary.json'}")
    return 0


def cmd_export(args):
    from . import report
    from .config import config_from_toml

    folder = Path(args.run_dir)
    ds = _open_run(folder)
    if ds.attrs["model"] == "map" and "trajectory" not in ds:
        raise ConfigError("RUN_DIR", str(folder), "this map run kept no trajectories (run it with --trajectories yes)")
    board = config_from_toml(ds.attrs["config_toml"]).board
    out = Path(args.out or folder)
    report.export_drops(ds, out, board, args.drop, vtk_name=args.vtk)
    print(f"wrote {', '.join(f'trajectory_{d}.csv' for d in args.drop)} and {args.vtk} into {out}")
    return 0


def _open_run(folder):
    from .io import open_finished_run

    return open_finished_run(folder)


def _analysis_options(args, rows=False):
    unit = None if rows else "time"
    options = {"fit_window": _window(getattr(args, "fit_window", None), "--fit-window", unit),
               "convention": getattr(args, "convention", "standard"),
               "bin_width": None if getattr(args, "bin_width", None) is None else to_si("--bin-width", args.bin_width,
                                                                                         "length")}
    if getattr(args, "vacf_cutoff", None) is not None:
        options["vacf_cutoff"] = _positive_option("--vacf-cutoff", args.vacf_cutoff, "time")
    if getattr(args, "residence_time", None) is not None:
        options["residence_time"] = _positive_option("--residence-time", args.residence_time, "time")
    if options["bin_width"] is not None:
        options["bin_width"] = _positive_option("--bin-width", args.bin_width, "length")
    return options


def _positive_option(key, text, kind):
    value = to_si(key, text, kind)
    if not np.isfinite(value) or value <= 0:
        raise ConfigError(key, text, "must be a finite, positive quantity")
    return value


def _window(text, key, kind_unit):
    if text is None:
        return None
    parts = text.split(":")
    if len(parts) != 2:
        raise ConfigError(key, text, "write START:END, e.g. 0.5s:2s")
    if kind_unit is None:
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise ConfigError(key, text, "START and END must be numbers of rows") from None
    else:
        values = [to_si(key, p, kind_unit) for p in parts]  # says what is wrong: a missing unit, ...
    if not 0 <= values[0] < values[1]:
        raise ConfigError(key, text, "need 0 <= START < END")
    return tuple(values)


def cmd_study_sensitivity(args):
    from . import report
    from .studies.sensitivity import check_study, run_sensitivity

    source, factors, overrides, out = _study_inputs(args, "sensitivity")
    samples = args.samples or (10 if args.method == "morris" else 16)
    check_study(source, factors, args.method, samples, args.drops, overrides)
    with _cluster(args) as client, locked_folder(out, "sensitivity"):
        started = time.perf_counter()
        indices = run_sensitivity(source, factors, args.method, samples, args.drops, args.seed, overrides, folder=out,
                                  progress=not args.no_progress, client=client)
        summary = report.write_sensitivity(indices, out, time.perf_counter() - started, args.drops)
    for name, entry in summary["indices"].items():
        print(f"{name}: " + " > ".join(entry["ranking"]))
    print(f"{summary['points']} ensembles of {args.drops} drops; wrote {out}")
    return 0


def cmd_study_height(args):
    from . import report
    from .studies.height import height_study, parse_heights

    multiples = parse_heights(args.heights)
    overrides = _settings(args.set)
    if args.c is not None:
        overrides["map.c"] = args.c
    source = _source(args)
    config = load_config(source, overrides)
    drops = args.drops or (config.dem_drops if args.model == "dem" else config.map.drops)
    if drops < 8:
        raise ConfigError("--drops", drops, "at least 8 drops per height are needed for σ and its interval")
    from .studies.height import height_configs

    height_configs(source, multiples, overrides)  # every height's board checked before anything is made
    with _cluster(args) as client, locked_folder(args.out or f"out/height-{args.model}-{config.name}", "height") as out:
        started = time.perf_counter()
        study = height_study(source, args.model, multiples, drops, args.seed, overrides, folder=out,
                             progress=not args.no_progress, client=client)
        summary = report.write_height(study, out, time.perf_counter() - started)
    unit = "cm²/row" if args.model == "map" else "cm²/s"
    for entry in summary["heights"]:
        print(f"{entry['multiple']}h ({entry['rows']} rows): σ = {entry['exit_std'] * 100:.4g} cm, "
              f"σ²/H = {entry['sigma2_per_height'] * 100:.4g} cm [{entry['sigma2_per_height_low'] * 100:.4g}, "
              f"{entry['sigma2_per_height_high'] * 100:.4g}], D = {entry['diffusion'] * 1e4:.4g} {unit}"
              + (f"; {entry['drops_touching_walls']} drops touched a side wall" if entry["drops_touching_walls"] else ""))
    verdict = "constant within its errors: diffusive" if summary["diffusive"] else \
        "NOT constant within its errors: the transport is not diffusive here"
    print(f"σ²/H is {verdict} (χ² test p = {summary['flat_p_value']:.3g}); wrote {out}")
    return 0


def cmd_study_convergence(args):
    from . import report
    from .studies.convergence import convergence, ergodicity_of_run

    folder = Path(args.run_dir)
    ds = _open_run(folder)
    with locked_folder(args.out or f"out/convergence-{folder.name}", "convergence") as out:
        try:
            study = convergence(ds, args.seed)
            ergodic = ergodicity_of_run(ds, args.seed)
        except ValueError as exc:
            raise ConfigError("RUN_DIR", str(folder), str(exc)) from None
        summary = report.write_convergence(study, ergodic, out, folder)
    last = summary["subsets"][-1]
    print(f"{len(summary['subsets'])} nested subsets up to {last['drops']} drops: σ = {last['exit_std'] * 100:.4g} cm "
          f"[{last['exit_std_low'] * 100:.4g}, {last['exit_std_high'] * 100:.4g}]")
    if ergodic is not None:
        print(f"ergodicity: D time-averaged / D ensemble = {ergodic.ratio:.3f} ± {ergodic.ratio_stderr:.3f}")
    print(f"wrote {out}")
    return 0


def cmd_study_reference(args):
    from .studies.reference import run_reference

    from .studies.reference import DEM_PRESETS

    overrides = _settings(args.set)
    for preset in DEM_PRESETS:
        load_config(preset, overrides)  # checked before anything is made
    if args.experiment:
        from .measured import load_measured

        load_measured(args.experiment)
    for flag, value in (("--drops", args.drops), ("--map-drops", args.map_drops)):
        if value < 10:
            raise ConfigError(flag, value, "at least 10 drops are needed for every part")
    out = Path(args.out)
    with locked_folder(out, "reference"):
        started = time.perf_counter()
        outcome = run_reference(out, main, args.drops, args.map_drops, args.seed, overrides,
                                say=lambda line: print(line, flush=True),
                                experiment=Path(args.experiment).resolve() if args.experiment else None)
    if "failed" in outcome:
        print(f"galton: error: the part {outcome['failed']['part']} failed; fix it and run the same command "
              "again: the finished parts are reused", file=sys.stderr)
        return 2
    reused = sum(1 for entry in outcome.values() if entry["reused"])
    print(f"reference study: {len(outcome)} parts ({reused} reused) in {time.perf_counter() - started:.0f} s; "
          f"open {out / 'report' / 'report.html'}")
    return 0


def cmd_calibrate_dem(args):
    from . import report
    from .measured import load_measured
    from .studies.calibration import calibrate_dem, check_calibration

    from .measured import CALIBRATED

    info, measurements = load_measured(args.measured)
    names = [m.name for m in measurements]
    if args.fit:
        wanted = [name.strip() for name in args.fit.split(",") if name.strip()]
        for name in wanted:
            if name not in names:
                raise ConfigError("--fit", args.fit, f"'{name}' is not in {args.measured}; it has {', '.join(names)}")
    else:
        wanted = [name for name in names if name in CALIBRATED]
    left = [name for name in names if name not in wanted]
    measurements = [m for m in measurements if m.name in wanted]
    source, factors, overrides, out = _study_inputs(args, "calibrate")
    confirm = args.confirm_drops or 4 * args.drops
    check_calibration(source, factors, measurements, args.trials, args.drops, overrides, confirm)
    with _cluster(args) as client, locked_folder(out, "calibration"):
        started = time.perf_counter()
        result = calibrate_dem(source, factors, measurements, args.trials, args.drops, args.seed, overrides,
                               folder=out, progress=not args.no_progress, client=client, confirm_drops=confirm)
        report.write_calibration(result, out, time.perf_counter() - started, info)
    for line in calibration_lines(result):
        print(line)
    if left:
        print(f"not fitted: {', '.join(left)}; `galton predict {out} --measured {args.measured}` judges them")
    print(f"wrote {out}; `galton predict {out}` runs the posterior through the model")
    return 0


def calibration_lines(result):
    """What a calibration found, as lines for a terminal."""
    lines = ["estimate (the posterior's densest sample) and central credible intervals:"]
    for key, value in result["best"].items():
        narrow, wide = result["intervals"][key], result["intervals_95"][key]
        note = ""
        if wide["unconstrained"]:
            note = "; not constrained by these data on its own"
        if wide["pushed"]:
            note += (f"; the posterior piles against the range's {wide['pushed']} end: the data favour values there "
                     "or beyond (widen the range, unless that end is a physical limit)")
        lines.append(f"  {key} = {value:.4g} (median {result['median'][key]:.4g}; 68 % {narrow['low']:.4g} to "
                     f"{narrow['high']:.4g}; 95 % {wide['low']:.4g} to {wide['high']:.4g}{note})")
    for direction in result["directions"]:
        lines.append(f"  {direction['text']}")
    confirmation = result["confirmation"]
    lines.append(f"confirmation run at the estimate ({confirmation['drops']} drops):")
    for name, entry in result["quantities"].items():
        given = "" if entry["uncertainty_given"] else " (no uncertainty given: the trials' statistical error used)"
        unit, scale = _display(name)
        lines.append(f"  {name}: measured {entry['measured'] * scale:.4g} ± {entry['uncertainty_used'] * scale:.2g} "
                     f"{unit}{given}, simulated {entry['simulated'] * scale:.4g} ± "
                     f"{entry['simulated_stderr'] * scale:.2g} {unit} ({entry['residual_sigma']:+.2f} σ; emulator "
                     f"{entry['emulated'] * scale:.4g})")
    lines.append(f"χ² = {confirmation['chi2']:.3g} over {result['quantities_fitted']} quantities; "
                 f"{len(result['trials'])} trials; MCMC acceptance {result['mcmc']['acceptance']:.2f}")
    for group in result["degenerate"]:
        lines.append(f"warning: {' and '.join(group['factors'])}: {group['reason']}")
    return lines


def _display(name):
    """(display unit, scale from SI) of a measured or predicted quantity: cm and seconds."""
    from .analysis.estimates import QUANTITIES

    _, _, unit, scale = QUANTITIES.get(name, (name, "", "SI", 1.0))
    return unit, scale


def cmd_predict(args):
    import xarray as xr

    from . import report
    from .measured import load_measured
    from .studies.prediction import draw_points, judge, point_settings, predict

    folder = Path(args.calibration_dir)
    plan_path, posterior_path = folder / "plan.json", folder / "posterior.nc"
    if not plan_path.is_file() or not posterior_path.is_file():
        raise ConfigError("CALIBRATION_DIR", str(folder), "holds no finished `galton calibrate dem` (no plan.json "
                          "and posterior.nc)")
    from .io import read_summary

    plan = read_summary(plan_path)
    if args.config or args.preset:
        source, overrides = _source(args), _settings(args.set)
    else:
        source = plan["source"]
        source = None if source == "None" else source
        overrides = {**plan["overrides"], **_settings(args.set)}
    config = load_config(source, overrides)
    if args.samples < 2:
        raise ConfigError("--samples", args.samples, "at least 2 posterior draws are needed for an interval")
    if args.drops < 8:
        raise ConfigError("--drops", args.drops, "at least 8 drops per draw are needed")
    measurements = load_measured(args.measured)[1] if args.measured else []
    with xr.open_dataset(posterior_path) as posterior:
        samples = posterior.samples.values
        factors = list(zip(posterior.factor.values.tolist(), posterior.factor_unit.values.tolist()))
    points = draw_points(samples, args.samples, args.seed)
    load_config(source, {**overrides, **point_settings(factors, points[0])})  # checked before anything is made
    with _cluster(args) as client, locked_folder(args.out or f"out/predict-{config.name}", "prediction") as out:
        started = time.perf_counter()
        prediction = predict(source, factors, points, args.drops, args.seed, overrides, folder=out,
                             progress=not args.no_progress, client=client)
        verdicts = judge(prediction, measurements)
        report.write_prediction(prediction, verdicts, out, time.perf_counter() - started, folder, config.name)
    print(f"predictions for {config.name} from {args.samples} posterior draws x {args.drops} drops "
          "(median, 68 % and 95 % intervals; s.d. from the parameters / from the finite ensemble):")
    for name, entry in prediction["quantities"].items():
        if entry["median"] is None:
            continue
        unit, k = _display(name)
        line = (f"  {name}: {entry['median'] * k:.4g} [{entry['low68'] * k:.4g}, {entry['high68'] * k:.4g}] "
                f"[{entry['low95'] * k:.4g}, {entry['high95'] * k:.4g}] {unit}; sd {entry['parameter_sd'] * k:.2g} / "
                f"{entry['ensemble_stderr'] * k:.2g}")
        if name in verdicts:
            v = verdicts[name]
            line += (f"; measured {v['measured'] * k:.4g}: z = {v['z']:+.2f}, "
                     f"{'inside' if v['inside95'] else 'OUTSIDE'}")
        print(line)
    print(f"wrote {out}")
    return 0


def cmd_compare(args):
    from .compare import as_text, comparison, measured_column, run_column, write_comparison

    columns = [run_column(folder) for folder in args.run_dir]
    if args.experiment:
        columns.append(measured_column(args.experiment))
    table = comparison(columns, args.reference)
    with locked_folder(args.out, "comparison") as out:
        write_comparison(table, out)
    print(as_text(table))
    print(f"95 % intervals in brackets; differences against {table['reference']}; wrote {out}")
    return 0


def cmd_report(args):
    from .html_report import build_report
    from .io import write_text_atomic

    folders = [Path(folder) for folder in args.folders]
    text = build_report(folders, args.title)
    out = Path(args.out)
    if out.is_dir():
        raise ConfigError("--out", str(out), "is a folder; give the report's file name, e.g. report.html")
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out, text)
    print(f"report of {len(folders)} folders: wrote {out} ({len(text) / 1e6:.2g} MB, self-contained)")
    return 0


def cmd_calibrate_map(args):
    from . import report
    from .config import config_from_toml
    from .studies.map_calibration import calibrate_map, target_from_summary

    given = [flag for flag, value in (("--target", args.target), ("--slope", args.slope), ("--sigma", args.sigma))
             if value]
    if len(given) != 1:
        raise ConfigError("--target", None, "give one of --target RUN_DIR, --slope AREA or --sigma LENGTH")
    if args.target:
        if args.config or args.preset:
            raise ConfigError("--target", args.target, "the map runs on the target run's own board; "
                              "give no config with it")
        folder = Path(args.target)
        ds = _open_run(folder)
        config = config_from_toml(ds.attrs["config_toml"], name=folder.name)
        from .io import read_summary

        quantity = args.quantity
        target, target_error = target_from_summary(read_summary(folder / "summary.json"), quantity)
        source = f"{quantity} of the run in {folder}"
    else:
        config = load_config(_source(args))
        quantity = "slope" if args.slope else "sigma"
        text = args.slope or args.sigma
        target = _positive_option(given[0], text, "area" if args.slope else "length")
        target_error = 0.0
        source = f"{given[0]} {text}"
    from .map_model import check_kick

    c_values = _sweep_values(args.range, "--range")
    check_kick(c_values[-1], config.board, "--range")
    if args.drops < 8:
        raise ConfigError("--drops", args.drops, "at least 8 drops per c are needed")
    with _cluster(args) as client, locked_folder(args.out or f"out/calibrate-map-{config.name}",
                                                 "map-calibration") as out:
        started = time.perf_counter()
        sweep, result = calibrate_map(config.board, config.release, c_values, target, target_error, quantity,
                                      args.drops, args.seed, client)
        report.write_map_calibration(sweep, result, out, time.perf_counter() - started, source)
    for warning in result["warnings"]:
        print(f"warning: {warning}", file=sys.stderr)
    if result["chosen"] is not None:
        print(f"c = {result['c_m'] / 0.0254:.4g} in (95 % interval {result['c_low95_m'] / 0.0254:.4g} to "
              f"{result['c_high95_m'] / 0.0254:.4g} in; {result['reason']}); wrote {out}")
    else:
        print(f"no matching c; closest c = {result['c_m'] / 0.0254:.4g} in; wrote {out}")
    return 0


def _settings(pairs):
    """``--set KEY=VALUE`` pairs as overrides (see :func:`galton.config.parse_overrides`)."""
    from .config import parse_overrides

    return parse_overrides(pairs)


def _cluster(args):
    """The Dask client the command's --scheduler or --workers asks for (None: embedded)."""
    from .cluster import dask_client

    return dask_client(args.scheduler, args.workers)


def _check_device_here(args, device, key):
    """Refuse a GPU run before anything is made where no GPU is usable, unless the work goes to a
    cluster (whose workers' GPUs count, and are checked where they run)."""
    if device == "gpu" and args.scheduler is None and args.workers is None:
        from .resources import check_gpu

        check_gpu(key)


def _add_cluster_options(p):
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing dask.distributed cluster, e.g. "
                   "tcp://head:8786 (workers need galton installed, no shared storage: this process writes)")
    p.add_argument("--workers", type=int, metavar="N", help="start a local Dask cluster of N worker processes for "
                   "this command (default: neither, the embedded runner)")


def cmd_preset(args):
    path = preset_path(args.name)
    if args.copy:
        if Path(args.copy).exists() and not args.force:
            raise ConfigError("--copy", args.copy, "exists already; add --force to replace it")
        from .io import write_text_atomic

        write_text_atomic(args.copy, path.read_text())
        print(f"wrote {args.copy}; edit it and pass it to `galton run {args.copy}`")
    else:
        sys.stdout.write(path.read_text())
    return 0


def cmd_pins(args):
    from . import io

    config = load_config(_source(args))
    io.write_pins_csv(config.board, args.out)
    print(f"{len(config.board.pin_positions())} pins written to {args.out}")
    return 0


def _add_analysis_options(parser):
    parser.add_argument("--fit-window", metavar="START:END",
                        help="MSD fit window with units (DEM, e.g. 0.5s:2s) or in rows (map, e.g. 20:50); "
                        "default 20%%-50%% of the median trajectory duration")
    parser.add_argument("--vacf-cutoff", metavar="TIME",
                        help="Green-Kubo integration limit, e.g. 0.05s (default: where the VACF reaches its noise)")
    parser.add_argument("--convention", choices=("standard", "reference"), default="standard",
                        help="reference: the reference study's 3-D factors (MSD/6t, VACF/3) and sqrt(H/2g)")
    parser.add_argument("--bin-width", metavar="LENGTH", help="exit histogram bin width, e.g. 0.5cm")


def _add_study_options(parser, name, unit):
    """The options every study of DEM ensembles takes."""
    _add_source(parser)
    parser.add_argument("--vary", action="append", required=True, metavar="KEY=LO:HI",
                        help="a parameter and its range, e.g. back_plate.friction=0.1:0.6 or "
                        "pins.rolling_viscosity=0s/m:1s/m (repeat for each)")
    parser.add_argument("--drops", type=int, default=100, help="drops per ensemble (default 100)")
    parser.add_argument("--seed", type=int, default=0, help=f"seed of every ensemble and of the {unit} sampler")
    parser.add_argument("--set", action="append", metavar="KEY=VALUE",
                        help=f"a config override for every {unit}, e.g. board.rows=30 (repeat)")
    parser.add_argument("--out", help=f"output folder (default out/{name}-NAME)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _study_inputs(args, name):
    """(source, factors, overrides, output folder) of a study command, all checked."""
    from .studies.factors import parse_factor

    factors = [parse_factor(text) for text in args.vary]
    overrides = _settings(args.set)
    source = _source(args)
    config = load_config(source, overrides)
    return source, factors, overrides, Path(args.out or f"out/{name}-{config.name}")


def build_parser():
    parser = _Parser(prog="galton", description="Simulate particles falling through a lattice of pins "
                     "(a Galton board) by DEM or by a nonlinear map, and measure how they spread.")
    parser.add_argument("--version", action="version", version=f"galton {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = commands.add_parser("map", help="run the nonlinear map model (or a c sweep)",
                            description="Run a map-model ensemble on a board and write summary.json, exits.csv, "
                            "ensemble.zarr, exit_histogram.png, radial.png and trajectory.png into --out; "
                            "with --sweep, a c sweep into summary.json, sweep.nc and sweep.png.")
    _add_source(p)
    p.add_argument("--c", help="kick amplitude with a unit, e.g. 0.3in (overrides map.c)")
    p.add_argument("--drops", type=int, help="number of drops (overrides map.drops)")
    p.add_argument("--seed", type=int, help="random seed (overrides map.seed)")
    p.add_argument("--out", help="output folder (default out/map-NAME)")
    p.add_argument("--sweep", metavar="START:STOP:STEP", help="sweep c, e.g. 0.1in:0.9in:0.1in")
    p.add_argument("--trajectories", choices=("auto", "yes", "no"), default="auto",
                   help="keep row-by-row trajectories (auto: when drops x rows <= 2e7)")
    p.add_argument("--tables", choices=("auto", "yes", "no"), default="auto",
                   help="write exits.csv (auto: up to 100000 drops; ensemble.zarr always holds the numbers)")
    p.add_argument("--fit-window", metavar="START:END", help="MSD fit window in rows, e.g. 20:50")
    p.add_argument("--residence-time", metavar="TIME", help="a residence time (e.g. 6.7s) to report D in m²/s")
    p.add_argument("--bin-width", metavar="LENGTH", help="exit histogram bin width, e.g. 0.5cm")
    p.add_argument("--convention", choices=("standard", "reference"), default="standard",
                   help="reference: the reference study's 3-D factors (MSD/6t, VACF/3)")
    p.add_argument("--device", choices=DEVICES, default="cpu",
                   help="gpu: an NVIDIA GPU, one thread per drop (pip install galton[gpu]); default cpu")
    _add_cluster_options(p)
    p.set_defaults(func=cmd_map)

    p = commands.add_parser("run", help="run the DEM model (the main job)",
                            description="Run a DEM ensemble and write into --out: ensemble.zarr (every drop's "
                            "result and sampled history, streamed as drops finish), summary.json, exits.csv, "
                            "trajectory_0.csv, board.vtu (ParaView) and the figures trajectory.png, "
                            "exit_histogram.png, msd.png, vacf.png and radial.png. Ctrl-C stops after the batch "
                            "in flight, keeping every finished drop; --resume completes the run.")
    _add_source(p)
    p.add_argument("--drops", type=int, help="number of drops (overrides dem.drops; njit-90: 1500)")
    p.add_argument("--seed", type=int, help="random seed (overrides dem.seed)")
    p.add_argument("--integrator", choices=INTEGRATORS,
                   help="hybrid: jump each free flight to its next contact, found exactly, and step only through "
                   "contacts; fixed: a time step throughout (overrides dem.integrator)")
    p.add_argument("--out", help="output folder (default out/dem-NAME)")
    p.add_argument("--resume", action="store_true", help="complete an interrupted run in --out")
    p.add_argument("--replay", metavar="RUN_DIR", help="run a finished DEM or map run again from its own record "
                   "(config, drops, seed, batch size) and say whether the result is bit-identical (exit status 0) "
                   "or not (1, with what differs); notes software versions that differ from the recorded ones. "
                   "The replay is kept only with --out")
    p.add_argument("--batch-size", type=int, default=50, help="drops per parallel batch (default 50)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_analysis_options(p)
    p.add_argument("--device", choices=DEVICES, help="gpu: an NVIDIA GPU, one thread per drop "
                   "(pip install galton[gpu]); overrides dem.device")
    _add_cluster_options(p)
    p.set_defaults(func=cmd_run)

    p = commands.add_parser("analyze", help="analyse a saved run (DEM or map) into numbers and figures",
                            description="Analyse RUN_DIR/ensemble.zarr: D by MSD, VACF (Green-Kubo), radial "
                            "dispersion and exit variance, correlation time, mean velocities and residence time "
                            "with confidence intervals, exit distribution and normality. Rewrites "
                            "RUN_DIR/summary.json and writes msd.png, vacf.png, radial.png, exit_histogram.png.")
    p.add_argument("run_dir", metavar="RUN_DIR", help="a folder written by `galton run` or `galton map`")
    _add_analysis_options(p)
    p.add_argument("--residence-time", metavar="TIME", help="map runs: a residence time (e.g. 6.7s) for D in m²/s")
    p.set_defaults(func=cmd_analyze)

    p = commands.add_parser("export", help="export chosen drops' trajectories as CSV and VTK (ParaView)",
                            description="Write RUN_DIR/trajectory_N.csv for each --drop N (DEM: t, position, "
                            "velocity, ω; map: x by row) and a .vtu file (VTK, binary) with the pins and those trajectories.")
    p.add_argument("run_dir", metavar="RUN_DIR", help="a folder written by `galton run` or `galton map`")
    p.add_argument("--drop", type=int, action="append", required=True, metavar="N",
                   help="drop index to export (repeat for several)")
    p.add_argument("--vtk", default="trajectories.vtu", help="VTK file name (default trajectories.vtu)")
    p.add_argument("--out", help="folder to write into (default RUN_DIR)")
    p.set_defaults(func=cmd_export)

    study = commands.add_parser("study", help="studies made of many ensembles",
                                description="Studies made of many ensembles (SPEC §5).")
    studies = study.add_subparsers(dest="study", required=True, parser_class=_Parser)
    p = studies.add_parser("sensitivity", help="global sensitivity of the DEM to uncertain parameters (SALib)",
                           description="Rank uncertain parameters by their effect on the DEM's residence time, "
                           "V_y, exit σ, D (exit variance) and radial slope: Morris screening (μ*, σ) or Sobol' "
                           "indices (S1, ST) from SALib, each with a 95 %% interval. One ensemble of --drops drops "
                           "per sample point, all with one seed. Writes sensitivity.json, sensitivity.nc, "
                           "evaluations.csv and sensitivity.png into --out; an interrupted study resumes from "
                           "the points it finished (same command).")
    _add_study_options(p, "sensitivity", "point")
    p.add_argument("--method", choices=("morris", "sobol"), default="morris")
    p.add_argument("--samples", type=int, help="Morris trajectories (default 10) or Sobol' base sample, a "
                   "power of two (default 16)")
    _add_cluster_options(p)
    p.set_defaults(func=cmd_study_sensitivity)

    p = studies.add_parser("height", help="the board at 1h, 2h, ... rows: does σ² grow as H?",
                           description="Run one ensemble per board height (multiples of the base board's rows; "
                           "the width grows as sqrt(multiple) so the walls stay as far from the spread) and report "
                           "per height σ, σ²/H and D (exit variance) with bootstrap 95 %% intervals, the drops "
                           "that touched a side wall (DEM), and whether σ²/H is constant within its errors (χ² "
                           "test; diffusive transport) or not (trapped or drifting). Writes height.json, "
                           "height.nc and height.png into --out; each height is saved as it finishes and reused "
                           "when the same study is run again.")
    _add_source(p)
    p.add_argument("--model", choices=("map", "dem"), default="map")
    p.add_argument("--heights", default="1:6", help="multiples of the base rows: LOW:HIGH or a list (default 1:6)")
    p.add_argument("--c", help="map kick amplitude with a unit (overrides map.c)")
    p.add_argument("--drops", type=int, help="drops per height (default the config's map.drops or dem.drops)")
    p.add_argument("--seed", type=int, default=0, help="seed of every height")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="a config override, e.g. board.rows=20")
    p.add_argument("--out", help="output folder (default out/height-MODEL-NAME)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_cluster_options(p)
    p.set_defaults(func=cmd_study_height)

    p = studies.add_parser("convergence", help="how a finished run's answers settle with the number of drops",
                           description="Read a finished run (simulating nothing) and compute σ, D by every route "
                           "it supports and the residence time on nested subsets of its first 10, 20, 50, ... "
                           "drops, with 95 %% bands (bootstrap for σ and the residence time, the analyses' own "
                           "errors for D); for DEM runs also the ergodicity test: the time-origin-averaged MSD "
                           "of single trajectories against the ensemble MSD from release, and the ratio of their "
                           "D. Writes convergence.json, convergence.nc, convergence.png and ergodicity.png.")
    p.add_argument("run_dir", metavar="RUN_DIR", help="a folder written by `galton run` or `galton map`")
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstraps")
    p.add_argument("--out", help="output folder (default out/convergence-RUN)")
    p.set_defaults(func=cmd_study_convergence)

    p = studies.add_parser("reference", help="the whole reference study, ending in an HTML report",
                           description="Run the reference study: both DEM presets (njit-90, njit-70), the map c "
                           "sweep, the height study (map at 1h-6h, DEM at 1h and 2h), the convergence and "
                           "ergodicity study of each DEM run, the map's c calibrated to each DEM run with a map run "
                           "at that c, the comparison table and the report, each part in its own folder under "
                           "--out. Run again, it reuses every finished part whose command and config are "
                           "unchanged, and redoes the others.")
    p.add_argument("--out", default="out/reference", help="study folder (default out/reference)")
    p.add_argument("--drops", type=int, default=1500, help="drops per DEM ensemble (default 1500)")
    p.add_argument("--map-drops", type=int, default=10000, help="drops per map ensemble (default 10000)")
    p.add_argument("--seed", type=int, default=0, help="seed of every part")
    p.add_argument("--experiment", metavar="MEASURED.toml", help="measured values for the comparison table, e.g. "
                   "docs/measured-oshman-2002.toml (the reference study's Table 4.9)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="a config override for both presets, "
                   "e.g. board.rows=30 (repeat)")
    p.set_defaults(func=cmd_study_reference)

    calibrate = commands.add_parser("calibrate", help="fit model parameters to measurements",
                                    description="Fit model parameters to measured values.")
    calibrations = calibrate.add_subparsers(dest="model", required=True, parser_class=_Parser)
    p = calibrations.add_parser("dem", help="the posterior of DEM parameters given measured quantities",
                                description="The posterior of the --vary parameters (uniform over their ranges) "
                                "given the quantities in --measured (residence time, V_y, exit σ, D, radial slope; "
                                "see docs/measured-oshman-2002.toml): Gaussian-process emulators of each quantity "
                                "fitted to --trials DEM ensembles of --drops drops, placed in waves (a Latin "
                                "hypercube, then inside the posterior), and sampled by MCMC. Prints the estimate, "
                                "68 %% and 95 %% credible intervals, the combinations the data fix and the directions "
                                "they leave free, and the residuals of a confirmation run at the estimate. Writes "
                                "calibration.json, trials.csv, posterior.nc and calibration.png (a corner plot) into "
                                "--out; an interrupted calibration resumes (same command), and a larger --trials "
                                "continues one.")
    _add_study_options(p, "calibrate", "trial")
    p.add_argument("--measured", required=True, metavar="MEASURED.toml", help="measured values with units")
    p.add_argument("--trials", type=int, default=40, help="DEM ensembles in the design (default 40)")
    p.add_argument("--fit", metavar="NAME,...", help="the measured quantities to fit (default every one in "
                   "--measured that a calibration can fit; the others are for `galton predict` to judge)")
    p.add_argument("--confirm-drops", type=int, help="drops of the confirmation run at the estimate "
                   "(default 4 x --drops)")
    _add_cluster_options(p)
    p.set_defaults(func=cmd_calibrate_dem)

    p = commands.add_parser("predict", help="what a calibration predicts, with intervals",
                            description="Run posterior draws of a finished `galton calibrate dem` through the DEM, "
                            "with histories, on its own board or another (CONFIG or --preset, with --set), and "
                            "report each quantity (V_x, V_y, residence time, exit σ, radial slope, D by MSD, VACF, "
                            "radial method and exit variance) and the exit histogram with 68 %% and 95 %% "
                            "intervals; with --measured, each measured quantity against its prediction. Writes "
                            "prediction.json and prediction.png into --out; an interrupted prediction resumes.")
    p.add_argument("calibration_dir", metavar="CALIBRATION_DIR", help="a finished calibration's folder")
    _add_source(p)
    p.add_argument("--samples", type=int, default=20, help="posterior draws (default 20)")
    p.add_argument("--drops", type=int, default=200, help="drops per draw (default 200)")
    p.add_argument("--seed", type=int, default=0, help="seed of the draws' choice and of every ensemble")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="a config override, e.g. board.rows=200")
    p.add_argument("--measured", metavar="MEASURED.toml", help="measured values to judge the predictions against")
    p.add_argument("--out", help="output folder (default out/predict-NAME)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_cluster_options(p)
    p.set_defaults(func=cmd_predict)

    p = commands.add_parser("compare", help="one table of DEM runs, map runs and measured values",
                            description="Put the numbers of finished runs (DEM or map, read from each RUN_DIR's "
                            "summary.json) and of measured values side by side: V_x, V_y, residence time, exit σ, "
                            "radial slope and D by each route (MSD, VACF, radial, exit variance), each with its "
                            "95 %% interval, and the difference in percent from the reference column. Map runs "
                            "give D per row, and per second when analysed with --residence-time. Prints the "
                            "table and writes comparison.csv (SI), comparison.md and comparison.json into --out.")
    p.add_argument("run_dir", metavar="RUN_DIR", nargs="+", help="folders written by `galton run` or `galton map`")
    p.add_argument("--experiment", metavar="MEASURED.toml", help="measured values with units and uncertainties "
                   "(see docs/measured-example.toml)")
    p.add_argument("--reference", metavar="NAME", help="the column to compare against (a folder's name or the "
                   "measured file's name; default the measured values, else the first run)")
    p.add_argument("--out", default="out/compare", help="output folder (default out/compare)")
    p.set_defaults(func=cmd_compare)

    p = commands.add_parser("report", help="one self-contained HTML report of runs and studies",
                            description="Write one HTML file (figures embedded, no network, no scripts) with "
                            "each folder's numbers (with 95 %% intervals), figures with captions and "
                            "configuration, each study's results, and a comparison table of the runs. Reads the "
                            "folders' files; runs nothing.")
    p.add_argument("folders", metavar="FOLDER", nargs="+", help="folders written by galton run, map, study, "
                   "calibrate or compare")
    p.add_argument("--out", default="report.html", help="the HTML file to write (default report.html)")
    p.add_argument("--title", default="galton report", help="the report's title")
    p.set_defaults(func=cmd_report)

    p = calibrations.add_parser("map", help="the map's c that reproduces a DEM run's (or a given) slope or σ",
                                description="Scan the map's kick amplitude c over --range on the target's board "
                                "and report every window of c where the map's radial slope (or exit σ) matches the "
                                "target within the 95 %% interval of their combined statistical errors, the one "
                                "chosen (the most diffusive) and why, with a warning when several match. Writes "
                                "map_calibration.json, map_calibration.nc and map_calibration.png into --out.")
    _add_source(p)
    p.add_argument("--target", metavar="RUN_DIR", help="a finished DEM (or map) run: its board and its slope or σ")
    p.add_argument("--slope", metavar="AREA", help="a radial slope to match, e.g. 30cm^2 (on CONFIG's board)")
    p.add_argument("--sigma", metavar="LENGTH", help="an exit σ to match, e.g. 4.1cm (on CONFIG's board)")
    p.add_argument("--quantity", choices=("slope", "sigma"), default="slope", help="with --target: what to match")
    p.add_argument("--range", default="0.02in:0.9in:0.005in", metavar="START:STOP:STEP",
                   help="the c values scanned (default 0.02in:0.9in:0.005in)")
    p.add_argument("--drops", type=int, default=2000, help="map drops per c (default 2000)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", help="output folder (default out/calibrate-map-NAME)")
    _add_cluster_options(p)
    p.set_defaults(func=cmd_calibrate_map)

    p = commands.add_parser("preset", help="print a built-in preset's TOML, or copy it to edit",
                            description="Print a preset's TOML file, or write it with --copy FILE.")
    p.add_argument("name", choices=PRESETS)
    p.add_argument("--copy", metavar="FILE", help="write the preset to FILE")
    p.add_argument("--force", action="store_true", help="with --copy: replace FILE if it exists")
    p.set_defaults(func=cmd_preset)

    p = commands.add_parser("pins", help="export the pin positions as CSV",
                            description="Write every pin centre (row, x, y in metres) of a board to a CSV file.")
    _add_source(p)
    p.add_argument("--out", default="pins.csv", help="CSV file to write (default pins.csv)")
    p.set_defaults(func=cmd_pins)
    return parser


def _read_stores_in_this_thread():
    """Lazy arrays are computed in the calling thread (Zarr still decodes chunks
    concurrently): `galton analyze` of 1500 DEM histories took 49 s so against 65 s with
    dask's thread pool here, and that pool once deadlocked with Zarr's event loop."""
    import dask

    dask.config.set(scheduler="synchronous")


def main(argv=None):
    """Entry point: run a subcommand; bad input prints one line and returns 2."""
    try:
        args = build_parser().parse_args(argv)
        _read_stores_in_this_thread()
        return args.func(args)
    except ConfigError as exc:
        sys.stderr.write(f"galton: error: {exc}\n")
        return 2
    except OSError as exc:  # a folder that cannot be written, a disk that is full: the user's to fix
        where = f"{exc.filename}: " if exc.filename else ""
        sys.stderr.write(f"galton: error: {where}{exc.strerror or exc}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("galton: interrupted\n")
        return 130


if __name__ == "__main__":
    sys.exit(main())
