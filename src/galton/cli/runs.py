"""Commands on one ensemble: ``map``, ``run``, ``analyze``, ``export``, ``preset``, ``pins``."""

import sys
import time
from pathlib import Path

from .. import __version__
from ..choices import DEVICES, INTEGRATORS, PRESETS
from ..errors import ConfigError
from .common import (add_analysis_options, add_cluster_options, add_source, analysis_options, check_device_here,
                     cluster, config_source, load_config, locked_folder, open_run, sweep_values)


def add_commands(commands):
    """Add this group's subcommands to ``commands`` (argparse subparsers)."""
    p = commands.add_parser("map", help="run the nonlinear map model (or a c sweep)",
                            description="Run a map-model ensemble on a board and write summary.json, exits.csv, "
                            "ensemble.zarr, exit_histogram.png, radial.png and trajectory.png into --out; "
                            "with --sweep, a c sweep into summary.json, sweep.nc and sweep.png.")
    add_source(p)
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
    add_cluster_options(p)
    p.set_defaults(func=cmd_map)

    p = commands.add_parser("run", help="run the DEM model (the main job)",
                            description="Run a DEM ensemble and write into --out: ensemble.zarr (every drop's "
                            "result and sampled history, streamed as drops finish), summary.json, exits.csv, "
                            "trajectory_0.csv, board.vtu (ParaView) and the figures trajectory.png, "
                            "exit_histogram.png, msd.png, vacf.png and radial.png. Ctrl-C stops after the batch "
                            "in flight, keeping every finished drop; --resume completes the run.")
    add_source(p)
    p.add_argument("--drops", type=int, help="number of drops (overrides dem.drops; njit-90: 1500)")
    p.add_argument("--seed", type=int, help="random seed (overrides dem.seed)")
    p.add_argument("--integrator", choices=INTEGRATORS,
                   help="hybrid: jump each free flight to its next contact, found exactly, and step only through "
                   "contacts; hybrid-sliding (the presets'): also a slide on the back plate and a roll around a pin on it in "
                   "substeps; fixed: a "
                   "time step throughout (overrides dem.integrator)")
    p.add_argument("--out", help="output folder (default out/dem-NAME)")
    p.add_argument("--resume", action="store_true", help="complete an interrupted run in --out")
    p.add_argument("--replay", metavar="RUN_DIR", help="run a finished DEM or map run again from its own record "
                   "(config, drops, seed, batch size) and say whether the result is bit-identical (exit status 0) "
                   "or not (1, with what differs); notes software versions that differ from the recorded ones. "
                   "The replay is kept only with --out")
    p.add_argument("--batch-size", type=int, help="drops per parallel batch (default 100; on --resume, the stored "
                   "run's)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_analysis_options(p)
    p.add_argument("--device", choices=DEVICES, help="gpu: an NVIDIA GPU, one thread per drop "
                   "(pip install galton[gpu]); overrides dem.device")
    add_cluster_options(p)
    p.set_defaults(func=cmd_run)

    p = commands.add_parser("analyze", help="analyse a saved run (DEM or map) into numbers and figures",
                            description="Analyse RUN_DIR/ensemble.zarr: D by MSD, VACF (Green-Kubo), radial "
                            "dispersion and exit variance, correlation time, mean velocities and residence time "
                            "with confidence intervals, exit distribution and normality. Rewrites "
                            "RUN_DIR/summary.json and writes msd.png, vacf.png, radial.png, exit_histogram.png.")
    p.add_argument("run_dir", metavar="RUN_DIR", help="a folder written by `galton run` or `galton map`")
    add_analysis_options(p)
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

    p = commands.add_parser("preset", help="print a built-in preset's TOML, or copy it to edit",
                            description="Print a preset's TOML file, or write it with --copy FILE.")
    p.add_argument("name", choices=PRESETS)
    p.add_argument("--copy", metavar="FILE", help="write the preset to FILE")
    p.add_argument("--force", action="store_true", help="with --copy: replace FILE if it exists")
    p.set_defaults(func=cmd_preset)

    p = commands.add_parser("pins", help="export the pin positions as CSV",
                            description="Write every pin centre (row, x, y in metres) of a board to a CSV file.")
    add_source(p)
    p.add_argument("--out", default="pins.csv", help="CSV file to write (default pins.csv)")
    p.set_defaults(func=cmd_pins)


#: Map ensembles at most this many drops x rows keep their trajectories by default.
AUTO_TRAJECTORY_VALUES = 20_000_000


def cmd_map(args):
    overrides = {f"map.{key}": getattr(args, key) for key in ("c", "drops", "seed") if getattr(args, key) is not None}
    config = load_config(config_source(args), overrides)
    board, release, params = config.board, config.release, config.map
    analysis = analysis_options(args, rows=True)
    check_device_here(args, args.device, "--device")
    if args.sweep:
        from ..map.model import check_kick

        from .. import report
        from ..studies import c_sweep

        c_values = sweep_values(args.sweep)
        check_kick(c_values[-1], board, "--sweep")
        with cluster(args) as client, locked_folder(args.out or f"out/map-{config.name}", "sweep") as out:
            started = time.perf_counter()
            sweep = c_sweep(board, release, c_values, params.drops, params.seed, client, args.device)
            report.write_sweep(sweep, out, wall_time=time.perf_counter() - started)
        print(f"c sweep: {len(sweep.c)} values x {params.drops} drops; "
              f"diffusive bound c = {sweep.attrs['c_bound_m'] / 0.0254:.4f} in; wrote {out}")
        return 0
    from ..map.runner import check_map_memory

    keep = {"yes": True, "no": False}.get(args.trajectories, params.drops * board.rows <= AUTO_TRAJECTORY_VALUES)
    check_map_memory(board, params, keep)
    with cluster(args) as client, locked_folder(args.out or f"out/map-{config.name}", "map") as out:
        _import_in_background("galton.report")
        return _map_run(config, analysis, out, keep, args.tables, args.device, client)


def _map_run(config, analysis, out, keep, tables="auto", device="cpu", client=None):
    # The analyses' import (in a thread since the start) is waited for before the map runs:
    # its kernel is too short to hide it (the whole command takes as long either way), and
    # the map's time it reports is its own.
    from .. import io, report
    from ..io import settings_to_toml
    from ..map.model import MapParams
    from ..map.runner import run_map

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
    config = load_config(config_source(args), overrides)
    analysis = analysis_options(args)
    if args.batch_size is not None and args.batch_size < 1:
        raise ConfigError("--batch-size", args.batch_size, "must be positive")
    from ..resources import check_bin_width
    from ..dem.runner import check_ensemble_memory

    # a DEM drop exits between the walls: refused before the run, not after it
    check_bin_width(analysis["bin_width"], config.board.width - config.board.particle_diameter, "the board's width")
    check_ensemble_memory(config.dem_drops)
    check_device_here(args, config.dem.device, "dem.device")
    with cluster(args) as client, locked_folder(args.out or f"out/dem-{config.name}", "dem") as out:
        _warn_of_wall_pockets(config.board)  # once the request is accepted: a refusal stays one line
        return _dem_run(config, args, analysis, out, client)


def _import_in_background(module):
    """Start importing ``module`` (here the analyses and figures: SciPy's statistics and
    matplotlib, 1.5 s) in a thread while the simulation runs; the command imports it again
    when it needs it, then at no cost, or waits for the import in progress."""
    import importlib
    import threading

    def load():
        try:
            importlib.import_module(module)
        except BaseException:  # the command's own import says what went wrong, where it is seen
            pass

    thread = threading.Thread(target=load, name=f"import {module}", daemon=True)
    thread.start()
    return thread


def _warn_of_wall_pockets(board):
    """One line on stderr where a side wall and its outermost pins can hold a ball."""
    from ..geometry import pocket_free_width, wall_pockets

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

    from ..io import open_finished_run
    from ..replay import replay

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
    from ..analysis.streaming import HistoryLags
    from ..dem.runner import RunInterrupted, run_dem

    store = out / "ensemble.zarr"
    if store.exists() and not args.resume:
        raise ConfigError("--out", str(out), "holds a run already; add --resume to complete it, or choose a new --out")
    if args.resume and not store.exists():
        print(f"galton: {out} holds no run to resume; starting a new one", file=sys.stderr)
    elif args.resume:
        from ..dem.runner import check_resumable

        check_resumable(config, store, args.batch_size)  # refused before the banner, on one line
    print(f"DEM: {config.dem_drops} drops on {config.name}, dt = {config.dem.time_step:.3g} s "
          f"(t_c / {config.dem.collision_time / config.dem.time_step:.1f}); writing {out}", file=sys.stderr)
    lags = HistoryLags()  # the analyses' lag sums, from each batch while it is in memory
    importing = []  # the import's thread, once begun

    def on_batch(batch):
        # The analyses' and figures' libraries load while the kernel, which releases the GIL,
        # runs: begun sooner, the import only slows the making of the store and the kernel's start.
        if not importing:
            importing.append(_import_in_background("galton.report"))
        lags.add_batch(batch)

    try:
        ds = run_dem(config, store=store, resume=args.resume, batch_size=args.batch_size,
                     progress=not args.no_progress, client=client, on_batch=on_batch)
    except RunInterrupted as stop:
        sys.stderr.write(f"galton: {stop}\n")
        return 130
    lags.start()  # beside the tables
    from .. import report  # after the run: its import (in a thread since the start) would hold it up

    try:
        report.write_tables(ds, out, config.board)
        summary = report.analyze_run(ds, out, config.board, lags=lags, **analysis)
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
    from .. import report
    from ..config import config_from_toml

    folder = Path(args.run_dir)
    ds = open_run(folder)
    config = config_from_toml(ds.attrs["config_toml"])
    options = analysis_options(args, rows=ds.attrs["model"] == "map")
    with locked_folder(folder, key="RUN_DIR"):
        summary = report.analyze_run(ds, folder, config.board, **options)
    keys = [k for k in ("D_msd_m2_s", "D_vacf_m2_s", "D_radial_m2_s", "D_variance_m2_s", "D_msd_m2_row") if summary.get(k)]
    print(", ".join(f"{k} = {summary[k]:.4g}" for k in keys) + f"; wrote {folder / 'summary.json'}")
    return 0


def cmd_export(args):
    from .. import report
    from ..config import config_from_toml

    folder = Path(args.run_dir)
    ds = open_run(folder)
    if ds.attrs["model"] == "map" and "trajectory" not in ds:
        raise ConfigError("RUN_DIR", str(folder), "this map run kept no trajectories (run it with --trajectories yes)")
    board = config_from_toml(ds.attrs["config_toml"]).board
    out = Path(args.out or folder)
    report.export_drops(ds, out, board, args.drop, vtk_name=args.vtk)
    print(f"wrote {', '.join(f'trajectory_{d}.csv' for d in args.drop)} and {args.vtk} into {out}")
    return 0


def cmd_preset(args):
    from ..config import preset_path

    path = preset_path(args.name)
    if args.copy:
        if Path(args.copy).exists() and not args.force:
            raise ConfigError("--copy", args.copy, "exists already; add --force to replace it")
        from ..io import write_text_atomic

        write_text_atomic(args.copy, path.read_text())
        print(f"wrote {args.copy}; edit it and pass it to `galton run {args.copy}`")
    else:
        sys.stdout.write(path.read_text())
    return 0


def cmd_pins(args):
    from .. import io

    config = load_config(config_source(args))
    io.write_pins_csv(config.board, args.out)
    print(f"{len(config.board.pin_positions())} pins written to {args.out}")
    return 0
