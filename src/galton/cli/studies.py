"""``galton study``: sensitivity, height, convergence and the whole reference study."""

import sys
import time
from pathlib import Path

from ..errors import ConfigError
from .common import (Parser, add_cluster_options, add_source, add_study_options, cluster, config_source, load_config,
                     locked_folder, open_run, overrides_of, study_inputs)


def add_commands(commands):
    """Add this group's subcommands to ``commands`` (argparse subparsers)."""
    study = commands.add_parser("study", help="studies made of many ensembles",
                                description="Studies made of many ensembles (SPEC §5).")
    studies = study.add_subparsers(dest="study", required=True, parser_class=Parser)
    p = studies.add_parser("sensitivity", help="global sensitivity of the DEM to uncertain parameters (SALib)",
                           description="Rank uncertain parameters by their effect on the DEM's residence time, "
                           "V_y, exit σ, D (exit variance) and radial slope: Morris screening (μ*, σ) or Sobol' "
                           "indices (S1, ST) from SALib, each with a 95 %% interval. One ensemble of --drops drops "
                           "per sample point, all with one seed. Writes sensitivity.json, sensitivity.nc, "
                           "evaluations.csv and sensitivity.png into --out; an interrupted study resumes from "
                           "the points it finished (same command).")
    add_study_options(p, "sensitivity", "point")
    p.add_argument("--method", choices=("morris", "sobol"), default="morris")
    p.add_argument("--samples", type=int, help="Morris trajectories (default 10) or Sobol' base sample, a "
                   "power of two (default 16)")
    add_cluster_options(p)
    p.set_defaults(func=cmd_study_sensitivity)

    p = studies.add_parser("feed-rate", help="pours at several feed rates: spread and residence against the rate",
                           description="One pour (`galton pour`) per feed rate, each in its own folder under --out "
                           "(rate-R), reused when the study is run again; writes feed_rate.csv, feed_rate.nc and "
                           "feed_rate.png (exit σ and the mean residence time, 95 %% bars, against the realised "
                           "feed rate; clogged pours marked).")
    add_source(p)
    p.add_argument("--rates", default="1/s,5/s,20/s", help="feed rates with units, comma-separated "
                   "(default 1/s,5/s,20/s)")
    p.add_argument("--balls", type=int, help="balls per pour (overrides pour.balls)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="a config override, e.g. pour.bin_height=10cm")
    p.add_argument("--out", help="output folder (default out/feed-rate-NAME)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_study_feed_rate)

    p = studies.add_parser("height", help="the board at 1h, 2h, ... rows: does σ² grow as H?",
                           description="Run one ensemble per board height (multiples of the base board's rows; "
                           "the width grows as sqrt(multiple) so the walls stay as far from the spread) and report "
                           "per height σ, σ²/H and D (exit variance) with bootstrap 95 %% intervals, the drops "
                           "that touched a side wall (DEM), and whether σ²/H is constant within its errors (χ² "
                           "test; diffusive transport) or not (trapped or drifting). Writes height.json, "
                           "height.nc and height.png into --out; each height is saved as it finishes and reused "
                           "when the same study is run again.")
    add_source(p)
    p.add_argument("--model", choices=("map", "dem"), default="map")
    p.add_argument("--heights", default="1:6", help="multiples of the base rows: LOW:HIGH or a list (default 1:6)")
    p.add_argument("--c", help="map kick amplitude with a unit (overrides map.c)")
    p.add_argument("--drops", type=int, help="drops per height (default the config's map.drops or dem.drops)")
    p.add_argument("--seed", type=int, default=0, help="seed of every height")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="a config override, e.g. board.rows=20")
    p.add_argument("--out", help="output folder (default out/height-MODEL-NAME)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_cluster_options(p)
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


def cmd_study_sensitivity(args):
    from .. import report
    from ..studies.sensitivity import check_study, run_sensitivity

    source, factors, overrides, out = study_inputs(args, "sensitivity")
    samples = args.samples or (10 if args.method == "morris" else 16)
    check_study(source, factors, args.method, samples, args.drops, overrides)
    with cluster(args) as client, locked_folder(out, "sensitivity"):
        started = time.perf_counter()
        indices = run_sensitivity(source, factors, args.method, samples, args.drops, args.seed, overrides, folder=out,
                                  progress=not args.no_progress, client=client)
        summary = report.write_sensitivity(indices, out, time.perf_counter() - started, args.drops)
    for name, entry in summary["indices"].items():
        print(f"{name}: " + " > ".join(entry["ranking"]))
    print(f"{summary['points']} ensembles of {args.drops} drops; wrote {out}")
    return 0


def cmd_study_height(args):
    from .. import report
    from ..studies.height import height_study, parse_heights

    multiples = parse_heights(args.heights)
    overrides = overrides_of(args.set)
    if args.c is not None:
        overrides["map.c"] = args.c
    source = config_source(args)
    config = load_config(source, overrides)
    drops = args.drops or (config.dem_drops if args.model == "dem" else config.map.drops)
    if drops < 8:
        raise ConfigError("--drops", drops, "at least 8 drops per height are needed for σ and its interval")
    from ..studies.height import height_configs

    height_configs(source, multiples, overrides)  # every height's board checked before anything is made
    with cluster(args) as client, locked_folder(args.out or f"out/height-{args.model}-{config.name}", "height") as out:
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
    from .. import report
    from ..studies.convergence import convergence, ergodicity_of_run, history_lags

    folder = Path(args.run_dir)
    ds = open_run(folder)
    with locked_folder(args.out or f"out/convergence-{folder.name}", "convergence") as out:
        try:
            lags = history_lags(ds)  # read once, for every subset and the ergodicity test
            study = convergence(ds, args.seed, lags)
            ergodic = ergodicity_of_run(ds, args.seed, lags)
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
    from . import main  # each part is one of this command's own commands
    from ..studies.reference import run_reference

    from ..studies.reference import DEM_PRESETS

    overrides = overrides_of(args.set)
    for preset in DEM_PRESETS:
        load_config(preset, overrides)  # checked before anything is made
    if args.experiment:
        from ..measured import load_measured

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
        from ..__main__ import INTERRUPTED

        part, status = outcome["failed"]["part"], outcome["failed"]["status"]
        if status == INTERRUPTED:  # the part said so on its own line
            print("galton: the study stopped; run the same command again: the finished parts are reused",
                  file=sys.stderr)
            return INTERRUPTED
        print(f"galton: error: the part {part} failed; fix it and run the same command "
              "again: the finished parts are reused", file=sys.stderr)
        return 2
    reused = sum(1 for entry in outcome.values() if entry["reused"])
    print(f"reference study: {len(outcome)} parts ({reused} reused) in {time.perf_counter() - started:.0f} s; "
          f"open {out / 'report' / 'report.html'}")
    return 0


def cmd_study_feed_rate(args):
    """One pour per feed rate; the table and the figure."""
    from .common import to_si

    overrides = overrides_of(args.set)
    if args.balls is not None:
        overrides["pour.balls"] = args.balls
    config = load_config(config_source(args), overrides)
    rates = [to_si("--rates", text.strip(), "rate") for text in args.rates.split(",") if text.strip()]
    if len(rates) < 2 or min(rates) <= 0:
        raise ConfigError("--rates", args.rates, "give at least two positive feed rates, e.g. 1/s,5/s,20/s")
    with locked_folder(args.out or f"out/feed-rate-{config.name}", "feed-rate") as out:
        from .. import io, plot
        from ..studies.feed_rate import feed_rate_study

        study = feed_rate_study(config, rates, out, progress=not args.no_progress)
        with io.atomic_output(out / "feed_rate.nc") as temporary:
            study.to_netcdf(temporary)
        table = study.drop_vars("outcome").to_dataframe()
        table["outcome"] = study.outcome.values
        io.write_text_atomic(out / "feed_rate.csv", table.to_csv())
        plot.save(plot.plot_feed_rate(study)[0], out / "feed_rate.png")
    for rate in study.rate.values:
        point = study.sel(rate=rate)
        print(f"{rate:g}/s (fed at {float(point.feed_rate_realised):.2f}/s): exit σ = "
              f"{float(point.exit_sigma) * 100:.2f} ± {1.96 * float(point.exit_sigma_se) * 100:.2f} cm, residence "
              f"{float(point.residence_mean):.2f} ± {1.96 * float(point.residence_se):.2f} s, "
              f"{str(point.outcome.values)}")
    print(f"wrote {out}")
    return 0
