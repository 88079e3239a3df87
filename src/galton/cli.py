"""The ``galton`` command: parses, loads and wires; it computes nothing itself."""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from . import __version__
from .config import PRESETS, load_config, preset_path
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


def _sweep_values(text):
    parts = text.split(":")
    if len(parts) != 3:
        raise ConfigError("--sweep", text, "write START:STOP:STEP with units, e.g. 0.1in:0.9in:0.1in")
    start, stop, step = (to_si("--sweep", part, "length") for part in parts)
    if step <= 0 or stop < start or start <= 0:
        raise ConfigError("--sweep", text, "need 0 < START <= STOP and STEP > 0")
    count = int(np.floor((stop - start) / step + 1e-9)) + 1
    if count > 1000:
        raise ConfigError("--sweep", text, f"{count} values; at most 1000")
    return start + step * np.arange(count)


def cmd_map(args):
    from . import io, plot
    from .analysis import analyze
    from .map_model import MapParams, run_map
    from .studies import c_sweep

    overrides = {}
    if args.c is not None:
        overrides["map.c"] = args.c
    if args.drops is not None:
        overrides["map.drops"] = args.drops
    if args.seed is not None:
        overrides["map.seed"] = args.seed
    config = load_config(_source(args), overrides)
    board, release, params = config.board, config.release, config.map
    residence_time = None if args.residence_time is None else to_si("--residence-time", args.residence_time, "time")
    bin_width = None if args.bin_width is None else to_si("--bin-width", args.bin_width, "length")
    out = Path(args.out or f"out/map-{config.name}")
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    if args.sweep:
        sweep = c_sweep(board, release, _sweep_values(args.sweep), params.drops, params.seed)
        summary = {"drops": params.drops, "rows": board.rows, "seed": params.seed,
                   "c_bound_m": sweep.attrs["c_bound_m"], "wall_time_s": time.perf_counter() - started,
                   "sweep": [{"c_m": float(c), **{k: float(sweep[k].sel(c=c)) for k in sweep.data_vars}}
                             for c in sweep.c.values]}
        io.write_summary(summary, out / "summary.json")
        sweep.to_netcdf(out / "sweep.nc")
        plot.save(plot.plot_sweep(sweep), out / "sweep.png")
        print(f"c sweep: {len(sweep.c)} values x {params.drops} drops; bound c = {sweep.attrs['c_bound_m'] / 0.0254:.4f} in; wrote {out}")
        return 0
    keep = {"yes": True, "no": False}.get(args.trajectories, params.drops * board.rows <= AUTO_TRAJECTORY_VALUES)
    ds = run_map(board, release, params, trajectories=keep)
    wall = time.perf_counter() - started
    ds.attrs["config_toml"] = _toml_text(config.settings)
    ds.attrs["galton_version"] = __version__
    summary, curves = analyze(ds, fit_window=_window(args.fit_window, "--fit-window", None),
                              residence_time=residence_time, bin_width=bin_width)
    summary["wall_time_s"] = wall
    summary["seed"] = params.seed
    io.write_summary(summary, out / "summary.json")
    io.write_exit_csv(ds, out / "exits.csv")
    io.save_ensemble(ds, out / "ensemble.zarr")
    plot.save(plot.plot_exit_histogram(curves["distribution"], title=f"Map, c = {params.c / 0.0254:.3g} in"),
              out / "exit_histogram.png")
    plot.save(plot.plot_radial(curves["radial"]), out / "radial.png")
    sample = ds if keep else run_map(board, release, MapParams(params.c, 1, params.seed), trajectories=True)
    path = np.concatenate([[sample.release_x.values[0]], sample.trajectory.values[0]]) + board.centre_x
    rows_y = np.concatenate([[board.contact_distance], -np.arange(board.rows) * board.row_spacing])
    plot.save(plot.plot_trajectory(board, path, rows_y, label="drop 0"), out / "trajectory.png")
    fractions = ", ".join(f"{k} {v:.3f}" for k, v in summary["regime_fraction"].items())
    print(f"map: {params.drops} drops x {board.rows} rows in {wall:.2f} s; exit σ = {summary['exit_std_m'] * 100:.3f} cm; "
          f"{fractions}; wrote {out}")
    return 0


def _window(text, key, kind_unit):
    if text is None:
        return None
    parts = text.split(":")
    if len(parts) != 2:
        raise ConfigError(key, text, "write START:END, e.g. 0.5s:2s")
    try:
        values = [float(p) if kind_unit is None else to_si(key, p, kind_unit) for p in parts]
    except ValueError:
        raise ConfigError(key, text, "START and END must be numbers") from None
    if not 0 <= values[0] < values[1]:
        raise ConfigError(key, text, "need 0 <= START < END")
    return tuple(values)


def _toml_text(settings):
    lines = []
    for section, values in settings.items():
        lines.append(f"[{section}]")
        for key, value in values.items():
            lines.append(f"{key} = {value!r}".replace("'", '"') if not isinstance(value, bool) else f"{key} = {str(value).lower()}")
        lines.append("")
    return "\n".join(lines)


def cmd_preset(args):
    path = preset_path(args.name)
    if args.copy:
        Path(args.copy).write_text(path.read_text())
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
    p.add_argument("--fit-window", metavar="START:END", help="MSD fit window in rows, e.g. 20:50")
    p.add_argument("--residence-time", metavar="TIME", help="a residence time (e.g. 2.1s) to report D in m²/s")
    p.add_argument("--bin-width", metavar="LENGTH", help="exit histogram bin width, e.g. 0.5cm")
    p.set_defaults(func=cmd_map)

    p = commands.add_parser("preset", help="print a built-in preset's TOML, or copy it to edit",
                            description="Print a preset's TOML file, or write it with --copy FILE.")
    p.add_argument("name", choices=PRESETS)
    p.add_argument("--copy", metavar="FILE", help="write the preset to FILE")
    p.set_defaults(func=cmd_preset)

    p = commands.add_parser("pins", help="export the pin positions as CSV",
                            description="Write every pin centre (row, x, y in metres) of a board to a CSV file.")
    _add_source(p)
    p.add_argument("--out", default="pins.csv", help="CSV file to write (default pins.csv)")
    p.set_defaults(func=cmd_pins)
    return parser


def main(argv=None):
    """Entry point: run a subcommand; bad input prints one line and returns 2."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ConfigError as exc:
        sys.stderr.write(f"galton: error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("galton: interrupted\n")
        return 130


if __name__ == "__main__":
    sys.exit(main())
