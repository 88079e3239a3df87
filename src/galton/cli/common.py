"""What every command group shares: the parser class, the source and cluster options, and the
parsing of option values with units. Imports nothing heavy at module level: ``galton --help``
builds every parser without loading NumPy or pint."""

import argparse
import sys
from pathlib import Path

from ..choices import PRESETS
from ..errors import ConfigError


def load_config(source=None, overrides=None):
    """:func:`galton.config.load_config`, imported when a command first needs it."""
    from ..config import load_config as load

    return load(source, overrides)


def locked_folder(path, kind=None, key="--out"):
    """:func:`galton.io.locked_folder`, imported when a command first needs it."""
    from ..io import locked_folder as lock

    return lock(path, kind, key)


def to_si(key, value, kind):
    """:func:`galton.units.to_si`, imported when a command first needs it."""
    from ..units import to_si as convert

    return convert(key, value, kind)


class Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr and exit status 2."""

    def error(self, message):
        """One line on stderr and exit status 2 (argparse's own prints the usage first)."""
        sys.stderr.write(f"{self.prog}: error: {message} (see --help)\n")
        sys.exit(2)


def add_source(parser):
    """The CONFIG argument and the --preset option every run command takes."""
    parser.add_argument("config", nargs="?", help="a TOML config file (see `galton preset njit-90`)")
    parser.add_argument("--preset", choices=PRESETS, help="a built-in board (default njit-90)")


def config_source(args):
    """The config file or preset the command line names (None: the default preset)."""
    if args.config and args.preset:
        raise ConfigError("config", args.config, "give a config file or --preset, not both")
    return args.config or args.preset


def sweep_values(text, key="--sweep"):
    """START:STOP:STEP with units as an array of SI lengths (m), at most 1000 of them."""
    import numpy as np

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


def open_run(folder):
    """The finished run in ``folder``, checked sound (see :func:`galton.io.open_finished_run`)."""
    from ..io import open_finished_run

    return open_finished_run(folder)


def analysis_options(args, rows=False):
    """The analysis options of the command line as :func:`galton.analysis.analyze` takes them
    (SI; the fit window in rows for a map run, ``rows=True``)."""
    unit = None if rows else "time"
    options = {"fit_window": window_option(getattr(args, "fit_window", None), "--fit-window", unit),
               "convention": getattr(args, "convention", "standard"),
               "bin_width": None if getattr(args, "bin_width", None) is None else to_si("--bin-width", args.bin_width,
                                                                                         "length")}
    if getattr(args, "vacf_cutoff", None) is not None:
        options["vacf_cutoff"] = positive_option("--vacf-cutoff", args.vacf_cutoff, "time")
    if getattr(args, "residence_time", None) is not None:
        options["residence_time"] = positive_option("--residence-time", args.residence_time, "time")
    if options["bin_width"] is not None:
        options["bin_width"] = positive_option("--bin-width", args.bin_width, "length")
    return options


def positive_option(key, text, kind):
    """A finite, positive quantity with units, in SI."""
    import math

    value = to_si(key, text, kind)
    if not math.isfinite(value) or value <= 0:
        raise ConfigError(key, text, "must be a finite, positive quantity")
    return value


def window_option(text, key, kind_unit):
    """START:END as two numbers: quantities of ``kind_unit`` in SI, or rows (``kind_unit`` None)."""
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


def display_unit(name):
    """(display unit, scale from SI) of a measured or predicted quantity: cm and seconds."""
    from ..analysis.estimates import QUANTITIES

    _, _, unit, scale = QUANTITIES.get(name, (name, "", "SI", 1.0))
    return unit, scale


def overrides_of(pairs):
    """``--set KEY=VALUE`` pairs as overrides (see :func:`galton.config.parse_overrides`)."""
    from ..config import parse_overrides

    return parse_overrides(pairs)


def cluster(args):
    """The Dask client the command's --scheduler or --workers asks for (None: embedded)."""
    from ..cluster import dask_client

    return dask_client(args.scheduler, args.workers)


def check_device_here(args, device, key):
    """Refuse a GPU run before anything is made where no GPU is usable, unless the work goes to a
    cluster (whose workers' GPUs count, and are checked where they run)."""
    if device == "gpu" and args.scheduler is None and args.workers is None:
        from ..resources import check_gpu

        check_gpu(key)


def add_cluster_options(p):
    """--scheduler and --workers: where a command's ensembles run (see :mod:`galton.cluster`)."""
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing dask.distributed cluster, e.g. "
                   "tcp://head:8786 (workers need galton installed, no shared storage: this process writes)")
    p.add_argument("--workers", type=int, metavar="N", help="start a local Dask cluster of N worker processes for "
                   "this command (default: neither, the embedded runner)")


def add_analysis_options(parser):
    """The options of the analyses: fit window, VACF cutoff, convention, bin width."""
    parser.add_argument("--fit-window", metavar="START:END",
                        help="MSD fit window with units (DEM, e.g. 0.5s:2s) or in rows (map, e.g. 20:50); "
                        "default 20%%-50%% of the median trajectory duration")
    parser.add_argument("--vacf-cutoff", metavar="TIME",
                        help="Green-Kubo integration limit, e.g. 0.05s (default: where the VACF reaches its noise)")
    parser.add_argument("--convention", choices=("standard", "reference"), default="standard",
                        help="reference: the reference study's 3-D factors (MSD/6t, VACF/3) and sqrt(H/2g)")
    parser.add_argument("--bin-width", metavar="LENGTH", help="exit histogram bin width, e.g. 0.5cm")


def add_study_options(parser, name, unit):
    """The options every study of DEM ensembles takes."""
    add_source(parser)
    parser.add_argument("--vary", action="append", required=True, metavar="KEY=LO:HI",
                        help="a parameter and its range, e.g. back_plate.friction=0.1:0.6 or "
                        "pins.rolling_viscosity=0s/m:1s/m (repeat for each)")
    parser.add_argument("--drops", type=int, default=100, help="drops per ensemble (default 100)")
    parser.add_argument("--seed", type=int, default=0, help=f"seed of every ensemble and of the {unit} sampler")
    parser.add_argument("--set", action="append", metavar="KEY=VALUE",
                        help=f"a config override for every {unit}, e.g. board.rows=30 (repeat)")
    parser.add_argument("--out", help=f"output folder (default out/{name}-NAME)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def study_inputs(args, name):
    """(source, factors, overrides, output folder) of a study command, all checked."""
    from ..studies.factors import parse_factor

    factors = [parse_factor(text) for text in args.vary]
    overrides = overrides_of(args.set)
    source = config_source(args)
    config = load_config(source, overrides)
    return source, factors, overrides, Path(args.out or f"out/{name}-{config.name}")
