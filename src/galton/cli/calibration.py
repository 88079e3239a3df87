"""``galton calibrate dem``, ``galton calibrate map`` and ``galton predict``."""

import sys
import time
from pathlib import Path

from ..errors import ConfigError
from .common import (Parser, add_cluster_options, add_source, add_study_options, cluster, config_source,
                     display_unit, load_config, locked_folder, open_run, overrides_of, positive_option, study_inputs,
                     sweep_values)


def add_commands(commands):
    """Add this group's subcommands to ``commands`` (argparse subparsers)."""
    calibrate = commands.add_parser("calibrate", help="fit model parameters to measurements",
                                    description="Fit model parameters to measured values.")
    calibrations = calibrate.add_subparsers(dest="model", required=True, parser_class=Parser)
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
    add_study_options(p, "calibrate", "trial")
    p.add_argument("--measured", required=True, metavar="MEASURED.toml", help="measured values with units")
    p.add_argument("--trials", type=int, default=40, help="DEM ensembles in the design (default 40)")
    p.add_argument("--fit", metavar="NAME,...", help="the measured quantities to fit (default every one in "
                   "--measured that a calibration can fit; the others are for `galton predict` to judge)")
    p.add_argument("--confirm-drops", type=int, help="drops of the confirmation run at the estimate "
                   "(default 4 x --drops)")
    add_cluster_options(p)
    p.set_defaults(func=cmd_calibrate_dem)

    p = commands.add_parser("predict", help="what a calibration predicts, with intervals",
                            description="Run posterior draws of a finished `galton calibrate dem` through the DEM, "
                            "with histories, on its own board or another (CONFIG or --preset, with --set), and "
                            "report each quantity (V_x, V_y, residence time, exit σ, radial slope, D by MSD, VACF, "
                            "radial method and exit variance) and the exit histogram with 68 %% and 95 %% "
                            "intervals; with --measured, each measured quantity against its prediction. Writes "
                            "prediction.json and prediction.png into --out; an interrupted prediction resumes.")
    p.add_argument("calibration_dir", metavar="CALIBRATION_DIR", help="a finished calibration's folder")
    add_source(p)
    p.add_argument("--samples", type=int, default=20, help="posterior draws (default 20)")
    p.add_argument("--drops", type=int, default=200, help="drops per draw (default 200)")
    p.add_argument("--seed", type=int, default=0, help="seed of the draws' choice and of every ensemble")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="a config override, e.g. board.rows=200")
    p.add_argument("--measured", metavar="MEASURED.toml", help="measured values to judge the predictions against")
    p.add_argument("--out", help="output folder (default out/predict-NAME)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_cluster_options(p)
    p.set_defaults(func=cmd_predict)

    p = calibrations.add_parser("map", help="the map's c that reproduces a DEM run's (or a given) slope or σ",
                                description="Scan the map's kick amplitude c over --range on the target's board "
                                "and report every window of c where the map's radial slope (or exit σ) matches the "
                                "target within the 95 %% interval of their combined statistical errors, the one "
                                "chosen (the most diffusive) and why, with a warning when several match. Writes "
                                "map_calibration.json, map_calibration.nc and map_calibration.png into --out.")
    add_source(p)
    p.add_argument("--target", metavar="RUN_DIR", help="a finished DEM (or map) run: its board and its slope or σ")
    p.add_argument("--slope", metavar="AREA", help="a radial slope to match, e.g. 30cm^2 (on CONFIG's board)")
    p.add_argument("--sigma", metavar="LENGTH", help="an exit σ to match, e.g. 4.1cm (on CONFIG's board)")
    p.add_argument("--quantity", choices=("slope", "sigma"), default="slope", help="with --target: what to match")
    p.add_argument("--range", default="0.02in:0.9in:0.005in", metavar="START:STOP:STEP",
                   help="the c values scanned (default 0.02in:0.9in:0.005in)")
    p.add_argument("--drops", type=int, default=2000, help="map drops per c (default 2000)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", help="output folder (default out/calibrate-map-NAME)")
    add_cluster_options(p)
    p.set_defaults(func=cmd_calibrate_map)


def cmd_calibrate_dem(args):
    from .. import report
    from ..measured import load_measured
    from ..studies.calibration import calibrate_dem, check_calibration

    from ..measured import CALIBRATED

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
    source, factors, overrides, out = study_inputs(args, "calibrate")
    confirm = args.confirm_drops or 4 * args.drops
    check_calibration(source, factors, measurements, args.trials, args.drops, overrides, confirm)
    with cluster(args) as client, locked_folder(out, "calibration"):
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
        unit, scale = display_unit(name)
        lines.append(f"  {name}: measured {entry['measured'] * scale:.4g} ± {entry['uncertainty_used'] * scale:.2g} "
                     f"{unit}{given}, simulated {entry['simulated'] * scale:.4g} ± "
                     f"{entry['simulated_stderr'] * scale:.2g} {unit} ({entry['residual_sigma']:+.2f} σ; emulator "
                     f"{entry['emulated'] * scale:.4g})")
    lines.append(f"χ² = {confirmation['chi2']:.3g} over {result['quantities_fitted']} quantities; "
                 f"{len(result['trials'])} trials; MCMC acceptance {result['mcmc']['acceptance']:.2f}")
    for group in result["degenerate"]:
        lines.append(f"warning: {' and '.join(group['factors'])}: {group['reason']}")
    return lines


def cmd_predict(args):
    import xarray as xr

    from .. import report
    from ..measured import load_measured
    from ..studies.prediction import draw_points, judge, point_settings, predict

    folder = Path(args.calibration_dir)
    plan_path, posterior_path = folder / "plan.json", folder / "posterior.nc"
    if not plan_path.is_file() or not posterior_path.is_file():
        raise ConfigError("CALIBRATION_DIR", str(folder), "holds no finished `galton calibrate dem` (no plan.json "
                          "and posterior.nc)")
    from ..io import read_summary

    plan = read_summary(plan_path)
    if args.config or args.preset:
        source, overrides = config_source(args), overrides_of(args.set)
    else:
        source = plan["source"]
        source = None if source == "None" else source
        overrides = {**plan["overrides"], **overrides_of(args.set)}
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
    with cluster(args) as client, locked_folder(args.out or f"out/predict-{config.name}", "prediction") as out:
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
        unit, k = display_unit(name)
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


def cmd_calibrate_map(args):
    from .. import report
    from ..config import config_from_toml
    from ..studies.map_calibration import calibrate_map, target_from_summary

    given = [flag for flag, value in (("--target", args.target), ("--slope", args.slope), ("--sigma", args.sigma))
             if value]
    if len(given) != 1:
        raise ConfigError("--target", None, "give one of --target RUN_DIR, --slope AREA or --sigma LENGTH")
    if args.target:
        if args.config or args.preset:
            raise ConfigError("--target", args.target, "the map runs on the target run's own board; "
                              "give no config with it")
        folder = Path(args.target)
        ds = open_run(folder)
        config = config_from_toml(ds.attrs["config_toml"], name=folder.name)
        from ..io import read_summary

        quantity = args.quantity
        target, target_error = target_from_summary(read_summary(folder / "summary.json"), quantity)
        source = f"{quantity} of the run in {folder}"
    else:
        config = load_config(config_source(args))
        quantity = "slope" if args.slope else "sigma"
        text = args.slope or args.sigma
        target = positive_option(given[0], text, "area" if args.slope else "length")
        target_error = 0.0
        source = f"{given[0]} {text}"
    from ..map.model import check_kick

    c_values = sweep_values(args.range, "--range")
    check_kick(c_values[-1], config.board, "--range")
    if args.drops < 8:
        raise ConfigError("--drops", args.drops, "at least 8 drops per c are needed")
    with cluster(args) as client, locked_folder(args.out or f"out/calibrate-map-{config.name}",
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
